"""The rti_hpipm backend (Gauss-Newton step with HPIPM) against the converged and the current
RTI backends on small seeded problems, its choice by config, and unknown backend names."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.config import MpcConfig
from dlonid.control.casadi_backends import GaussNewtonStep
from dlonid.control.mpc import TmMpc, TmMpcProblem
from dlonid.models import CompositeModel, RigidBodyModel

from .conftest import write_study
from .test_control import Y0, _geom

GOAL = Y0[0] + np.array([0.03, -0.02, 0.1])


def _geometry():
    # two obstacles and a receptacle: clearance rows bind (the slacks are > 0 at the optimum)
    return _geom(obstacles=((0.0, -0.3, 0.05), (0.25, -0.05, 0.04)),
                 receptacles=((0.5, -0.5, 0.02, 1),))


def _solve(backend: str, model, iterations: int, **cfg) -> tuple[np.ndarray, np.ndarray]:
    pb = TmMpcProblem(_geometry(), model, 1 / 30, MpcConfig(N=8, backend=backend, **cfg))
    p = pb.params(Y0, np.zeros(3), GOAL, model.param_vector())
    w, ok, status, _, _ = pb.solve(p, pb.cold_guess(Y0, np.zeros(3)), iterations)
    assert ok, (backend, status)
    return pb.inputs(w), w[pb.layout.iS]


def test_iterated_gauss_newton_steps_reach_the_converged_solution():
    """Repeated RTI steps converge to the NLP's solution: the plan agrees with fatrop's
    (tolerance 1e-10) within 1e-6 (measured 1.3e-8), with constraints binding."""
    model = RigidBodyModel(3, 0)
    u_ref, s_ref = _solve("fatrop", model, 1, tol=1e-10)
    u, s = _solve("rti_hpipm", model, 10)
    assert s_ref.max() > 0.1  # soft rows bind: not an unconstrained problem
    assert np.abs(u - u_ref).max() < 1e-6
    assert np.abs(s - s_ref).max() < 1e-6


def test_one_step_equals_the_sqpmethod_rti_step():
    """The same Gauss-Newton QP, solved by HPIPM instead of piqp inside sqpmethod: one step
    from the same cold guess gives the same plan up to the QP tolerances (measured 1.3e-7),
    with a composite model fed some data (its parameters in the NLP)."""
    rng = np.random.default_rng(4)
    model = CompositeModel(3, 0)
    model.reset(held=0)
    for _ in range(10):
        y, u = Y0.ravel() + rng.normal(0, 0.02, 9), rng.uniform(-0.05, 0.05, 3)
        model.update(model.predict_ydot(y, u) + rng.normal(0, 0.01, 9), u, y)
    u_rti, _ = _solve("rti", model, 1)
    u_hp, _ = _solve("rti_hpipm", model, 1)
    assert np.abs(u_hp - u_rti).max() < 1e-5


def test_the_backend_is_chosen_by_config_and_keeps_the_closed_loop():
    cfg = MpcConfig(N=8, backend="rti_hpipm")
    mpc = TmMpc(_geometry(), RigidBodyModel(3, 0), 1 / 30, cfg)
    mpc.start(GOAL)
    y = Y0.copy()
    for _ in range(5):
        s = mpc.control(y)
        assert s.ok and s.solve_cpu_s > 0, s.status
        y[0] += s.u / 30  # the held terminal follows u
    pb = mpc.problem()
    assert pb.backend.name == "rti_hpipm" and isinstance(pb.solver, GaussNewtonStep)
    # the layout HPIPM needs: s_N in the last state, set by sigma of stage N - 1
    assert pb.layout.iSig.size == pb.n_active and pb.form.structure["nu"][-1] == 0
    w = pb.shift(mpc._w, y, mpc.u_prev)
    np.testing.assert_array_equal(w[pb.layout.iSig], w[pb.layout.iS[-1]])


def test_a_failed_hpipm_qp_falls_back():
    mpc = TmMpc(_geometry(), RigidBodyModel(3, 0), 1 / 30, MpcConfig(N=6, backend="rti_hpipm"),
                qp_options={"hpipm": {"iter_max": 1}})
    mpc.start(GOAL)
    s = mpc.control(Y0)
    assert not s.ok and s.fallback == "zero" and "QP failed" in s.status


def test_unknown_backend_in_the_study_is_exit_2(tmp_path):
    p = write_study(tmp_path)
    d = yaml.safe_load(p.read_text())
    d.setdefault("install", {}).setdefault("mpc", {})["backend"] = "acados"
    p.write_text(yaml.safe_dump(d))
    r = CliRunner().invoke(cli, ["run-install", "--study", str(p), "--workdir",
                                 str(tmp_path / "w")], catch_exceptions=False)
    assert r.exit_code == 2, r.output
    assert "install.mpc.backend" in r.output and "rti_hpipm" in r.output
    assert "Traceback" not in r.output
    r = CliRunner().invoke(cli, ["run-install", "--study", str(p), "--workdir",
                                 str(tmp_path / "w"), "--set", "install.mpc.backend=rti_x"],
                           catch_exceptions=False)
    assert r.exit_code == 2 and "Traceback" not in r.output, r.output


@pytest.mark.parametrize("N", [1, 4])
def test_problem_sizes_of_the_hpipm_layout(N):
    pb = TmMpcProblem(_geometry(), RigidBodyModel(3, 0), 1 / 30,
                      MpcConfig(N=N, backend="rti_hpipm"))
    st = pb.form.structure
    assert sum(st["nx"]) + sum(st["nu"]) == pb.n_w
    assert sum(st["nx"][1:]) + sum(st["ng"]) == pb.n_g


def _crowded():
    # five obstacles around the start: with 2 slots per terminal most circles are left out
    return _geom(obstacles=((0.0, -0.3, 0.05), (0.25, -0.05, 0.04), (-0.2, -0.45, 0.05),
                            (0.45, -0.3, 0.03), (0.3, -0.45, 0.04)),
                 receptacles=((0.5, -0.5, 0.02, 1),))


@pytest.mark.parametrize("backend", ["rti", "rti_hpipm", "fatrop"])
def test_circle_slots_give_the_full_problems_solution(backend):
    """Fewer clearance rows, the same plan: with 2 slots per terminal the solution equals
    the one with a row per circle (up to the solvers' tolerances), over a short closed loop
    for the real-time backends; and a circle left out that binds sends the solve to the
    full problem."""
    g, model = _crowded(), RigidBodyModel(3, 0)
    runs = {}
    for k in (0, 2):
        mpc = TmMpc(g, model, 1 / 30, MpcConfig(N=8, backend=backend, circle_slots=k, tol=1e-10))
        mpc.start(GOAL)
        y, U = Y0.copy(), []
        for _ in range(6 if backend != "fatrop" else 1):
            s = mpc.control(y)
            assert s.ok, s.status
            U.append(s.plan)
            y[0] += s.u / 30
        runs[k] = (np.array(U), mpc.problem())
    (U0, full), (U2, slotted) = runs[0], runs[2]
    assert slotted.n_ineq < full.n_ineq and slotted.form.slots == [2, 2, 2]
    assert np.abs(U2 - U0).max() < 1e-5


def test_slots_only_where_they_remove_two_rows():
    pb = TmMpcProblem(_geometry(), RigidBodyModel(3, 0), 1 / 30,
                      MpcConfig(N=4, backend="rti_hpipm", circle_slots=1))
    # 3 circles for the free terminals (2 obstacles, the receptacle), the held one's own
    # receptacle a collision row too: 3 - 1 >= 2 everywhere
    assert pb.form.slots == [1, 1, 1] and pb._full is not None
    pb = TmMpcProblem(_geometry(), RigidBodyModel(3, 0), 1 / 30,
                      MpcConfig(N=4, backend="rti_hpipm", circle_slots=2))
    assert pb.form.slots == [0, 0, 0] and pb._full is None  # one row less: not worth it


def test_a_circle_left_out_that_binds_is_caught():
    """One slot per terminal where two circles bind: the left-out one is found violated and
    the full problem is solved instead, so the plan is the full problem's."""
    from dlonid.control.slots import assign, left_out_binds

    g = _geom(obstacles=((0.0, 0.0, 0.1), (0.3, 0.0, 0.1)))
    cand = [[(0, 0.15), (1, 0.15)]]
    P = np.array([[[0.05, 0.0]], [[0.2, 0.0]]])  # (N=2, 1 terminal, 2): stage 2 in circle 1
    params, left = assign(g, cand, [1], P)
    np.testing.assert_allclose(params, [0.0, 0.0, 0.15])  # nearest: circle 0 (at stage 1)
    S = np.zeros((2, 1))
    assert left_out_binds(left, P, P, S, linearised=True)
    assert left_out_binds(left, P, P, S, linearised=False)
    far = P + np.array([0.0, 1.0])  # both stages 1 m away: nothing binds
    assert not left_out_binds(left, far, far, S, linearised=False)
    assert not left_out_binds(left, P, P, np.ones((2, 1)), linearised=True)  # slack covers it
    # terminal 1 starts inside two clearance circles; one slot each: the other binds (a third
    # circle far away: a terminal gets slots only when they remove two rows)
    g = _geom(obstacles=((0.3025, -0.06, 0.03), (0.3025, 0.06, 0.03), (-0.6, 0.6, 0.03)))
    plans = {}
    for k in (0, 1):
        mpc = TmMpc(g, RigidBodyModel(3, 0), 1 / 30,
                    MpcConfig(N=8, backend="rti_hpipm", circle_slots=k))
        mpc.start(GOAL)
        s = mpc.control(Y0)
        assert s.ok, s.status
        plans[k] = (s.plan, mpc.problem().full_solves_)
    assert plans[0][1] == 0 and plans[1][1] == 3  # the 3 cold-start iterations (measured)
    np.testing.assert_array_equal(plans[1][0], plans[0][0])
