"""The dataset's regime: how far the DLON is from a rigid body (docs/methods.md#regime).

Pure functions of a :class:`~dlonid.dataset.Dataset`, for the report's "regime" section:

* the R² of the rigid-body term f_rb (paper eq. ``rigid body dynamics``) against the recorded ẏ,
  averaged over the free terminals exactly as fit-sindy reports it (paper: 0.972 / 0.477);
* joint excursion: per trajectory and joint, the peak-to-peak of the joint angle over the
  stored samples (rad): how much the shape changes within one trajectory;
* free-terminal deflection: per trajectory and free terminal, the worst distance (m) and angle
  (rad) between the terminal and where it would be had the DLON moved rigidly with the held
  terminal since the first stored sample (the first sample's pose relative to the held
  terminal, composed with the held terminal's current pose).

Each statistic is summarised by its median, 90th percentile and maximum over (trajectory,
joint) or (trajectory, free terminal) pairs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dlonid.dataset import Dataset
from dlonid.models.base import free_terminals
from dlonid.se2 import compose, relative, wrap_angle
from dlonid.sindy.rigid import average_r2, r2_per_output, rigid_body_rates


def _stats(v: np.ndarray) -> dict[str, float]:
    v = np.asarray(v, dtype=float).ravel()
    v = v[np.isfinite(v)]
    if not v.size:
        return {"median": float("nan"), "p90": float("nan"), "max": float("nan")}
    return {"median": float(np.median(v)), "p90": float(np.percentile(v, 90)),
            "max": float(v.max())}


@dataclass(frozen=True)
class RegimeStats:
    """The regime of one dataset (see the module docstring for the definitions).

    Attributes
    ----------
    r2_trans, r2_rot : R² of f_rb (C = I) against ẏ, averaged over the free terminals.
    joint_ptp_rad : median / p90 / max of the joints' peak-to-peak angle per trajectory, rad
        (NaN when the dataset holds no joint angles, e.g. imported data).
    deflection_m, deflection_rad : median / p90 / max over (trajectory, free terminal) of the
        worst deviation from rigid motion, m and rad.
    n_trajectories, n_joints : what the statistics are taken over.
    """

    r2_trans: float
    r2_rot: float
    joint_ptp_rad: dict[str, float]
    deflection_m: dict[str, float]
    deflection_rad: dict[str, float]
    n_trajectories: int
    n_joints: int

    def summary(self) -> dict:
        """JSON-ready fields."""
        return {"r2_trans": self.r2_trans, "r2_rot": self.r2_rot,
                "joint_ptp_rad": self.joint_ptp_rad, "deflection_m": self.deflection_m,
                "deflection_rad": self.deflection_rad, "n_trajectories": self.n_trajectories,
                "n_joints": self.n_joints}


def rigid_deflection(y: np.ndarray, held: int) -> tuple[np.ndarray, np.ndarray]:
    """Worst deviation of each free terminal from rigid motion with the held terminal.

    Parameters
    ----------
    y : (n_traj, n_steps, 3 n_t) terminal poses [x, y, θ] (m, rad), θ unwrapped.
    held : the held terminal h.

    Returns
    -------
    (n_traj, n_free) worst position distance, m, and (n_traj, n_free) worst |angle| error, rad,
    over the samples, from the pose the terminal would have moving rigidly with h since the
    first sample.
    """
    y = np.asarray(y, dtype=float)
    n_t = y.shape[-1] // 3
    p = y.reshape(*y.shape[:-1], n_t, 3)
    free = free_terminals(n_t, held)
    h = p[:, :, held:held + 1, :]
    rel0 = relative(h[:, :1], p[:, :1, free])           # (n_traj, 1, n_free, 3)
    rigid = compose(h, rel0)                            # (n_traj, n_steps, n_free, 3)
    d = np.hypot(*(p[:, :, free, :2] - rigid[..., :2]).transpose(3, 0, 1, 2))
    a = np.abs(wrap_angle(p[:, :, free, 2] - rigid[..., 2]))
    return d.max(axis=1), a.max(axis=1)


def regime_stats(ds: Dataset) -> RegimeStats:
    """The regime statistics of ``ds`` (any schema-v1 dataset; joints only when it has x)."""
    h = ds.held_terminal
    r2 = r2_per_output(ds.ydot, rigid_body_rates(ds.y, ds.u, h))
    trans, rot = average_r2(r2, ds.n_terminals, h)
    d, a = rigid_deflection(ds.y, h)
    if ds.x is not None and ds.x.shape[-1] > 3:
        q = np.asarray(ds.x, dtype=float)[..., 3:]
        ptp, n_joints = q.max(axis=1) - q.min(axis=1), q.shape[-1]
    else:
        ptp, n_joints = np.array([]), 0
    return RegimeStats(r2_trans=trans, r2_rot=rot, joint_ptp_rad=_stats(ptp),
                       deflection_m=_stats(d), deflection_rad=_stats(a),
                       n_trajectories=ds.n_trajectories, n_joints=n_joints)


__all__ = ["RegimeStats", "regime_stats", "rigid_deflection"]
