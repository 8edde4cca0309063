"""The planner registry: how Install-DLON chooses the next terminal to hold, and what it does
with a TM that failed (docs/methods.md#planners).

A planner is one module that calls :func:`register` with a :class:`PlannerSpec` (its name, a
one-line description and a factory of fresh :class:`Planner` objects); the module's path is
one line of :data:`PLANNER_MODULES`. ``install.planner`` is validated against :func:`names`.

The install loop talks to a planner through three calls, in the estimator style of the rest of
the package (parameters in the constructor, state set by ``reset`` and ending in ``_``):

- ``reset(geom, candidates, goals=, reach=)`` before a run (the goals {t: (3,)} and the reach
  bound (n_t, n_t), m, the MPC's ``reach_fraction`` x the cable between two terminals);
- ``choose(y, mated)`` at every SELECT: a :class:`Choice` (a terminal, or none with the verdict
  that ends the run; terminals passed over are listed with why, the loop logs them as ``skip``
  events; optionally a ``via`` pose the TM goes through before its goal);
- ``tm_ended(terminal, y_start, mated, outcome, y_end=)`` after each TM (``mate``,
  ``give_up`` or ``stall``), with the measured poses ``y_start`` the TM started from and
  ``y_end`` it ended in.

``stop_on_stall`` says whether the loop ends a TM when the stall detector fires
(:mod:`dlonid.control.stall`); the paper's planner lets it run to N_bar, as Algorithm 1 does.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from dlonid.registry import Registry

if TYPE_CHECKING:  # annotations only: the config validates names here, importing no geometry
    import numpy as np

    from dlonid.control.constraints import Clearance

#: The modules that register the shipped planners. Adding a planner: write its module (it calls
#: :func:`register`) and add its path here.
PLANNER_MODULES: tuple[str, ...] = (
    "dlonid.control.select",
    "dlonid.control.stall_aware",
    "dlonid.control.detour",
)

#: What a TM can end in (the loop's ``tm_ended`` outcomes).
OUTCOMES = ("mate", "give_up", "stall")


@dataclass(frozen=True)
class Choice:
    """A planner's answer at a SELECT.

    Attributes
    ----------
    terminal : the terminal to grasp, or None: the run ends.
    verdict : when ``terminal`` is None, why (it becomes the run's ``reason``).
    skipped : (terminal, why) of graspable terminals passed over (``skip`` events).
    via : an intermediate goal (x, y, theta) the TM steers the terminal to first, then on to
        its goal without a release (None: straight to the goal, as the paper's TM).
    """

    terminal: int | None
    verdict: str = ""
    skipped: tuple[tuple[int, str], ...] = ()
    via: tuple[float, float, float] | None = None


class Planner(Protocol):
    """What the install loop calls (see the module docstring)."""

    stop_on_stall: bool

    def reset(self, geom: Clearance, candidates: Iterable[int], goals: Any = None,
              reach: Any = None) -> None: ...

    def choose(self, y: np.ndarray, mated: Iterable[int]) -> Choice: ...

    def tm_ended(self, terminal: int, y_start: np.ndarray, mated: Iterable[int],
                 outcome: str, y_end: np.ndarray | None = None) -> None: ...


@dataclass(frozen=True)
class PlannerSpec:
    """One registered planner: ``build(stall_cfg)`` returns a fresh planner (no I/O); it gets
    the ``install.stall`` section (thresholds it may use to compare start states)."""

    name: str
    build: Callable[..., Planner]
    description: str = ""


_REGISTRY: Registry[PlannerSpec] = Registry("planner", PLANNER_MODULES)
#: Add a PlannerSpec (a planner module calls this once, at import); ValueError for a taken name.
register = _REGISTRY.register


def _loaded() -> dict[str, PlannerSpec]:
    return _REGISTRY.loaded()


def names() -> tuple[str, ...]:
    """The registered planner names, in :data:`PLANNER_MODULES` order."""
    return tuple(_loaded())


def get(name: str) -> PlannerSpec:
    """The spec of planner ``name``; an unknown name is a ConfigError listing the others."""
    return _REGISTRY.get(name)


__all__ = ["OUTCOMES", "PLANNER_MODULES", "Choice", "Planner", "PlannerSpec", "get", "names",
           "register"]
