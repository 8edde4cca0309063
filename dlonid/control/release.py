"""When a terminal manipulation that reached its goal may end (docs/methods.md#release).

paper3's DLON lags the held terminal (the medium's drag, a time constant of seconds): when the
held terminal reaches its goal the rest of the cable is still moving, and after the release it
keeps relaxing with nothing in control (``max_release_drift_m``), which no model of
ydot = B(y) u predicts and which can carry a free terminal into a clearance.

- ``immediate`` (the paper's): mate and release at the first sample at the goal.
- ``settled`` (ours): keep the terminal held and the TM-MPC running, with the same goal, until
  no free terminal moves more than ``settle_tol`` per control period (on measured poses), at
  most ``max_periods``; then mate and release. The relaxation then happens while the MPC still
  has its clearance constraints (it may leave the goal to keep a free terminal clear; the
  dwell restarts when it is back), and the release changes nothing: the mate fixes the
  terminal where the gripper held it.
- ``predicted`` (ours): release at once when the predicted rest of the relaxation keeps every
  free terminal clear, else hold as ``settled`` does until it does. The prediction is a
  first-order relaxation: a free terminal moving at v (its mean velocity over the last
  ``window`` periods, measured) still travels v tau (``tau`` the cable's relaxation time
  constant, s); clear means c_t(rho_t + v tau) <= -``margin`` for every free terminal t.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

RELEASES = ("immediate", "settled", "predicted")


@dataclass
class ReleaseGate:
    """Decides, at each sample at the goal, whether the TM may end now.

    Parameters
    ----------
    rule : ``"immediate"`` or ``"settled"``.
    settle_tol : m per control period.
    max_periods : the longest dwell, control periods.
    dt : control period, s (``predicted``).
    tau : relaxation time constant, s (``predicted``).
    margin : clearance kept by the predicted rest poses, m (``predicted``).
    window : periods over which a free terminal's velocity is averaged (``predicted``).

    Attributes
    ----------
    dwell_ : control periods spent at the goal so far (consecutive).
    """

    rule: str
    settle_tol: float
    max_periods: int
    dt: float = 1 / 30
    tau: float = 4.0
    margin: float = 0.001
    window: int = 5
    dwell_: int = 0
    _prev: np.ndarray | None = field(default=None, repr=False)
    _hist: deque = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.rule not in RELEASES:
            raise ValueError(f"release must be one of {RELEASES}, got {self.rule!r}")
        self._hist = deque(maxlen=self.window + 1)

    def start(self) -> None:
        """A new TM: no history."""
        self.reset()
        self._hist.clear()

    def observe(self, y: np.ndarray, valid: np.ndarray) -> None:
        """Every control sample of the TM (``predicted``): the velocity history."""
        if self.rule == "predicted":
            self._hist.append((y.copy(), valid.copy()))

    def clear_after(self, y: np.ndarray, free: np.ndarray,
                    clearance: Callable[[np.ndarray], np.ndarray]) -> bool:
        """True when the free terminals' predicted rest poses keep ``margin`` to every
        clearance; ``clearance`` maps poses (n_t, 3) to per-terminal c (n_t,)."""
        if len(self._hist) <= self.window:
            return False
        y0, v0 = self._hist[0]
        ok = free & v0
        rest = y.copy()
        rest[ok, :2] += (y[ok, :2] - y0[ok, :2]) / (self.window * self.dt) * self.tau
        return bool(np.all(clearance(rest)[ok] <= -self.margin)) and ok.sum() == free.sum()

    def reset(self) -> None:
        """Not at the goal (or a new TM): the dwell starts again."""
        self.dwell_, self._prev = 0, None

    def ready(self, y: np.ndarray, free: np.ndarray,
              clearance: Callable[[np.ndarray], np.ndarray] | None = None) -> bool:
        """At the goal with poses ``y`` (n_t, 3); ``free`` (n_t,) the free terminals whose
        pose was measured now; ``clearance`` as in :meth:`clear_after` (``predicted``).
        True: mate and release."""
        if self.rule == "immediate":
            return True
        if self.rule == "predicted" and clearance is not None and self.clear_after(
                y, free, clearance):
            return True
        prev, self._prev = self._prev, y.copy()
        self.dwell_ += 1
        if self.dwell_ > self.max_periods:
            return True
        if prev is None:
            return False
        moved = float(np.abs(y[free, :2] - prev[free, :2]).max(initial=0.0))
        return moved < self.settle_tol
