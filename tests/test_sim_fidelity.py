"""The torque joint friction keeps the dataset statistics of the velocity-motor model it replaced
(dlonid/sim/fidelity.py's tolerances; the full comparison: docs/notes/2026-12-15-sim-speed.md)."""

import numpy as np
import pytest

from dlonid.collect import CollectJob, simulate_trajectory
from dlonid.config import load_study
from dlonid.sim.fidelity import TOLERANCES, SimStats, compare, dataset_stats
from dlonid.sim.model import sim_model
from dlonid.stiffness import check_stiff_dlo

N_TRAJ = 4


def _stats(overrides: dict, drag: float | None = None, stdlo: bool = True) -> SimStats:
    """The smoke study's first N_TRAJ trajectories (its seeds) and a one-start stiff-DLO check;
    ``drag`` replaces the DLON's linear and angular drag."""
    study = load_study("smoke", {"collect.n_trajectories": N_TRAJ, **overrides})
    c, dlon = study.config, study.dlon
    if drag is not None:
        dlon = dlon.model_copy(update={"drag": dlon.drag.model_copy(
            update={"linear": drag, "angular": drag})})
    job = CollectJob(dlon, c.sim, c.collect, c.seed)
    rs = [simulate_trajectory(job, i) for i in range(N_TRAJ)]
    s = dataset_stats(np.stack([r["y"] for r in rs]), np.stack([r["ydot"] for r in rs]),
                      np.stack([r["u"] for r in rs]), np.stack([r["x"][:, 3:] for r in rs]),
                      sim_model(dlon, c.sim).rest_q, c.collect.held_terminal)
    if not stdlo:
        return s
    st = check_stiff_dlo(dlon, c.sim, n_perturbations=1, seed=0)
    return SimStats(**{**s.as_dict(), "stdlo_passed": st.passed, "stdlo_worst_m": st.worst_m})


@pytest.fixture(scope="module")
def motors() -> SimStats:
    return _stats({"sim.joint_friction": "motors"})


def test_torque_friction_keeps_the_statistics(motors):
    torque = _stats({"sim.joint_friction": "torque"})
    cmp = compare(motors, torque)
    assert set(cmp) == {*TOLERANCES, "stdlo_passed"}
    bad = {k: r for k, r in cmp.items() if not r["ok"]}
    assert not bad, bad
    assert 0.0 < torque.excursion_rms_rad < torque.excursion_max_rad < 0.2


def test_the_tolerances_catch_a_different_dlon():
    """Half the drag is a different DLON (it bends less under the same inputs): compare()
    must say so for every statistic, or the tolerances above would pass anything."""
    same = _stats({"sim.joint_friction": "torque"}, stdlo=False)
    other = _stats({"sim.joint_friction": "torque"}, drag=7.5, stdlo=False)
    cmp = compare(same, other)
    assert cmp and not any(r["ok"] for r in cmp.values()), cmp
