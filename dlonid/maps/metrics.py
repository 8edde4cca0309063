"""Table I error metrics (docs/methods.md#output-maps) on encoded outputs y_rel and on joint angles.

Translational error: mean over samples and free terminals of the Euclidean distance between
predicted and recorded positions, m. Rotational error: mean absolute wrapped difference between
atan2(sin, cos) of the prediction and the recorded angle, rad. Both are invariant to the frame
(held-terminal frame or world), so they are computed on y_rel directly. Joint-angle error: mean
absolute wrapped difference over samples and joints, rad.
"""

from __future__ import annotations

import numpy as np

from dlonid.maps.encoding import relative_poses
from dlonid.se2 import wrap_angle


def pose_errors(y_rel_pred: np.ndarray, y_rel_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample, per-terminal errors of encoded outputs.

    Parameters
    ----------
    y_rel_pred, y_rel_true : (..., 4 n_free) encoded outputs.

    Returns
    -------
    trans : (..., n_free) Euclidean position errors, m.
    rot : (..., n_free) absolute wrapped angle errors, rad, in [0, pi].
    """
    p, t = relative_poses(y_rel_pred), relative_poses(y_rel_true)
    trans = np.linalg.norm(p[..., :2] - t[..., :2], axis=-1)
    rot = np.abs(wrap_angle(p[..., 2] - t[..., 2]))
    return trans, rot


def pose_error_summary(y_rel_pred: np.ndarray, y_rel_true: np.ndarray) -> dict[str, object]:
    """Mean translational / rotational errors, overall and per free terminal, plus the 95th
    percentiles (the mean alone hides a tail)."""
    trans, rot = pose_errors(y_rel_pred, y_rel_true)
    trans = trans.reshape(-1, trans.shape[-1])
    rot = rot.reshape(-1, rot.shape[-1])
    return {
        "trans_err_m": float(trans.mean()),
        "rot_err_rad": float(rot.mean()),
        "trans_err_p95_m": float(np.percentile(trans, 95)),
        "rot_err_p95_rad": float(np.percentile(rot, 95)),
        "trans_err_per_terminal_m": [float(v) for v in trans.mean(axis=0)],
        "rot_err_per_terminal_rad": [float(v) for v in rot.mean(axis=0)],
    }


def joint_errors(q_pred: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """Absolute wrapped joint-angle errors (..., n_L), rad."""
    return np.abs(wrap_angle(np.asarray(q_pred, float) - np.asarray(q_true, float)))


def joint_error_summary(q_pred: np.ndarray, q_true: np.ndarray) -> dict[str, float]:
    """Mean (Table I's number), 95th percentile and worst-joint mean of joint-angle errors."""
    e = joint_errors(q_pred, q_true)
    e = e.reshape(-1, e.shape[-1])
    return {"rot_err_rad": float(e.mean()), "rot_err_p95_rad": float(np.percentile(e, 95)),
            "rot_err_worst_joint_rad": float(e.mean(axis=0).max())}
