"""When a terminal manipulation that reached its goal may end (docs/methods.md#release).

paper3's DLON lags the held terminal (the medium's drag, a time constant of seconds): when the
held terminal reaches its goal the rest of the cable is still moving, and after the release it
keeps relaxing with nothing in control (``max_release_drift_m``), which no model of
ydot = B(y) u predicts and which can carry a free terminal into a clearance.

- ``immediate`` (the paper's): mate and release at the first sample at the goal.
- ``settled`` (ours): keep the terminal held and the TM-MPC running, with the same goal, until
  no free terminal moves more than ``settle_tol`` per control period (on measured poses), at
  most ``settle_max_s``; then mate and release. The relaxation then happens while the MPC still
  has its clearance constraints (it may leave the goal to keep a free terminal clear; the
  dwell restarts when it is back), and the release changes nothing: the mate fixes the
  terminal where the gripper held it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

RELEASES = ("immediate", "settled")


@dataclass
class ReleaseGate:
    """Decides, at each sample at the goal, whether the TM may end now.

    Parameters
    ----------
    rule : ``"immediate"`` or ``"settled"``.
    settle_tol : m per control period.
    max_periods : the longest dwell, control periods.

    Attributes
    ----------
    dwell_ : control periods spent at the goal so far (consecutive).
    """

    rule: str
    settle_tol: float
    max_periods: int
    dwell_: int = 0
    _prev: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.rule not in RELEASES:
            raise ValueError(f"release must be one of {RELEASES}, got {self.rule!r}")

    def reset(self) -> None:
        """Not at the goal (or a new TM): the dwell starts again."""
        self.dwell_, self._prev = 0, None

    def ready(self, y: np.ndarray, free: np.ndarray) -> bool:
        """At the goal with poses ``y`` (n_t, 3); ``free`` (n_t,) the free terminals whose
        pose was measured now. True: mate and release."""
        if self.rule == "immediate":
            return True
        prev, self._prev = self._prev, y.copy()
        self.dwell_ += 1
        if self.dwell_ > self.max_periods:
            return True
        if prev is None:
            return False
        moved = float(np.abs(y[free, :2] - prev[free, :2]).max(initial=0.0))
        return moved < self.settle_tol
