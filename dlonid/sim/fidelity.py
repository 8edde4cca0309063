"""Physics fidelity of a simulator variant: the dataset statistics a change of physics must keep.

When the simulator changes (``SimConfig.joint_friction`` "torque" against the "motors" model it
replaced, docs/notes/2026-12-15-sim-speed.md), the identification must see the same DLON. Three
statistics say so: the R² of the rigid-body rates f_rb against ẏ (what fit-sindy reports as
``rigid_body.r2_trans`` / ``r2_rot``: how non-rigid the output dynamics are), the joint excursion
|q − q_rest| (how far the cable bends), and the stiff-DLO check (:mod:`dlonid.stiffness`).
:data:`TOLERANCES` are the differences allowed between two variants on the same seeds.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: Allowed relative difference per statistic between two simulator variants on the same seeds,
#: |a - b| / |a| (a: the reference). The R² enter as their non-rigid part 1 - R² (the share of
#: ẏ that f_rb misses, what the identification models), so a DLON whose R² is near 1 is not
#: judged on the noise of a small difference. The stiff-DLO check must also give the same verdict.
TOLERANCES = {
    "rb_r2_trans": 0.10,
    "rb_r2_rot": 0.10,
    "excursion_max_rad": 0.02,
    "excursion_rms_rad": 0.02,
    "stdlo_worst_m": 0.40,
}
_NONRIGID = ("rb_r2_trans", "rb_r2_rot")


@dataclass(frozen=True)
class SimStats:
    """Statistics of a set of collected trajectories (and optionally the stiff-DLO check).

    Attributes
    ----------
    n_trajectories : how many trajectories they summarise.
    rb_r2_trans, rb_r2_rot : R² of f_rb (C = I) against ẏ over every sample, averaged over the
        free terminals' x, y rows and θ rows (:func:`dlonid.sindy.rigid.average_r2`).
    excursion_max_rad : max over samples and joints of |q − q_rest|, rad.
    excursion_rms_rad : RMS over samples and joints of q − q_rest, rad.
    stdlo_passed, stdlo_worst_m : the stiff-DLO check's verdict and worst deviation (m), or
        None when it was not run.
    """

    n_trajectories: int
    rb_r2_trans: float
    rb_r2_rot: float
    excursion_max_rad: float
    excursion_rms_rad: float
    stdlo_passed: bool | None = None
    stdlo_worst_m: float | None = None

    def as_dict(self) -> dict:
        return asdict(self)


def dataset_stats(y: np.ndarray, ydot: np.ndarray, u: np.ndarray, q: np.ndarray,
                  rest_q: np.ndarray, held: int) -> SimStats:
    """The statistics of collected trajectories.

    Parameters
    ----------
    y, ydot : (n_traj, n_steps, 3 n_t) terminal poses (m, rad) and their rates (m/s, rad/s).
    u : (n_traj, 3) or (n_traj, n_steps, 3) held-terminal velocity, world frame.
    q : (n_traj, n_steps, n_joints) joint angles, rad.
    rest_q : (n_joints,) rest angles, rad.
    held : the held terminal.
    """
    from dlonid.sindy.rigid import average_r2, r2_per_output, rigid_body_rates

    y, ydot, q = (np.asarray(a, dtype=float) for a in (y, ydot, q))
    u = np.asarray(u, dtype=float)
    if u.ndim == 2:
        u = np.broadcast_to(u[:, None, :], (*y.shape[:2], 3))
    m = y.shape[-1]
    f_rb = rigid_body_rates(y.reshape(-1, m), u.reshape(-1, 3), held)
    r2 = r2_per_output(ydot.reshape(-1, m), f_rb)
    trans, rot = average_r2(r2, m // 3, held)
    dq = q - np.asarray(rest_q, dtype=float)
    return SimStats(n_trajectories=int(y.shape[0]), rb_r2_trans=trans, rb_r2_rot=rot,
                    excursion_max_rad=float(np.abs(dq).max()),
                    excursion_rms_rad=float(np.sqrt(np.mean(dq * dq))))


def compare(a: SimStats, b: SimStats) -> dict[str, dict]:
    """Per statistic in :data:`TOLERANCES` (and the stiff-DLO verdict): both values, the relative
    difference against ``a`` (the reference), the tolerance and whether it holds. A statistic
    missing from either side is left out."""
    out: dict[str, dict] = {}
    da, db = a.as_dict(), b.as_dict()
    for key, tol in TOLERANCES.items():
        if da.get(key) is None or db.get(key) is None:
            continue
        va, vb = float(da[key]), float(db[key])
        if key in _NONRIGID:
            va, vb = 1.0 - va, 1.0 - vb
        rel = abs(va - vb) / abs(va) if va != 0 else (0.0 if vb == 0 else float("inf"))
        out[key] = {"a": da[key], "b": db[key], "rel_diff": rel, "tol": tol, "ok": rel <= tol}
    if a.stdlo_passed is not None and b.stdlo_passed is not None:
        out["stdlo_passed"] = {"a": a.stdlo_passed, "b": b.stdlo_passed, "rel_diff": None,
                               "tol": None, "ok": a.stdlo_passed == b.stdlo_passed}
    return out
