"""Constraint values, SELECT and the TM-MPC (docs/methods.md#install-dlon) on hand-made cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dlonid.config import MpcConfig
from dlonid.control.constraints import (
    Clearance,
    c_value,
    clearances,
    d_beta,
    in_workspace,
    terminal_clearance,
)
from dlonid.control.mpc import TmMpc, TmMpcProblem
from dlonid.control.select import graspable, select
from dlonid.models import CompositeModel, RigidBodyModel
from dlonid.models.rigid import B_rb
from dlonid.sim.model import cable_lengths
from dlonid.sim.scene import Circle, Receptacle, Scene, Workspace

R_T, R_EPS = 0.03, 0.02


def _geom(obstacles=((0.0, 0.0, 0.1),), receptacles=()) -> Clearance:
    """Obstacles (x, y, r); receptacles (x, y, r, terminal)."""
    scene = Scene(workspace=Workspace(-1.0, 1.0, -1.0, 1.0),
                  obstacles=tuple(Circle(*o) for o in obstacles),
                  receptacles=tuple(Receptacle(Circle(x, y, r), t, (x - 0.06, y, 0.0))
                                    for x, y, r, t in receptacles))
    return Clearance.from_scene(scene, R_T, R_EPS)


def _y(*xy) -> np.ndarray:
    return np.array([[x, y, 0.0] for x, y in xy])


# ----------------------------------------------------------------------------- c(y)
def test_clearance_is_radius_minus_distance():
    g = _geom()
    y = _y((0.3, 0.0), (0.0, -0.12), (0.6, 0.8))
    c = clearances(g, y)[:, 0]
    np.testing.assert_allclose(c, 0.15 - np.array([0.3, 0.12, 1.0]))
    assert c_value(g, y) == pytest.approx(0.03)  # terminal 1 violates by 3 cm


def test_c_value_skips_held_and_mated_terminals():
    g = _geom()
    y = _y((0.0, -0.12), (0.3, 0.0), (0.0, 0.5))
    assert c_value(g, y) == pytest.approx(0.03)
    assert c_value(g, y, held=0) == pytest.approx(-0.15)
    assert c_value(g, y, held=0, mated=[1]) == pytest.approx(-0.35)
    assert c_value(g, y, held=0, mated=[1, 2]) == -np.inf


def test_held_terminal_own_receptacle_is_excluded_only_while_held():
    g = _geom(obstacles=(), receptacles=((0.0, 0.0, 0.02, 1),))
    y = _y((0.5, 0.0), (0.05, 0.0))
    assert terminal_clearance(g, y)[1] == pytest.approx(0.02)
    assert terminal_clearance(g, y, held=1)[1] == -np.inf  # being inserted there
    # another terminal near terminal 1's receptacle is constrained by it, held or not
    y2 = _y((0.05, 0.0), (0.5, 0.0))
    assert terminal_clearance(g, y2, held=0)[0] == pytest.approx(0.02)


def test_workspace_membership():
    g = _geom(obstacles=())
    inside = in_workspace(g, _y((0.0, 0.0), (1.0, -1.0), (1.01, 0.0), (0.0, -1.2)))
    np.testing.assert_array_equal(inside, [True, True, False, False])


def test_d_beta_is_wrap_free():
    a, b = np.array([0.1, 0.2, np.pi - 0.01]), np.array([0.1, 0.2, -np.pi + 0.01])
    assert d_beta(a, b, 1.0) == pytest.approx((2 * np.sin(0.01)) ** 2)
    assert d_beta(np.zeros(3), np.array([0.3, 0.4, 0.0]), 7.0) == pytest.approx(0.25)


def test_cable_lengths_of_the_shipped_dlons(paper_model, tree_dlon):
    from dlonid.sim.model import build_model

    L = cable_lengths(paper_model)
    # paper3: branch + half a 45 mm cube per terminal; a 0.30, b 0.28, c 0.20 m
    np.testing.assert_allclose(L, [[0, 0.625, 0.545], [0.625, 0, 0.525], [0.545, 0.525, 0]],
                               atol=1e-9)
    L4 = cable_lengths(build_model(tree_dlon, 1 / 240))
    assert np.allclose(L4, L4.T) and np.all(np.diag(L4) == 0)
    # `side` leaves the 12-link trunk after joint 6 (0.18 m): 0.3775 + 0.3575 - 2 * 0.15
    assert L4[0, 1] == pytest.approx(0.435)


# ----------------------------------------------------------------------------- SELECT
def test_select_picks_the_graspable_terminal_closest_to_violation():
    g = _geom()
    y = _y((0.3, 0.0), (0.0, -0.2), (0.0, 0.6))
    assert select(g, y) == 1  # c = -0.05 beats -0.15 and -0.45
    assert select(g, y, mated=[1]) == 0


def test_terminal_inside_a_clearance_circle_is_not_graspable():
    g = _geom()
    y = _y((0.0, -0.12), (0.3, 0.0), (5.0, 0.0))  # t0 inside, t2 outside W
    np.testing.assert_array_equal(graspable(g, y), [False, True, False])
    assert select(g, y) == 1
    assert select(g, y, mated=[1]) is None
    assert select(g, y, candidates=[0, 2]) is None


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2)), min_size=2,
                max_size=5))
def test_select_agrees_with_brute_force(points):
    g = _geom(obstacles=((0.0, 0.0, 0.1), (0.5, 0.5, 0.05)))
    y = _y(*points)
    c = clearances(g, y).max(axis=1)
    ok = [t for t in range(len(points)) if c[t] < 0 and abs(points[t][0]) <= 1
          and abs(points[t][1]) <= 1]
    got = select(g, y)
    if not ok:
        assert got is None
    else:
        assert got in ok and c[got] == pytest.approx(max(c[t] for t in ok))


# ----------------------------------------------------------------------------- TM-MPC
Y0 = np.array([[-0.3225, 0.0, np.pi], [0.3025, 0.0, 0.0], [-0.022, 0.221, 1.75]])


def _closed_loop(mpc: TmMpc, y: np.ndarray, goal: np.ndarray, steps: int,
                 held: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The MPC against a rigid-body plant (its own model): applied inputs, poses."""
    mpc.model.reset(held=held, mated=[])
    mpc.start(goal)
    U, Y = [], [y]
    for _ in range(steps):
        s = mpc.control(y)
        y = (y.ravel() + mpc.dt * B_rb(y.ravel(), held) @ s.u).reshape(3, 3)
        U.append(s.u)
        Y.append(y)
    return np.array(U), np.array(Y)


def test_mpc_brings_a_free_terminal_back_from_inside_a_clearance():
    # terminal 1 starts 15 mm inside an obstacle's clearance circle: infeasible start
    g = _geom(obstacles=((0.3025, -0.135, 0.1),))
    assert c_value(g, Y0, held=0) == pytest.approx(0.015, abs=1e-9)
    mpc = TmMpc(g, RigidBodyModel(3, 0), 1 / 30, MpcConfig(N=15))
    U, Y = _closed_loop(mpc, Y0.copy(), np.array([-0.3225, 0.0, np.pi]), 40)
    c = np.array([c_value(g, y, held=0) for y in Y])
    assert c[-1] < -0.001 and np.argmax(c < 0) <= 10  # escaped within a third of a second
    assert mpc.failures_ == 0
    assert np.all(np.abs(U) <= np.array([0.05, 0.05, 0.3]) + 1e-9)  # hard box U


def test_after_a_failure_the_shifted_plan_then_zero_velocity_is_applied():
    g = _geom(obstacles=((0.0, -0.3, 0.05),))
    model = CompositeModel(3, 0)
    mpc = TmMpc(g, model, 1 / 30, MpcConfig(N=8, fallback_steps=3))
    mpc.start(np.array([0.2, -0.6, 0.5]))
    ok = mpc.control(Y0)
    assert ok.ok
    bad = model.param_vector()
    bad[1 + 9 * 2 + 4] = np.nan  # a NaN model parameter (B_ls[4, 2]) never reaches the solver
    steps = [mpc.control(Y0, bad) for _ in range(4)]
    assert [s.fallback for s in steps] == ["shifted"] * 3 + ["zero"]
    for k in range(3):
        np.testing.assert_allclose(steps[k].u, ok.plan[k + 1])  # the previous plan, shifted
    assert np.all(steps[3].u == 0) and mpc.failures_ == 4
    again = mpc.control(Y0)  # cold-started, recovers
    assert again.ok and again.iterations >= 1


@pytest.mark.parametrize("backend, nlp, qp", [
    ("rti", {}, {"piqp": {"max_iter": 1}}),   # the QP stops early: its step is rejected
    ("fatrop", {"fatrop": {"max_iter": 0}}, {}),
    ("ipopt", {"ipopt": {"max_iter": 0}}, {}),
])
def test_a_real_solver_failure_falls_back_not_crashes(backend, nlp, qp):
    g = _geom(obstacles=((0.0, -0.3, 0.05),))
    mpc = TmMpc(g, RigidBodyModel(3, 0), 1 / 30, MpcConfig(N=6, backend=backend),
                qp_options=qp, nlp_options=nlp)
    mpc.start(np.array([0.2, -0.6, 0.5]))
    s = mpc.control(Y0)
    assert not s.ok and s.fallback == "zero" and np.all(s.u == 0)
    assert s.plan is None and mpc.failures_ == 1  # the failed iterate is never applied


def test_problem_layout_is_stage_structured():
    g = _geom(obstacles=((0.0, -0.3, 0.05),), receptacles=((0.5, -0.5, 0.02, 1),))
    pb = TmMpcProblem(g, RigidBodyModel(3, 1, mated=[0]), dt=1 / 30, cfg=MpcConfig(N=4))
    assert pb.active == [1, 2] and pb.nx == 9
    # 2 active terminals: each has its circles and 4 workspace rows; the held terminal's own
    # receptacle is a collision-only row here (cfg.own_receptacle = collision)
    assert pb.n_ineq == 2 * (2 + 4)
    w = pb.cold_guess(Y0, np.zeros(3))
    assert w.shape == (pb.n_w,) and np.all(pb.states(w)[:, 0] == Y0[1])
