"""Scores of a fitted SINDy model (paper §III-C, Table I row 4): one-step errors, the
open-loop rollout of the trajectory figure, and the JSON-safe numbers fit-sindy reports.

Translational one-step error: mean over samples and free terminals of the Euclidean position
error (m); rotational: mean absolute wrapped angle error (rad).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dlonid.config import SindyConfig
from dlonid.dataset import Dataset
from dlonid.se2 import wrap_angle
from dlonid.sindy.model import SindyModel
from dlonid.sindy.rigid import free_terminals


def library_inputs(ds: Dataset) -> np.ndarray:
    """z = [y, u], shape (n_traj, n_steps, 3 n_t + 3)."""
    return np.concatenate([ds.y, ds.u], axis=-1)


def one_step_errors(y: np.ndarray, ydot_pred: np.ndarray, dt: float, n_terminals: int,
                    held: int) -> tuple[float, float]:
    """One-step errors of ŷ_{k+1} = y_k + Δt ẏ̂_k over free terminals.

    Parameters
    ----------
    y : (n_traj, n_steps, 3 n_t) recorded outputs.
    ydot_pred : (n_traj, n_steps, 3 n_t) model rates at the recorded (y_k, u_k).
    dt : Δt, s.

    Returns
    -------
    (mean Euclidean position error in m, mean absolute wrapped angle error in rad).
    """
    free = np.array(free_terminals(n_terminals, held))
    pred = y[:, :-1] + dt * ydot_pred[:, :-1]
    d = (pred - y[:, 1:]).reshape(*pred.shape[:2], n_terminals, 3)[:, :, free]
    trans = float(np.mean(np.hypot(d[..., 0], d[..., 1])))
    rot = float(np.mean(np.abs(wrap_angle(d[..., 2]))))
    return trans, rot


def split_errors(model: SindyModel, ds: Dataset) -> dict[str, dict[str, float]]:
    """The model's one-step errors and persistence's (ŷ_{k+1} = y_k) on every split."""
    errors = {}
    for split in ("train", "validation", "test"):
        sub = ds.subset(split)
        with np.errstate(over="ignore", invalid="ignore"):
            e = one_step_errors(sub.y, model.predict_ydot(sub.y, sub.u), ds.dt,
                                ds.n_terminals, ds.held_terminal)
        e0 = one_step_errors(sub.y, np.zeros_like(sub.y), ds.dt, ds.n_terminals,
                             ds.held_terminal)
        errors[split] = {"trans_err_m": e[0], "rot_err_rad": e[1],
                         "persistence_trans_err_m": e0[0], "persistence_rot_err_rad": e0[1]}
    return errors


def rollout(model: SindyModel, ds: Dataset, cfg: SindyConfig
            ) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Open-loop rollout of one test trajectory for the trajectory figure (paper Fig. 2:
    ``cfg.rollout_s``, 11 s, or the trajectory's length if shorter).

    Returns
    -------
    (its metrics: trajectory, duration, divergence, final and max errors; its arrays ``t``
    (k,), ``u`` (k, 3), ``y`` and ``pred`` (k, 3 n_t)).
    """
    test_idx = ds.indices("test")
    pick = int(test_idx[min(cfg.rollout_trajectory, test_idx.size - 1)])
    k = min(ds.n_steps, int(math.floor(cfg.rollout_s / ds.dt + 1e-9)) + 1)
    r_u, r_y = ds.u[pick, :k], ds.y[pick, :k]
    r_pred = model.rollout(r_y[0], r_u)
    bad = np.flatnonzero(~np.isfinite(r_pred).all(axis=1))
    free = free_terminals(ds.n_terminals, ds.held_terminal)
    d = (r_pred - r_y).reshape(k, ds.n_terminals, 3)[:, free]
    with np.errstate(invalid="ignore"):
        r_trans = np.hypot(d[..., 0], d[..., 1]).mean(axis=1)
        r_rot = np.abs(wrap_angle(d[..., 2])).mean(axis=1)
    metrics = {"trajectory": pick, "requested_s": cfg.rollout_s,
               "duration_s": (k - 1) * ds.dt, "n_samples": k,
               "clipped_to_trajectory": bool((k - 1) * ds.dt + 1e-9 < cfg.rollout_s),
               "diverged_at_s": float(bad[0] * ds.dt) if bad.size else None,
               "final_trans_err_m": float(r_trans[-1]),
               "final_rot_err_rad": float(r_rot[-1]),
               "max_trans_err_m": float(np.nanmax(r_trans)),
               "max_rot_err_rad": float(np.nanmax(r_rot))}
    arrays = {"t": np.asarray(ds.t[:k], dtype=float), "u": r_u, "y": r_y, "pred": r_pred}
    return metrics, arrays


__all__ = ["library_inputs", "one_step_errors", "rollout",
           "split_errors"]
