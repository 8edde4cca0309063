"""Planar rigid-body (SE(2)) helpers on poses [x, y, theta] (m, m, rad), vectorised over (...)."""

from __future__ import annotations

import numpy as np


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to (-pi, pi]."""
    a = np.asarray(a, dtype=float)
    w = np.mod(a + np.pi, 2 * np.pi) - np.pi
    return np.where(w == -np.pi, np.pi, w)


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose ``b`` (given in ``a``'s frame) expressed in the world: a ⊕ b, shape (..., 3)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack([a[..., 0] + c * b[..., 0] - s * b[..., 1],
                     a[..., 1] + s * b[..., 0] + c * b[..., 1],
                     a[..., 2] + b[..., 2]], axis=-1)


def inverse(a: np.ndarray) -> np.ndarray:
    """The inverse pose: inverse(a) ⊕ a = identity, shape (..., 3)."""
    a = np.asarray(a, float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    return np.stack([-c * a[..., 0] - s * a[..., 1], s * a[..., 0] - c * a[..., 1], -a[..., 2]],
                    axis=-1)


def relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose of ``b`` in ``a``'s frame (both given in the world): inverse(a) ⊕ b."""
    return compose(inverse(a), b)
