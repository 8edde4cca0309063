"""The stall-aware planner (ours; docs/methods.md#planners): SELECT's order, but never the
same failure twice.

Every TM that fails (a stall, or N_bar steps without a mate) is remembered as the pair
(terminal, start state): the measured poses the TM started from and the terminals mated then.
At the next choice SELECT's order is walked and a terminal is passed over (a ``skip`` event)
when it failed from the same state: the same mated set, and either no other terminal has been
manipulated since that failure (the cable has only relaxed, pushed back and forth by the
failed terminal's own TMs) or no terminal is more than ``install.stall.same_state_m`` (planar)
from where it was. The cable relaxes back after a failed TM, so without this memory the
paper's SELECT, being stateless, picks the same terminal and repeats the same TM until
``max_tms``; a pose tolerance alone does not catch that, since each stalled TM pushes the
cable a few centimetres (measured on ``paper3_blocked``, docs/notes/2026-12-15-planner.md).
The first terminal not passed over is grasped; another terminal's TM changes the state (it
moves the cable, or mates), after which the failed terminal is tried again. When every
graspable terminal has failed from the current state the run ends with the verdict
"infeasible order" naming them, instead of spending the remaining TMs on repeats.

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
        terminal may be from a failure's start for the state to count as the same.
    """

    stop_on_stall = True

    def __init__(self, stall: Any) -> None:
        self.same_state_m = float(stall.same_state_m)

    def reset(self, geom: Clearance, candidates: Iterable[int]) -> None:
        self.geom_, self.candidates_ = geom, sorted(candidates)
        self.failures_: list[Failure] = []
        self.history_: list[int] = []  # the terminal of every TM so far

    def failed_from(self, terminal: int, y: np.ndarray, mated: frozenset[int]
                    ) -> Failure | None:
        """The remembered failure of ``terminal`` from a state the same as (y, mated)."""
        for f in reversed(self.failures_):  # the latest first
            if f.terminal != terminal or f.mated != mated:
                continue
            untouched = all(t == terminal for t in self.history_[f.index + 1:])
            moved = np.hypot(*(np.asarray(y, float)[:, :2] - f.y_start[:, :2]).T).max()
            if untouched or moved <= self.same_state_m:
                return f
        return None

    def choose(self, y: np.ndarray, mated: Iterable[int]) -> Choice:
        mated_set = frozenset(mated)
        order = ranked(self.geom_, y, mated_set, self.candidates_)
        if not order:
            return Choice(None, NO_GRASPABLE)
        skipped: list[tuple[int, str]] = []
        for t in order:
            f = self.failed_from(t, y, mated_set)
            if f is None:
                return Choice(t, skipped=tuple(skipped))
            skipped.append((t, f"{f.outcome} from this state in TM {f.index}"))
        names = ", ".join(str(t) for t, _ in skipped)
        return Choice(None, f"{INFEASIBLE}: every graspable terminal ({names}) failed from "
                      f"this state with {len(mated_set)} mated", tuple(skipped))

    def tm_ended(self, terminal: int, y_start: np.ndarray, mated: Iterable[int],
                 outcome: str) -> None:
        if outcome != "mate":
            self.failures_.append(Failure(terminal, np.array(y_start, float),
                                          frozenset(mated), outcome, len(self.history_)))
        self.history_.append(terminal)


register(PlannerSpec("stall_aware", StallAwarePlanner, "ours: SELECT's order, a stalled TM "
                     "ends early, a terminal that failed from the same state is passed over; "
                     "all failed -> the verdict 'infeasible order'"))
