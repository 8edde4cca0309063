"""The TM-MPC's clearance back-off (dlonid/control/backoff.py, docs/methods.md#the-clearance-
back-off): the rules' margins, the rows they tighten, and the controller against a plant its
model mispredicts."""

from __future__ import annotations

import numpy as np
import pytest

from dlonid.config import MpcConfig
from dlonid.control.backoff import (
    CoastBackoff,
    GainBackoff,
    TubeBackoff,
    make_backoff,
    names,
)
from dlonid.control.constraints import c_value
from dlonid.control.mpc import TmMpc, TmMpcProblem
from dlonid.errors import ConfigError
from dlonid.models import RigidBodyModel
from dlonid.models.rigid import B_rb
from tests.test_control import Y0, _geom

DT = 1 / 30


def _tube(N: int = 5, window: int = 3, max_m: float = 0.004) -> TubeBackoff:
    rule = TubeBackoff(N, window, max_m, 5e-4)
    rule.start(active=[0, 1, 2], free=[1, 2], held=0)
    return rule


def _residual(rule, r1: float, r2: float = 0.0, held_move: float = 0.002) -> None:
    """Feed the rule one period in which the model's prediction of terminal 1 (2) is off by
    r1 (r2) m and the held terminal moved ``held_move`` m."""
    y_prev = Y0.copy()
    y = Y0.copy()
    y[0, 0] += held_move
    pred = y.copy()
    pred[1, 1] -= r1
    pred[2, 0] += r2
    rule.observe(y, y_prev, pred)


def test_the_registry_lists_the_paper_variant_first():
    assert names()[0] == "none" and {"tube", "gain", "coast"} <= set(names())
    with pytest.raises(ConfigError, match="unknown clearance back-off 'tight'"):
        make_backoff("tight", 5, 3, 0.01, 5e-4)
    with pytest.raises(ValueError, match="unknown clearance back-off"):
        MpcConfig(backoff="tight")


def test_tube_is_zero_with_a_perfect_model():
    rule = _tube()
    assert np.all(rule.margins() == 0)  # nothing measured yet
    for _ in range(4):
        _residual(rule, 0.0)
    assert np.all(rule.margins() == 0)


def test_tube_grows_with_the_residual_over_the_horizon_and_is_capped():
    rule = _tube()
    _residual(rule, 0.001, 0.0005)
    b = rule.margins()
    assert b.shape == (5, 3)
    np.testing.assert_allclose(b[:, 0], 0)  # the held terminal is never backed off
    np.testing.assert_allclose(b[:, 1], [0.001, 0.002, 0.003, 0.004, 0.004])  # j e, capped
    np.testing.assert_allclose(b[:, 2], 0.0005 * np.arange(1, 6))
    _residual(rule, 0.0002, 0.0015)  # the running maximum keeps 1 mm for terminal 1
    b2 = rule.margins()
    np.testing.assert_allclose(b2[:, 1], b[:, 1])
    assert np.all(b2[:, 2] >= b[:, 2]) and b2[0, 2] == pytest.approx(0.0015)
    for _ in range(3):  # a window (3 periods) of exact predictions forgets the error
        _residual(rule, 0.0)
    assert np.all(rule.margins() == 0)
    rule.start([0, 1, 2], [1, 2], 0)  # a new TM forgets too
    assert np.all(rule.margins() == 0)


def test_gain_scales_the_residual_by_the_held_terminals_motion():
    rule = GainBackoff(4, 5, 0.01, 5e-4)
    rule.start(active=[1, 2], free=[2], held=1)
    y_prev, y = Y0.copy(), Y0.copy()
    y[1, 0] += 0.002  # the held terminal moved 2 mm
    pred = y.copy()
    pred[2, 1] += 0.001  # and the model was 1 mm off on terminal 2: kappa 0.5
    rule.observe(y, y_prev, pred)
    assert np.all(rule.margins(None) == 0)  # no plan yet: no displacement
    b = rule.margins(np.array([0.002, 0.004, 0.01, 0.03]))
    np.testing.assert_allclose(b[:, 0], 0)
    np.testing.assert_allclose(b[:, 1], [0.001, 0.002, 0.005, 0.01])  # capped at 10 mm
    y[1, 0] = y_prev[1, 0]  # the held terminal still: the residual over the floor, 0.5 mm
    rule.observe(y, y_prev, pred)
    assert rule.bound()[0] == pytest.approx(2.0)


def test_coast_is_the_approach_speed_towards_the_nearest_circle_times_the_coast_time():
    # two circles; terminal 1 nearest the one at (0.3025, -0.2) (safety radius 0.15)
    rule = CoastBackoff(4, 15, 0.01, 5e-4, coast_s=0.1, dt=0.1,
                        centres=np.array([[0.3025, -0.2], [2.0, 2.0]]),
                        r_to=np.array([0.15, 0.15]))
    rule.start(active=[0, 1, 2], free=[1, 2], held=0)
    y = Y0.copy()
    for _ in range(5):  # terminal 1 moves 3 mm per 0.1 s towards it, terminal 2 sideways
        rule.observe(y, None, None)
        y = y.copy()
        y[1, 1] -= 0.003
        y[2, 0] += 0.003 * np.cos(0.3)
    b = rule.margins()
    np.testing.assert_allclose(b[:, 0], 0)
    np.testing.assert_allclose(b[:, 1], 0.003)  # 0.03 m/s x 0.1 s at every stage
    assert np.all(b[:, 2] < 0.003)  # only the component towards its circle counts
    for _ in range(4):  # moving away: no back-off
        y = y.copy()
        y[1, 1] += 0.05
        rule.observe(y, None, None)
    assert np.all(rule.margins()[:, 1] == 0)
    for _ in range(4):  # fast: capped
        y = y.copy()
        y[1, 1] -= 0.02  # 0.2 m/s: 20 mm of coasting
        rule.observe(y, None, None)
    np.testing.assert_allclose(rule.margins()[:, 1], 0.01)


def test_a_backed_off_row_is_the_row_of_a_larger_radius():
    g = _geom(obstacles=((0.3025, -0.2, 0.1),))
    cfg = MpcConfig(N=3, backoff="tube")
    pb = TmMpcProblem(g, RigidBodyModel(3, 0), DT, cfg)
    plain = TmMpcProblem(g, RigidBodyModel(3, 0), DT, MpcConfig(N=3))
    assert pb.form.n_backoff_p == 3 * 3 and plain.form.n_backoff_p == 0
    assert pb.form.n_p == plain.form.n_p + 9
    import casadi as ca

    w = pb.cold_guess(Y0, np.zeros(3))
    b = np.zeros((3, 3))
    b[:, 1] = 0.004
    gfun = ca.Function("g", [pb.form.w, pb.form.P], [pb.form.g])
    g0 = np.asarray(gfun(w, pb.params(Y0, np.zeros(3), Y0[0], np.zeros(0))), float).ravel()
    g1 = np.asarray(gfun(w, pb.params(Y0, np.zeros(3), Y0[0], np.zeros(0), b)), float).ravel()
    gp = np.asarray(ca.Function("g", [plain.form.w, plain.form.P], [plain.form.g])(
        w, plain.params(Y0, np.zeros(3), Y0[0], np.zeros(0))), float).ravel()
    np.testing.assert_array_equal(g0, gp)  # zero back-off: the paper's rows
    r = 0.1 + 0.03 + 0.02 + cfg.clearance_margin  # terminal 1's tightened radius, 0.2 away
    changed = np.flatnonzero(g1 != g0)
    assert len(changed) == 3  # one clearance row per stage (terminal 1's one circle)
    np.testing.assert_allclose(g1[changed], ((r + 0.004) ** 2 - 0.2 ** 2) / r ** 2)
    with pytest.raises(ValueError, match="back-off block has 9 values"):
        pb.params(Y0, np.zeros(3), Y0[0], np.zeros(0), np.zeros(4))


def _drifting_plant_run(backoff: str, steps: int = 60, drift: float = 0.001
                        ) -> tuple[np.ndarray, list]:
    """The MPC (rigid-body model, holding terminal 0 at its start) against a plant that is
    the rigid body plus a drift of terminal 1 towards an obstacle, ``drift`` m per period,
    which the model does not know. Returns c(y) per period and the steps."""
    g = _geom(obstacles=((0.3025, -0.19, 0.1),))  # terminal 1 starts 10 mm clear
    cfg = MpcConfig(N=10, backoff=backoff, clearance_margin=0.0005, backoff_max_m=0.01)
    mpc = TmMpc(g, RigidBodyModel(3, 0), DT, cfg)
    y = Y0.copy()
    mpc.start(Y0[0].copy())
    c, out = [], []
    for _ in range(steps):
        s = mpc.control(y)
        y = (y.ravel() + DT * B_rb(y.ravel(), 0) @ s.u).reshape(3, 3)
        y[1, 1] -= drift
        c.append(float(c_value(g, y, held=0)))
        out.append(s)
    return np.array(c), out


def test_the_tube_removes_the_violation_of_an_unmodelled_drift():
    c_none, steps_none = _drifting_plant_run("none")
    c_tube, steps_tube = _drifting_plant_run("tube")
    assert all(s.ok for s in steps_none + steps_tube)
    assert all(s.backoff is None for s in steps_none)
    # without back-off the plant settles one drift (1 mm) beyond the predicted boundary
    # (-0.5 mm): +0.5 mm inside the clearance
    assert c_none[-20:].max() == pytest.approx(0.0005, abs=2e-4)
    # the tube's one-step margin is the drift: the plant stays out by the 0.5 mm margin
    assert c_tube.max() <= 0.0
    assert steps_tube[-1].backoff[0, 1] == pytest.approx(0.001, rel=0.05)
    assert np.all(steps_tube[-1].backoff[:, 0] == 0)


def test_with_an_exact_model_the_tube_changes_nothing():
    g = _geom(obstacles=((0.3025, -0.17, 0.1),))
    runs = {}
    for rule in ("none", "tube"):
        mpc = TmMpc(g, RigidBodyModel(3, 0), DT, MpcConfig(N=8, backoff=rule))
        y = Y0.copy()
        mpc.start(np.array([-0.3225, -0.05, np.pi]))
        U = []
        for _ in range(15):
            s = mpc.control(y)
            y = (y.ravel() + DT * B_rb(y.ravel(), 0) @ s.u).reshape(3, 3)
            U.append(s.u)
            if rule == "tube":
                assert np.abs(s.backoff).max() < 1e-12  # residuals at round-off
        runs[rule] = np.array(U)
    np.testing.assert_allclose(runs["tube"], runs["none"], atol=1e-9)


def test_in_closed_loop_coast_keeps_rotated_s_free_terminal_nearer_its_clearance():
    """The paper study's ``rotated``, the rigid model, its first two TMs (N_bar 600): the
    designed TM 1 (t2 swings t0 round the mated t1, t0's clearance binds). With the paper's
    TM-MPC t0 cuts +9.7 mm into a clearance and the TM is given up; with the coast back-off
    +5.8 mm and t2 mates (the same in every layout of a +-5 mm shift scan:
    docs/notes/2026-12-24-margin.md)."""
    from dlonid.config import load_study
    from dlonid.control.install import install_dlon
    from dlonid.control.run import study_problem

    s = load_study("paper")
    problem, dlon, _ = study_problem(s, "paper3_swivel_rotated")
    worst, ends = {}, {}
    for rule in ("none", "coast"):
        inst = s.config.install.model_copy(update={
            "max_tms": 2, "N_bar": 600,
            "mpc": s.config.install.mpc.model_copy(update={"backoff": rule})})
        run = install_dlon(problem, dlon, s.config.sim, inst, "rigid", s.config.seed)
        in_tm1 = run.tm == 1
        assert in_tm1.any() and run.held[in_tm1][0] == 2
        worst[rule] = float(np.max(run.c[in_tm1]))
        ends[rule] = [e.kind for e in run.events if e.kind in ("mate", "give_up")]
    assert worst["none"] > 0.008  # the paper's TM-MPC: 9.7 mm into t0's clearance
    assert worst["coast"] < worst["none"] - 0.003
    assert ends == {"none": ["mate", "give_up"], "coast": ["mate", "mate"]}
