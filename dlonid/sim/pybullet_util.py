"""Small PyBullet helpers of the simulator: planar quaternions, and silencing the C code's
output on import and connect."""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager


def quat_z(theta: float) -> tuple[float, float, float, float]:
    """The quaternion (x, y, z, w) of a rotation by theta (rad) about z."""
    return (0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2))


def yaw(q: tuple[float, float, float, float]) -> float:
    """The rotation about z (rad, in (-pi, pi]) of a quaternion (x, y, z, w)."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@contextmanager
def native_output_silenced() -> Iterator[None]:
    """Silence what PyBullet's C code prints on import and connect ("argv[0]=", build time),
    which would otherwise corrupt the CLI's stdout."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
