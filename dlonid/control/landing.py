"""The landing planner (ours; docs/methods.md#planners): stall_aware, with the graspable
terminals tried first whose TM the rigid-body prediction says leaves every other free
terminal clear.

On random problems the paper's SELECT (the terminal closest to violation first) often takes a
terminal whose TM drags the others, as a stiff cable does, into clearance rings -- every goal
lies inside its own receptacle's ring, so a free terminal carried towards its goal meets the
ring first -- and the TM-MPC then stops the held terminal 3-4 cm short of its goal to keep
them out: a deadlock that repeats for every such terminal (random50, rigid:
docs/notes/2026-12-24-random50.md). The planner reads only what the controller has (measured
terminal poses, the goals and the circles), no model of the DLON: for each graspable
terminal i, the SE(2) motion T_i that takes it from its measured pose to its goal is applied
to every other free terminal (the cable moved as a rigid body, the paper's rigid model), and
i's *landing clearance* is the largest c_{t,o} of those predicted poses. Terminals whose
landing clearance is below ``-install.stall.landing_margin_m`` are tried first, in SELECT's
order; the others follow, in SELECT's order. A mated terminal does not move, so with
terminals mated the prediction is rough (the cable bends about them); it only orders the
candidates, and stall_aware's memory, bound and verdict apply unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dlonid.control.constraints import Clearance, terminal_clearance
from dlonid.control.planners import PlannerSpec, register
from dlonid.control.stall_aware import StallAwarePlanner
from dlonid.se2 import compose, inverse


def landing_clearance(geom: Clearance, y: np.ndarray, terminal: int, goal: np.ndarray,
                      free: list[int]) -> float:
    """The largest c_{t,o}, m, of the free terminals ``free`` (``terminal`` left out) after
    the rigid motion taking ``terminal`` from its pose in ``y`` (n_t, 3) to ``goal`` (3,);
    -inf when no other terminal is free or there are no circles."""
    others = [j for j in free if j != terminal]
    if not others:
        return -np.inf
    motion = compose(np.asarray(goal, float), inverse(np.asarray(y, float)[terminal]))
    moved = np.asarray(y, float).copy()
    moved[others] = compose(motion, moved[others])
    return float(np.max(terminal_clearance(geom, moved)[others]))


class LandingPlanner(StallAwarePlanner):
    """stall_aware with the candidates reordered by their landing clearance (module
    docstring).

    Parameters
    ----------
    stall : the ``install.stall`` section (stall_aware's fields, and ``landing_margin_m``:
        how far clear, m, the other free terminals must be predicted to land).
    """

    def __init__(self, stall: Any) -> None:
        super().__init__(stall)
        self.landing_margin_m = float(stall.landing_margin_m)

    def order(self, y: np.ndarray, mated: frozenset[int]) -> list[int]:
        base = super().order(y, mated)
        free = [t for t in range(len(y)) if t not in mated]
        clear = {t: t in self.goals_ and landing_clearance(
            self.geom_, y, t, self.goals_[t], free) < -self.landing_margin_m for t in base}
        return [t for t in base if clear[t]] + [t for t in base if not clear[t]]


register(PlannerSpec("landing", LandingPlanner, "ours: stall_aware, trying first the "
                     "terminals whose TM (the cable moved as a rigid body) leaves every other "
                     "free terminal clear of the clearance rings"))

__all__ = ["LandingPlanner", "landing_clearance"]
