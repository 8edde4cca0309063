"""Clearance back-off of the TM-MPC: how much further each free terminal's clearance rows are
tightened, stage by stage, for the error of the model's prediction of that terminal
(docs/methods.md#the-clearance-back-off).

The TM-MPC keeps the *predicted* free terminals clear of every circle; when the model
mispredicts a free terminal by e per period the plant's terminal can be up to j e inside a
clearance that holds in a j-step prediction. A back-off rule turns what the controller has
measured of its own model's errors into a tightening b[j, i] >= 0, m, of active terminal i's
clearance radii at stage j + 1 (the held terminal's rows are never backed off: rho_dot_h = u
is exact). The rules, on :data:`REGISTRY` (``MpcConfig.backoff``):

- ``none``: the paper's, no back-off (the formulation has no back-off parameters at all, so
  the runs are those of the paper's TM-MPC bit for bit).
- ``tube``: the one-step residual of every free terminal, r_k = |p_k - p_hat_k| (measured
  planar position against the model's one-step prediction from the previous measurement and
  the input applied), bounded by its running maximum over the last ``backoff_window``
  periods, e; the bound grown over the horizon as a worst-case drift, b_j = min(j e,
  ``backoff_max_m``) (a tube-MPC-style margin for an error that persists over the
  prediction).
- ``gain``: the same residuals divided by the held terminal's measured displacement over
  the period, kappa = max over the window of r_k / max(|dp_h,k|, ``backoff_floor_m``) (how
  many mm the model is wrong per mm the held terminal moves); b_j = min(kappa d_j,
  ``backoff_max_m``) with d_j the held terminal's planned displacement from its measured
  position at stage j, read off the previous solution (the back-off falls as the plan slows
  the held terminal, so the controller can trade speed for margin).
- ``coast``: not the error of the one-step prediction but of its response: the quasi-static
  models move a free terminal with the held one at once, while the cable lets it coast on
  (measured: after the MPC reverses a free terminal's predicted motion the terminal goes on
  for about 0.1 s). Each free terminal's approach speed towards its nearest circle, v (the
  measured displacement over the last ``backoff_window`` periods, at most 3, per second,
  towards that circle's centre, 0 when moving away), tightens every stage by
  b = min(v ``backoff_coast_s``, ``backoff_max_m``): the distance it would coast.

Every rule is pure numpy: :meth:`Backoff.observe` takes the poses the controller measured and
the pose its model predicted; :meth:`Backoff.margins` returns b (N, n_active).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from dlonid.registry import Registry

#: The modules that register the shipped rules.
BACKOFF_MODULES: tuple[str, ...] = ("dlonid.control.backoff",)


class Backoff:
    """A back-off rule's state over one TM (one held terminal, one mated set).

    Parameters
    ----------
    N : horizon, stages.
    window : periods of the running bound (>= 1).
    max_m : the largest back-off of any row, m.
    floor_m : ``gain``: the smallest held-terminal displacement a residual is divided by, m.
    coast_s : ``coast``: how long a free terminal is assumed to coast on, s.
    dt : control period, s.
    centres, r_to : ``coast``: the circles (n_o, 2), m, and their safety radii (n_o,), m.

    The rule's residuals are those of the *free* active terminals (``start``'s ``free``).
    """

    #: whether the rule tightens at all (``none`` does not: the MPC then omits the block)
    active: bool = True

    def __init__(self, N: int, window: int, max_m: float, floor_m: float,
                 coast_s: float = 0.1, dt: float = 1 / 30,
                 centres: np.ndarray | None = None, r_to: np.ndarray | None = None) -> None:
        if N < 1 or window < 1 or not max_m > 0 or not floor_m > 0 or not coast_s > 0 \
                or not dt > 0:
            raise ValueError("back-off needs N >= 1, window >= 1, max_m, floor_m, coast_s, "
                             "dt > 0")
        self.N, self.window = int(N), int(window)
        self.max_m, self.floor_m = float(max_m), float(floor_m)
        self.coast_s, self.dt = float(coast_s), float(dt)
        self.centres = np.zeros((0, 2)) if centres is None else np.asarray(centres, float)
        self.r_to = np.zeros(0) if r_to is None else np.asarray(r_to, float)
        self.start([], [], 0)

    def start(self, active: Sequence[int], free: Sequence[int], held: int) -> None:
        """A new TM: ``active`` the terminals in the MPC's state (in its order), ``free`` the
        ones among them that are not held; forget every residual."""
        self.active_, self.held_ = list(active), int(held)
        self.free_idx_ = [i for i, t in enumerate(self.active_) if t in set(free)]
        self.hist_: list[deque[float]] = [deque(maxlen=self.window) for _ in self.free_idx_]

    def observe(self, y: np.ndarray, y_prev: np.ndarray | None, y_pred: np.ndarray | None
                ) -> None:
        """One period's residuals: y (n_t, 3) the poses measured now, y_prev the poses the
        last input was computed from, y_pred (n_t, 3) the model's prediction of y from them
        (None: no prediction yet this TM)."""
        if y_pred is None or y_prev is None:
            return
        y, y_pred, y_prev = (np.asarray(a, float) for a in (y, y_pred, y_prev))
        dh = float(np.hypot(*(y[self.held_, :2] - y_prev[self.held_, :2])))
        for q, i in zip(self.hist_, self.free_idx_, strict=True):
            t = self.active_[i]
            r = float(np.hypot(*(y[t, :2] - y_pred[t, :2])))
            if np.isfinite(r):
                q.append(self._scaled(r, dh))

    def _scaled(self, r: float, dh: float) -> float:
        return r

    def bound(self) -> np.ndarray:
        """(n_free,) the running bound of each free terminal's residual (m, or m/m)."""
        return np.array([max(q, default=0.0) for q in self.hist_])

    def margins(self, plan_disp: np.ndarray | None = None) -> np.ndarray:
        """b (N, n_active), m: the extra tightening of each active terminal's clearance rows
        at stages 1..N. ``plan_disp`` (N,): the held terminal's planned displacement from its
        measured position at stages 1..N, m (``gain``; None: no plan yet)."""
        b = np.zeros((self.N, len(self.active_)))
        grow = self._growth(plan_disp)
        for e, i in zip(self.bound(), self.free_idx_, strict=True):
            b[:, i] = np.minimum(e * grow, self.max_m)
        return b

    def _growth(self, plan_disp: np.ndarray | None) -> np.ndarray:
        return np.arange(1, self.N + 1, dtype=float)


class CoastBackoff(Backoff):
    """b = min(v coast_s, max_m) at every stage, v the free terminal's measured approach speed
    towards its nearest circle (m/s, >= 0)."""

    def start(self, active: Sequence[int], free: Sequence[int], held: int) -> None:
        super().start(active, free, held)
        self.pos_: list[deque[np.ndarray]] = [deque(maxlen=min(self.window, 3) + 1)
                                              for _ in self.free_idx_]
        self.speed_ = np.zeros(len(self.free_idx_))

    def observe(self, y: np.ndarray, y_prev: np.ndarray | None, y_pred: np.ndarray | None
                ) -> None:
        y = np.asarray(y, float)
        for k, (q, i) in enumerate(zip(self.pos_, self.free_idx_, strict=True)):
            p = y[self.active_[i], :2]
            q.append(p.copy())
            v = (q[-1] - q[0]) / (self.dt * (len(q) - 1)) if len(q) > 1 else np.zeros(2)
            self.speed_[k] = self._approach(p, v)

    def _approach(self, p: np.ndarray, v: np.ndarray) -> float:
        """Speed of a terminal at p (2,) with velocity v (2,) towards its nearest circle."""
        if not len(self.r_to) or not np.all(np.isfinite(v)):
            return 0.0
        d = self.centres - p
        dist = np.hypot(d[:, 0], d[:, 1])
        o = int(np.argmax(self.r_to - dist))  # the circle it is closest to violating
        return max(0.0, float(v @ d[o]) / max(float(dist[o]), 1e-9))

    def bound(self) -> np.ndarray:
        return self.speed_ * self.coast_s

    def _growth(self, plan_disp: np.ndarray | None) -> np.ndarray:
        return np.ones(self.N)


class NoBackoff(Backoff):
    """The paper's: no back-off."""

    active = False

    def margins(self, plan_disp: np.ndarray | None = None) -> np.ndarray:
        return np.zeros((self.N, len(self.active_)))


class TubeBackoff(Backoff):
    """b_j = min(j e, max_m), e the running maximum of the one-step residual (m)."""


class GainBackoff(Backoff):
    """b_j = min(kappa d_j, max_m), kappa the running maximum of residual per held-terminal
    displacement, d_j the planned displacement of the held terminal at stage j."""

    def _scaled(self, r: float, dh: float) -> float:
        return r / max(dh, self.floor_m)

    def _growth(self, plan_disp: np.ndarray | None) -> np.ndarray:
        if plan_disp is None:  # no plan yet (first solve of a TM): no back-off
            return np.zeros(self.N)
        return np.asarray(plan_disp, float).reshape(self.N)


@dataclass(frozen=True)
class BackoffSpec:
    """A registered rule: its ``MpcConfig.backoff`` name, a one-line description and the
    class built with :class:`Backoff`'s parameters."""

    name: str
    description: str
    build: Callable[..., Backoff]


REGISTRY: Registry[BackoffSpec] = Registry("clearance back-off", BACKOFF_MODULES)
REGISTRY.register(BackoffSpec("none", "the paper's: no back-off", NoBackoff))
REGISTRY.register(BackoffSpec(
    "tube", "ours: the running maximum of each free terminal's one-step residual, grown "
    "linearly over the horizon", TubeBackoff))
REGISTRY.register(BackoffSpec(
    "gain", "ours: the running maximum of the residual per metre the held terminal moved, "
    "times the held terminal's planned displacement", GainBackoff))
REGISTRY.register(BackoffSpec(
    "coast", "ours: each free terminal's measured approach speed towards its nearest circle "
    "times a coasting time, at every stage", CoastBackoff))


def names() -> tuple[str, ...]:
    """The registered rule names."""
    return tuple(REGISTRY.loaded())


def make_backoff(name: str, N: int, window: int, max_m: float, floor_m: float,
                 coast_s: float = 0.1, dt: float = 1 / 30, centres: np.ndarray | None = None,
                 r_to: np.ndarray | None = None) -> Backoff:
    """The rule ``name`` with :class:`Backoff`'s parameters (ConfigError listing the
    registered rules for an unknown name)."""
    return REGISTRY.get(name).build(N, window, max_m, floor_m, coast_s, dt, centres, r_to)


__all__ = ["BACKOFF_MODULES", "REGISTRY", "Backoff", "BackoffSpec", "CoastBackoff",
           "GainBackoff", "NoBackoff", "TubeBackoff", "make_backoff", "names"]
