"""SELECT: the sequence planner's choice of the next terminal to hold (paper eq. SELECT,
docs/methods.md#select).

Among the free, un-mated terminals that are graspable (every c_{t,o} < 0 and inside W), choose
the one closest to violation, i.e. with the largest max_o c_{t,o}; none graspable -> None (stop).
The paper's formula reads as the opposite extreme; its text ("selects the terminal closest to
constraint violation") and its physical experiment (a terminal pulled out of a receptacle's
clearance by manipulating another) describe this rule. Ties go to the lowest index.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from dlonid.control.constraints import Clearance, in_workspace, terminal_clearance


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
    ok = graspable(geom, y, mated, candidates)
    if not ok.any():
        return None
    ct = terminal_clearance(geom, np.asarray(y, float))
    # -inf (no circles at all) is still a valid choice: pick the lowest index then.
    score = np.where(ok, np.nan_to_num(ct, neginf=-1e300), -np.inf)
    return int(np.argmax(score))
