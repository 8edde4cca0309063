"""Stall detection: the held terminal not following the command (docs/methods.md#planners).

The gripper is a force-limited constraint (``install.hold_max_force``): when the cable is caught
on an obstacle or pulled taut, the gripper's reference runs on while the terminal stays behind,
and no output model notices (their held rows are the identity, ydot_h = u). The detector reads
only what the controller has: the measured held-terminal positions and the inputs it commanded.

Over the last ``window_s`` seconds it compares the commanded translation d_cmd = sum(u_xy dt)
with the measured one d_meas = p_h(k) - p_h(k - W), and calls it a stall when

    |d_cmd| >= min_command_m   and   (d_meas . d_cmd) / |d_cmd| < ratio |d_cmd|,

i.e. a command large enough to be told from the MPC's slow approach near the goal, of which the
terminal followed less than ``ratio`` along the commanded direction.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StallCheck:
    """One window's numbers: commanded and followed translation, m (along the command)."""

    commanded_m: float
    followed_m: float

    def describe(self) -> str:
        return (f"held terminal followed {self.followed_m * 1e3:.1f} mm of "
                f"{self.commanded_m * 1e3:.1f} mm commanded")


class StallDetector:
    """Sliding-window comparison of measured held-terminal motion with the command.

    Parameters
    ----------
    window : window length, control steps (``install.stall.window_s`` times F_c).
    dt : control period, s.
    ratio : below this fraction of the commanded translation followed, it is a stall.
    min_command_m : commanded translations shorter than this over the window never are, m.
    """

    def __init__(self, window: int, dt: float, ratio: float, min_command_m: float) -> None:
        self.window, self.dt = window, dt
        self.ratio, self.min_command_m = ratio, min_command_m

    def reset(self, p0: np.ndarray) -> None:
        """Start a TM with the held terminal at ``p0`` (2,) m."""
        self.p_: deque[np.ndarray] = deque([np.asarray(p0, float)[:2].copy()],
                                           maxlen=self.window + 1)
        self.u_: deque[np.ndarray] = deque(maxlen=self.window)

    def update(self, u: np.ndarray, p: np.ndarray) -> StallCheck | None:
        """The input ``u`` (3,) applied over the last period and the held terminal's measured
        position ``p`` (2+,) after it; a :class:`StallCheck` when the full window stalls."""
        self.u_.append(np.asarray(u, float)[:2].copy())
        self.p_.append(np.asarray(p, float)[:2].copy())
        if len(self.u_) < self.window:
            return None
        cmd = np.sum(self.u_, axis=0) * self.dt
        n = float(np.hypot(*cmd))
        if n < self.min_command_m:
            return None
        followed = float((self.p_[-1] - self.p_[0]) @ cmd) / n
        return StallCheck(n, followed) if followed < self.ratio * n else None


__all__ = ["StallCheck", "StallDetector"]
