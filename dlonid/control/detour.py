"""The detour planner (ours; docs/methods.md#planners): stall_aware, plus an intermediate
goal after a stall.

A stall is the held terminal not following the command while its cable is caught: hooked on
a cylinder (an obstacle, or a receptacle standing in the way) or pulled taut against a mated
terminal. ``stall_aware`` then passes the terminal over and tries another; ``detour`` first
tries the same terminal once more, from the state the cable relaxed to, through a waypoint
(a *via* pose) to one side of its straight path, and continues to its goal from there within
the same TM (the MPC's goal switches at the via; nothing is released). Which side:

- the *hook* is the cylinder nearest (surface distance) to the stalled terminal's trailing
  cable, taken as the segments from where it stalled to every other terminal (the controller
  knows only the terminal poses, not the cable's shape);
- the via is ``install.stall.detour_m`` to the side of the straight start-goal line away
  from the hook, at the point of that line where the stall was; with no cylinder within
  ``detour_m`` of the trailing cable (nothing to go around: a taut branch to a mated terminal)
  it is on the side away from the mated terminals' centroid, which slackens that branch;
- it is moved toward the start-goal line until it is within ``mpc.reach_fraction`` of the
  cable length from every mated terminal's goal and clear of every cylinder, else no detour.

A detour that fails too is remembered like any failed TM; the next detour of that terminal
(before the next mate) goes to the other side. Everything else (the memory, the bound of
``max_failures`` failed TMs per terminal between mates, the verdict) is stall_aware's.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from dlonid.control.constraints import Clearance
from dlonid.control.planners import Choice, PlannerSpec, register
from dlonid.control.stall_aware import StallAwarePlanner


def _segment_distance(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance of point c (2,) from segment a-b, m."""
    ab = b - a
    s = float(np.clip((c - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0))
    return float(np.hypot(*(a + s * ab - c)))


def via_point(geom: Clearance, y_stall: np.ndarray, y_now: np.ndarray, held: int,
              goal: np.ndarray, mated: Iterable[int], anchors: dict[int, np.ndarray],
              reach: np.ndarray | None, offset_m: float, side: int = 0) -> np.ndarray | None:
    """The intermediate goal after ``held`` stalled (module docstring), or None.

    Parameters
    ----------
    geom : the cylinders (obstacles and receptacles).
    y_stall, y_now : (n_t, 3) poses where the TM stalled and after the cable relaxed, m / rad.
    held : the terminal to move; ``goal`` (3,) its goal pose.
    mated : the mated terminals; ``anchors`` their goals.
    reach : (n_t, n_t) how far apart two terminals may be (the MPC's reach bound:
        ``mpc.reach_fraction`` x the cable between them), m; None: not checked.
    offset_m : how far to the side of the straight path, m.
    side : 0 for the side away from the hook; 1 for the other one (the second detour).

    Returns
    -------
    (3,) via pose (the goal's orientation), or None when no admissible via exists.
    """
    p0, g = np.asarray(y_now, float)[held, :2], np.asarray(goal, float)
    ps = np.asarray(y_stall, float)[held, :2]
    span = g[:2] - p0
    length = float(np.hypot(*span))
    if length < 1e-6:
        return None
    d = span / length
    n = np.array([-d[1], d[0]])  # left of the start-goal line
    others = [j for j in range(len(y_stall)) if j != held]
    mated = sorted(mated)
    hooks = [(min(_segment_distance(c, ps, np.asarray(y_stall, float)[j, :2])
                  for j in others) - r, c) for c, r in zip(geom.centres, geom.r_o, strict=True)]
    hook = min(hooks, key=lambda h: h[0], default=None)
    if hook is not None and hook[0] < offset_m:
        away = -np.sign((hook[1] - p0) @ n) or 1.0
    elif mated:
        centroid = np.mean([anchors[m][:2] for m in mated], axis=0)
        away = -np.sign((centroid - p0) @ n) or 1.0
    else:
        return None
    sign = away if side == 0 else -away
    # along the line: where the stall was (not behind the start, not beyond the goal)
    s = float(np.clip((ps - p0) @ d, 0.0, length))
    base = p0 + s * d
    for frac in (1.0, 0.75, 0.5, 0.25):
        w = base + sign * frac * offset_m * n
        reach_ok = reach is None or all(
            np.hypot(*(w - anchors[m][:2])) <= reach[held, m] for m in mated)
        clear = bool(np.all(np.hypot(*(geom.centres - w).T) > geom.r_to)) if geom.n_circles \
            else True
        if reach_ok and clear:
            return np.array([w[0], w[1], float(goal[2])])
    return None


class DetourPlanner(StallAwarePlanner):
    """stall_aware, and after a stall the same terminal once more through a via point.

    Parameters
    ----------
    stall : the ``install.stall`` section (stall_aware's fields, and ``detour_m``: how far to
        the side the via is, m).
    """

    def __init__(self, stall: Any) -> None:
        super().__init__(stall)
        self.detour_m = float(stall.detour_m)

    def reset(self, geom: Clearance, candidates: Iterable[int],
              goals: dict[int, np.ndarray] | None = None, reach: np.ndarray | None = None
              ) -> None:
        super().reset(geom, candidates, goals, reach)
        self.pending_: tuple[int, np.ndarray] | None = None  # (terminal, poses at its stall)
        self.detours_: list[tuple[int, frozenset[int]]] = []  # (terminal, mated) of each

    def choose(self, y: np.ndarray, mated: Iterable[int]) -> Choice:
        mated_set = frozenset(mated)
        pending, self.pending_ = self.pending_, None
        if pending is not None and self.goals_:
            t, y_stall = pending
            mine = [f for f in self.failures_ if f.terminal == t and f.mated == mated_set]
            if t in self.graspable_now(y, mated_set) and len(mine) < self.max_failures:
                side = self.detours_.count((t, mated_set)) % 2
                via = via_point(self.geom_, y_stall, y, t, self.goals_[t], mated_set,
                                self.goals_, self.reach_, self.detour_m, side)
                if via is not None:
                    self.detours_.append((t, mated_set))
                    return Choice(t, via=(float(via[0]), float(via[1]), float(via[2])))
        return super().choose(y, mated)

    def tm_ended(self, terminal: int, y_start: np.ndarray, mated: Iterable[int],
                 outcome: str, y_end: np.ndarray | None = None) -> None:
        super().tm_ended(terminal, y_start, mated, outcome, y_end)
        if outcome == "stall" and y_end is not None:
            self.pending_ = (terminal, np.array(y_end, float))


register(PlannerSpec("detour", DetourPlanner, "ours: stall_aware, and after a stall the same "
                     "terminal once more through an intermediate goal beside its path, away "
                     "from the cylinder its cable is caught on"))

__all__ = ["DetourPlanner", "via_point"]
