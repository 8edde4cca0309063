"""The TM-MPC in closed loop against plants that are not its model.

Every other MPC test drives a plant identical to the rigid-body model, where adaptation has
nothing to do. Here the plant's free terminal moves twice as far as the rigid body predicts
(a lever: ydot_1 = 2 [v_x, v_y] + the rigid-body rotation terms), and an obstacle sits where
that terminal really goes. The composite model (Algorithm 1's updates: alpha decays, B_ls
learns from measured outputs) must reach the goal without a violation; the rigid model, on the
same plant, violates the clearance and does not reach the goal. Breaking the composite's update
makes it the rigid model again, and the test of adaptation then fails (checked below).

The last test compares the real-time iteration with the converged solver where both reach the
goal with inputs inside the box, so the comparison is not one of two saturated controllers.
"""

from __future__ import annotations

import numpy as np
import pytest

from dlonid.config import InstallConfig, MpcConfig
from dlonid.control.constraints import c_value, d_beta
from dlonid.control.mpc import TmMpc
from dlonid.models import CompositeModel, RigidBodyModel
from dlonid.models.rigid import B_rb

from .test_control import Y0, _closed_loop, _geom

DT = 1 / 30
GAIN = 2.0       # the plant's free terminal 1 moves GAIN times the rigid body's translation
OBSTACLE = (0.33, 0.45, 0.03)  # beside terminal 1's real path (rigid-body prediction: clear)
GOAL = np.array([-0.3225, 0.3, np.pi])  # held terminal 0: 0.3 m straight up
STEPS = 450      # 15 s at F_c = 30 Hz (the held terminal needs 6 s at the box's 0.05 m/s)


def lever_plant_B(y: np.ndarray) -> np.ndarray:
    """B_true(y): B_rb(y) with terminal 1's translational response to (v_x, v_y) scaled by
    GAIN (held terminal 0)."""
    B = B_rb(y.ravel(), 0)
    B[3:5, 0:2] *= GAIN
    return B


def run_lever(model: str, steps: int = STEPS) -> dict:
    """Install-style closed loop of one TM on the lever plant.

    Parameters
    ----------
    model : ``rigid`` (alpha = 1, no data) or ``composite`` (the install's gamma and N_e, the
        buffers fed the backward difference of measured outputs, as Algorithm 1 does).
    steps : control steps at most.

    Returns
    -------
    dict : ``reached`` (d_beta < eps_g), ``steps``, ``max_c`` (c(y) over the free terminals
        at every sample), ``d_final``, ``alpha_min``, ``failures``.
    """
    cfg = InstallConfig()
    geom = _geom(obstacles=(OBSTACLE,))
    comp = CompositeModel(3, 0, gamma=cfg.gamma, N_e=round(cfg.n_e_s / DT), rcond=cfg.ls_rcond,
                          known_rows=True)
    dyn = comp if model == "composite" else RigidBodyModel(3, 0)
    mpc = TmMpc(geom, dyn, DT, MpcConfig())
    mpc.start(GOAL)
    y, y_prev, u_prev = Y0.copy(), None, None
    cs, alphas, reached = [c_value(geom, y, held=0)], [1.0], False
    for _ in range(steps):
        if d_beta(y[0], GOAL, cfg.mpc.beta) < cfg.eps_g:
            reached = True
            break
        if y_prev is not None:
            dyn.update(((y - y_prev) / DT).ravel(), u_prev, y_prev.ravel())
        alpha = dyn.alpha_
        u = mpc.control(y).u
        y_prev, u_prev = y, u
        y = (y.ravel() + DT * lever_plant_B(y) @ u).reshape(3, 3)
        cs.append(c_value(geom, y, held=0))
        alphas.append(alpha)
    return {"reached": reached, "steps": len(cs) - 1, "max_c": max(cs),
            "d_final": d_beta(y[0], GOAL, cfg.mpc.beta), "alpha_min": min(alphas),
            "failures": mpc.failures_}


@pytest.fixture(scope="module")
def rigid_on_lever() -> dict:
    return run_lever("rigid")


def test_the_composite_adapts_to_a_plant_that_is_not_rigid(rigid_on_lever):
    # measured at 1a15064: composite reaches the goal after 338 steps with max c = -0.53 mm;
    # rigid violates by +0.67 mm and is stuck 67 mm from the goal (d_beta 4.6e-3 m^2) at 450
    comp, rigid = run_lever("composite"), rigid_on_lever
    assert comp["reached"] and comp["failures"] == 0, comp
    assert comp["max_c"] < 0, comp                       # no violation at any sample
    assert comp["alpha_min"] < 0.1                        # it did hand over to B_ls
    assert not rigid["reached"] and rigid["d_final"] > 100 * InstallConfig().eps_g, rigid
    assert rigid["max_c"] > 0, rigid                      # the rigid model violates
    assert rigid["max_c"] - comp["max_c"] > 5e-4          # by about 1.2 mm measured


def test_a_composite_without_its_update_is_the_rigid_model(monkeypatch, rigid_on_lever):
    """The mutation check of the test above: with CompositeModel.update a no-op (no data,
    alpha stays 1) the composite does what the rigid model does, so the adaptation test
    fails. Equal up to the QP's round-off: the composite's NLP carries alpha and B_ls as
    parameters (structurally non-zero Jacobian entries that are 0 at alpha = 1), the rigid
    body's has none, so the sparse factorisations differ (measured: 2e-12 m in max_c)."""
    monkeypatch.setattr(CompositeModel, "update", lambda self, *a, **k: self)
    broken = run_lever("composite")
    exact = ("reached", "steps", "alpha_min", "failures")
    assert {k: broken[k] for k in exact} == {k: rigid_on_lever[k] for k in exact}
    for k in ("max_c", "d_final"):
        assert broken[k] == pytest.approx(rigid_on_lever[k], rel=1e-6, abs=1e-9), k
    assert not broken["reached"] and broken["max_c"] > 0


def test_rti_and_converged_backends_agree_where_both_reach_the_goal():
    """A goal 36 mm and 0.1 rad away: both backends reach it (d_beta < eps_g) in about 1.2 s
    with inputs inside the box (at most 86 % of a bound, measured), so neither is held by it."""
    g = _geom(obstacles=((0.0, -0.3, 0.05),))
    goal = Y0[0] + np.array([0.03, -0.02, 0.1])
    cfg = MpcConfig(N=20)
    box = np.array(cfg.u_high)
    runs = {}
    for backend in ("rti", "fatrop"):
        U, Y = _closed_loop(TmMpc(g, RigidBodyModel(3, 0), DT, cfg, backend=backend),
                            Y0.copy(), goal, 90)
        d = np.array([d_beta(y[0], goal, cfg.beta) for y in Y])
        assert d[-1] < InstallConfig().eps_g / 100, backend
        assert np.abs(U / box).max() < 0.95, backend     # not saturated
        runs[backend] = (U, Y, int(np.argmax(d < InstallConfig().eps_g)))
    (Ur, Yr, kr), (Uf, Yf, kf) = runs["rti"], runs["fatrop"]
    assert kr == kf <= 40  # the same step reaches the goal (measured: 35)
    # measured: inputs differ by 7.4e-5, poses by 1.2e-5 m; tolerances ~13x and ~15x that
    assert np.abs(Ur - Uf).max() < 1e-3
    assert np.abs(Yr - Yf)[:, :, :2].max() < 2e-4
