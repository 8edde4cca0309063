"""The stall-aware planner (ours; docs/methods.md#planners): SELECT's order, but never the
same failure twice.

Every TM that fails (a stall, or N_bar steps without a mate that did not bring the terminal
``install.stall.progress_m`` closer to its goal) is remembered as the pair
(terminal, start state): the measured poses the TM started from and the terminals mated then.
At the next choice SELECT's order is walked and a terminal is passed over (a ``skip`` event)
when it stalled once, or gave up ``install.stall.max_give_ups`` times, from the same state (a
TM given up without a stall was still moving: a re-grasp resets the model's alpha and least
squares, and on ``paper3_blocked`` the composite's second TM of a terminal mated where the first
had given up). The same state is: the same mated set, and either no other terminal has been
manipulated since that failure (the cable has only relaxed, pushed back and forth by the
failed terminal's own TMs) or no terminal is more than ``install.stall.same_state_m`` (planar)
from where it was. The cable relaxes back after a failed TM, so without this memory the
paper's SELECT, being stateless, picks the same terminal and repeats the same TM until
``max_tms``; a pose tolerance alone does not catch that, since each stalled TM pushes the
cable a few centimetres (measured on ``paper3_blocked``, docs/notes/2026-12-15-planner.md).
The first terminal not passed over is grasped; another terminal's TM changes the state (it
moves the cable, or mates), after which the failed terminal is tried again -- at most
``install.stall.max_failures`` failed TMs per terminal with the same mated set, whatever the
poses: progress is a mate, and a terminal that failed that often since the last one is passed
over until the next. Without this bound two terminals whose failed TMs each move the cable by
more than ``same_state_m`` make new states for each other and the planner cycles between them
until ``max_tms`` (``star5_stretch``: 4 -> 1 -> 0 -> 1 -> 4 ..., docs/notes/2026-12-15-planner.md);
with it, between two mates at most (graspable terminals x ``max_failures``) TMs fail, so a run
always ends in a mate, the TM limit or a verdict. When every graspable terminal has failed
from the current state (or used its failures) the run ends with the verdict "infeasible
order" naming them, instead of spending the remaining TMs on repeats.

The loop ends a TM as soon as the stall detector fires (``stop_on_stall``), so a stalled
terminal costs ``install.stall.window_s`` seconds rather than N_bar steps.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from dlonid.control.constraints import Clearance
from dlonid.control.planners import Choice, PlannerSpec, register
from dlonid.control.select import NO_GRASPABLE, ranked

INFEASIBLE = "infeasible order"


@dataclass(frozen=True)
class Failure:
    """A TM that failed: its terminal, the (n_t, 3) poses it started from, what was mated."""

    terminal: int
    y_start: np.ndarray
    mated: frozenset[int]
    outcome: str  # give_up or stall
    index: int  # which TM of the run it was (0-based)


class StallAwarePlanner:
    """SELECT with a memory of failed (terminal, start state) pairs.

    Parameters
    ----------
    stall : the ``install.stall`` section; its ``same_state_m`` (m) is how far (planar) any
        terminal may be from a failure's start for the state to count as the same,
        ``max_give_ups`` how many give-ups from one state rule a terminal out, and
        ``max_failures`` how many failed TMs with one mated set do, from any state;
        ``progress_m`` how much closer to its goal a given-up TM must have brought its
        terminal not to count as failed, m.
    """

    stop_on_stall = True

    def __init__(self, stall: Any) -> None:
        self.same_state_m = float(stall.same_state_m)
        self.max_give_ups = int(stall.max_give_ups)
        self.max_failures = int(stall.max_failures)
        self.progress_m = float(stall.progress_m)

    def reset(self, geom: Clearance, candidates: Iterable[int],
              goals: dict[int, np.ndarray] | None = None, reach: np.ndarray | None = None
              ) -> None:
        self.geom_, self.candidates_ = geom, sorted(candidates)
        self.goals_ = {} if goals is None else {t: np.asarray(g, float)
                                                 for t, g in goals.items()}
        self.reach_ = reach
        self.failures_: list[Failure] = []
        self.history_: list[int] = []  # the terminal of every TM so far
        # closest distance to its goal, m, per (terminal, mated set): progress_m's record
        self.best_: dict[tuple[int, frozenset[int]], float] = {}

    def same_state(self, f: Failure, y: np.ndarray, mated: frozenset[int]) -> bool:
        """Whether (y, mated) is the state failure ``f`` started from (module docstring)."""
        if f.mated != mated:
            return False
        untouched = all(t == f.terminal for t in self.history_[f.index + 1:])
        moved = np.hypot(*(np.asarray(y, float)[:, :2] - f.y_start[:, :2]).T).max()
        return untouched or bool(moved <= self.same_state_m)

    def failed_from(self, terminal: int, y: np.ndarray, mated: frozenset[int]
                    ) -> tuple[Failure, str] | None:
        """The latest failure that rules ``terminal`` out from (y, mated), and why: a stall
        from this state, the ``max_give_ups``-th give-up from it, or the ``max_failures``-th
        failure with this mated set; None if it may be tried."""
        mine = [f for f in self.failures_ if f.terminal == terminal and f.mated == mated]
        if len(mine) >= self.max_failures:
            return mine[-1], f"{len(mine)} failed TMs with this mated set, the last"
        same = [f for f in mine if self.same_state(f, y, mated)]
        stalls = [f for f in same if f.outcome == "stall"]
        if stalls:
            return stalls[-1], "stall from this state"
        if len(same) >= self.max_give_ups:
            return same[-1], "give_up from this state"
        return None

    def choose(self, y: np.ndarray, mated: Iterable[int]) -> Choice:
        mated_set = frozenset(mated)
        order = ranked(self.geom_, y, mated_set, self.candidates_)
        if not order:
            return Choice(None, NO_GRASPABLE)
        skipped: list[tuple[int, str]] = []
        for t in order:
            ruled_out = self.failed_from(t, y, mated_set)
            if ruled_out is None:
                return Choice(t, skipped=tuple(skipped))
            f, why = ruled_out
            skipped.append((t, f"{why} in TM {f.index} ({f.outcome})"))
        names = ", ".join(str(t) for t, _ in skipped)
        return Choice(None, f"{INFEASIBLE}: every graspable terminal ({names}) failed from "
                      f"this state with {len(mated_set)} mated", tuple(skipped))

    def graspable_now(self, y: np.ndarray, mated: frozenset[int]) -> list[int]:
        """The graspable terminals in SELECT's order (:func:`~dlonid.control.select.ranked`)."""
        return ranked(self.geom_, y, mated, self.candidates_)

    def progressed(self, terminal: int, y_start: np.ndarray, y_end: np.ndarray | None,
                   mated: frozenset[int]) -> bool:
        """Whether a TM brought ``terminal`` at least ``install.stall.progress_m`` (planar)
        closer to its goal than it had ever been with this mated set (at a TM's start or end):
        a give-up that did is not a failure (the composite's TMs on paper3_blocked approach
        over several TMs before one mates). Against the record, not the TM's own start: the
        cable relaxes back after each release, and a TM that only regains that is a repeat."""
        g = self.goals_.get(terminal)
        if g is None or y_end is None:
            return False
        d0 = float(np.hypot(*(np.asarray(y_start, float)[terminal, :2] - g[:2])))
        d1 = float(np.hypot(*(np.asarray(y_end, float)[terminal, :2] - g[:2])))
        key = (terminal, mated)
        best = min(self.best_.get(key, d0), d0)
        self.best_[key] = min(best, d1)
        return best - d1 >= self.progress_m

    def tm_ended(self, terminal: int, y_start: np.ndarray, mated: Iterable[int],
                 outcome: str, y_end: np.ndarray | None = None) -> None:
        failed = outcome == "stall" or (outcome == "give_up" and not self.progressed(
            terminal, y_start, y_end, frozenset(mated)))
        if failed:
            self.failures_.append(Failure(terminal, np.array(y_start, float),
                                          frozenset(mated), outcome, len(self.history_)))
        self.history_.append(terminal)


register(PlannerSpec("stall_aware", StallAwarePlanner, "ours: SELECT's order, a stalled TM "
                     "ends early, a terminal that failed from the same state is passed over; "
                     "at most max_failures failed TMs per terminal between mates; all failed "
                     "-> the verdict 'infeasible order'"))
