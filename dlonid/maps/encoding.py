"""The output encoding of paper SIII-B (docs/methods.md#output-maps): free terminals relative to
the held one, sin/cos.

y_rel = [(^h rho_t^sc)^T for every free terminal t, in terminal order], with ^h rho_t the pose of
terminal t in the held terminal h's frame and rho^sc = [x, y, sin theta, cos theta]. Its inverse
turns y_rel back into world-frame poses given the held terminal's pose (which is measured).
Nothing here assumes three terminals or that terminal 0 is held.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dlonid import se2
from dlonid.errors import DataError

#: Width of one encoded pose rho^sc = [x, y, sin theta, cos theta].
SC_WIDTH = 4


def free_terminals(n_terminals: int, held_terminal: int) -> tuple[int, ...]:
    """Indices of the terminals that are not held, in increasing order."""
    if not 0 <= held_terminal < n_terminals:
        raise DataError(f"held terminal {held_terminal} is not one of 0..{n_terminals - 1}")
    return tuple(t for t in range(n_terminals) if t != held_terminal)


def poses(y: np.ndarray) -> np.ndarray:
    """View y (..., 3 n_t) as poses (..., n_t, 3)."""
    y = np.asarray(y, dtype=float)
    if y.shape[-1] % 3:
        raise DataError(f"y has {y.shape[-1]} columns; expected 3 per terminal")
    return y.reshape(*y.shape[:-1], y.shape[-1] // 3, 3)


def encode(y: np.ndarray, held_terminal: int) -> np.ndarray:
    """y_rel from world-frame outputs.

    Parameters
    ----------
    y : (..., 3 n_t) terminal poses [x, y, theta] in the world, m and rad.
    held_terminal : index h of the held terminal.

    Returns
    -------
    (..., 4 (n_t - 1)) free terminals' [x, y, sin theta, cos theta] in h's frame (m, -).
    """
    p = poses(y)
    free = free_terminals(p.shape[-2], held_terminal)
    rel = se2.relative(p[..., [held_terminal], :], p[..., free, :])  # (..., n_free, 3)
    sc = np.concatenate([rel[..., :2], np.sin(rel[..., 2:]), np.cos(rel[..., 2:])], axis=-1)
    return sc.reshape(*sc.shape[:-2], SC_WIDTH * len(free))


def relative_poses(y_rel: np.ndarray) -> np.ndarray:
    """Relative poses (..., n_free, 3) [x, y, theta] from y_rel, theta = atan2(sin, cos).

    The (sin, cos) pair need not have unit norm (a network's output rarely does); atan2 only
    uses its direction, and theta lies in (-pi, pi]."""
    y_rel = np.asarray(y_rel, dtype=float)
    if y_rel.shape[-1] % SC_WIDTH:
        raise DataError(f"y_rel has {y_rel.shape[-1]} columns; expected {SC_WIDTH} per terminal")
    sc = y_rel.reshape(*y_rel.shape[:-1], y_rel.shape[-1] // SC_WIDTH, SC_WIDTH)
    return np.concatenate([sc[..., :2], np.arctan2(sc[..., 2:3], sc[..., 3:4])], axis=-1)


def decode(y_rel: np.ndarray, held_pose: np.ndarray) -> np.ndarray:
    """World-frame poses of the free terminals from y_rel and the held terminal's pose.

    Parameters
    ----------
    y_rel : (..., 4 n_free) encoded free terminals, as from :func:`encode`.
    held_pose : (..., 3) the held terminal's world pose [x, y, theta], m and rad.

    Returns
    -------
    (..., n_free, 3) free terminals' world poses; theta = theta_h + atan2(sin, cos), so it is
    continuous where theta_h is (unwrap it, or align it with a reference, for plotting).
    """
    rel = relative_poses(y_rel)
    return se2.compose(np.asarray(held_pose, dtype=float)[..., None, :], rel)


def decode_outputs(y_rel: np.ndarray, held_pose: np.ndarray, held_terminal: int) -> np.ndarray:
    """The full y (..., 3 n_t) in the world: the held pose inserted at ``held_terminal``."""
    free = decode(y_rel, held_pose)
    n_t = free.shape[-2] + 1
    out = np.empty((*free.shape[:-2], n_t, 3))
    out[..., held_terminal, :] = held_pose
    out[..., list(free_terminals(n_t, held_terminal)), :] = free
    return out.reshape(*out.shape[:-2], 3 * n_t)


def encoded_names(output_names: Sequence[str], held_terminal: int) -> tuple[str, ...]:
    """Names of y_rel's columns from the dataset's ``output_names`` (``x1, y1, theta1, ...``):
    ``x1_rel, y1_rel, sin_theta1_rel, cos_theta1_rel, ...`` (relative to the held terminal)."""
    names = list(output_names)
    if len(names) % 3:
        raise DataError(f"output_names has {len(names)} names; expected 3 per terminal")
    out: list[str] = []
    for t in free_terminals(len(names) // 3, held_terminal):
        x, y, th = names[3 * t:3 * t + 3]
        out += [f"{x}_rel", f"{y}_rel", f"sin_{th}_rel", f"cos_{th}_rel"]
    return tuple(out)


def joint_angles(x: np.ndarray, state_names: Sequence[str]) -> tuple[np.ndarray, tuple[str, ...]]:
    """Split the state x = [rho_h, theta_1 ... theta_nL] (docs/methods.md#conventions) and return
    the joint angles.

    Returns
    -------
    q : (..., n_L) joint angles, rad.
    names : their names, from ``state_names``.
    """
    x = np.asarray(x, dtype=float)
    if x.shape[-1] < 4 or len(state_names) != x.shape[-1]:
        raise DataError(f"/x has {x.shape[-1]} columns and {len(state_names)} state names; "
                        "expected the held pose (3 columns) followed by at least one joint angle")
    return x[..., 3:], tuple(state_names[3:])
