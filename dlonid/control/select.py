"""SELECT: the sequence planner's choice of the next terminal to hold (paper eq. SELECT,
docs/methods.md#select).

Among the free, un-mated terminals that are graspable (every c_{t,o} < 0 and inside W), choose
the one closest to violation, i.e. with the largest max_o c_{t,o}; none graspable -> None (stop).
The paper's formula reads as the opposite extreme; its text ("selects the terminal closest to
constraint violation") and its physical experiment (a terminal pulled out of a receptacle's
clearance by manipulating another) describe this rule. Ties go to the lowest index.

Registered as the planner ``paper`` (:mod:`dlonid.control.planners`): stateless, SELECT at every
choice, no memory of failed TMs, a stalled TM runs on to N_bar as Algorithm 1 says.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from dlonid.control.constraints import Clearance, in_workspace, terminal_clearance
from dlonid.control.planners import Choice, PlannerSpec, register


def graspable(geom: Clearance, y: np.ndarray, mated: Iterable[int] = (),
              candidates: Iterable[int] | None = None) -> np.ndarray:
    """(n_t,) bool: terminal t is un-mated, a candidate, clear of every circle (all
    c_{t,o} < 0) and inside W. ``y`` is (n_t, 3); ``candidates`` default to all terminals."""
    y = np.asarray(y, float)
    n_t = y.shape[0]
    ok = (terminal_clearance(geom, y) < 0.0) & in_workspace(geom, y)
    mask = np.zeros(n_t, bool)
    mask[list(range(n_t)) if candidates is None else list(candidates)] = True
    mask[list(mated)] = False
    return ok & mask


def ranked(geom: Clearance, y: np.ndarray, mated: Iterable[int] = (),
           candidates: Iterable[int] | None = None) -> list[int]:
    """The graspable terminals in SELECT's order: closest to violation (largest
    max_o c_{t,o}) first, ties to the lowest index; [] when none is graspable."""
    ok = graspable(geom, y, mated, candidates)
    ct = terminal_clearance(geom, np.asarray(y, float))
    # -inf (no circles at all) is still a valid choice: pick the lowest index then.
    score = np.nan_to_num(ct, neginf=-1e300)
    idx = np.flatnonzero(ok)
    return [int(t) for t in idx[np.argsort(-score[idx], kind="stable")]]


def select(geom: Clearance, y: np.ndarray, mated: Iterable[int] = (),
           candidates: Iterable[int] | None = None) -> int | None:
    """The graspable terminal closest to violation (largest max_o c_{t,o}), or None.

    Parameters
    ----------
    geom : circles and workspace.
    y : (n_t, 3) measured terminal poses (nothing is held while SELECT runs).
    mated : terminals already installed.
    candidates : terminals that still need installing (those with a receptacle); default all.
    """
    order = ranked(geom, y, mated, candidates)
    return order[0] if order else None


NO_GRASPABLE = "no graspable terminal left"


class PaperPlanner:
    """The paper's SELECT as a planner: stateless; a stall does not end the TM."""

    stop_on_stall = False

    def __init__(self, stall: Any = None) -> None:
        self.stall = stall  # unused: the paper's planner compares no start states

    def reset(self, geom: Clearance, candidates: Iterable[int], goals: Any = None,
              reach: Any = None) -> None:
        """Start a run; ``goals`` and ``reach`` are not used (SELECT reads only c(y))."""
        self.geom_, self.candidates_ = geom, sorted(candidates)

    def choose(self, y: np.ndarray, mated: Iterable[int]) -> Choice:
        t = select(self.geom_, y, mated, self.candidates_)
        return Choice(t, "" if t is not None else NO_GRASPABLE)

    def tm_ended(self, terminal: int, y_start: np.ndarray, mated: Iterable[int],
                 outcome: str, y_end: np.ndarray | None = None) -> None:
        """Nothing is remembered (Algorithm 1 is stateless)."""


register(PlannerSpec("paper", PaperPlanner, "the paper's SELECT at every choice, stateless; "
                     "a stalled TM runs to N_bar"))
