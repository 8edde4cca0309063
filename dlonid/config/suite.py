"""A benchmark suite (``dlonid generate`` / ``dlonid benchmark``): how its random DLONs and
problems are drawn, and which study's settings (physics, Install-DLON, planner) run them."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, PrivateAttr, model_validator

from dlonid.config.base import Coord, NonNegFloat, PosFloat, PosRange, SafeName, Strict
from dlonid.config.calibrate import StDloCheckConfig
from dlonid.config.install import InstallModel

#: A [low, high] range of numbers (may be negative, low <= high), finite and within 1000 of 0
#: (an infinite bound was a traceback of the random draw, exit 1).
Range = tuple[Coord, Coord]


def _ordered(name: str, r: tuple[float, float]) -> None:
    if r[0] > r[1]:
        raise ValueError(f"{name}: the range [{r[0]:g}, {r[1]:g}] needs low <= high")


class DlonRanges(Strict):
    """What a random DLON is drawn from (dlonid/generate/dlon.py). Material values are
    factors on the ``base`` DLON's (``scale``), drawn log-uniformly, so the suite stays in
    the regime of the study it runs with; curvatures and lengths are absolute."""

    base: str = Field("paper3", description="DLON name or path whose junction, terminal, "
                      "stabiliser and branch material the factors scale")
    terminals: tuple[Annotated[int, Field(ge=2, le=12)], Annotated[int, Field(ge=2, le=12)]] = \
        Field((3, 6), description="[min, max] terminals (= branches), drawn uniformly")
    length_m: PosRange = Field((0.12, 0.45), description="branch length range, m")
    from_parent_fraction: Annotated[float, Field(ge=0, le=1)] = Field(
        0.4, description="probability that a branch after the first two starts part-way "
        "along an earlier branch rather than at the junction")
    at: PosRange = Field((0.3, 0.7), description="where along its parent such a branch "
                         "starts, fraction of the parent's length")
    bending_stiffness_scale: PosRange = Field((0.6, 1.6), description="factor on the base "
                                              "EI, per DLON, times a per-branch factor "
                                              "in [0.8, 1.25]")
    drag_scale: PosRange = Field((0.7, 1.4), description="factor on the base drag, per DLON")
    damping_scale: PosRange = Field((0.7, 1.4), description="factor on the base joint "
                                    "damping, per DLON")
    rest_curvature: Range = Field((-1.5, 1.5), description="per-branch rest curvature "
                                  "range, 1/m")
    link_length_m: PosFloat = Field(0.03, description="target link length: a branch has "
                                    "round(length / this) links (at least 4)")
    min_gap_m: NonNegFloat = Field(0.03, description="least distance at rest between a "
                                   "terminal's cube and any other branch's link or cube, m")

    @model_validator(mode="after")
    def _check(self) -> DlonRanges:
        _ordered("terminals", self.terminals)
        for name in ("length_m", "at", "bending_stiffness_scale", "drag_scale",
                     "damping_scale", "rest_curvature"):
            _ordered(name, getattr(self, name))
        if not 0 < self.at[0] <= self.at[1] < 1:
            raise ValueError("at: fractions must lie strictly between 0 and 1")
        return self


class ProblemRanges(Strict):
    """What a random problem is drawn from (dlonid/generate/problem.py): the goal shape is
    the rest shape moved, turned and bent; each receptacle sits beside its goal."""

    move_m: PosRange = Field((0.15, 0.5), description="junction displacement start -> goal "
                             "shape, m")
    turn_rad: Range = Field((-0.6, 0.6), description="turn of the goal shape, rad")
    bend_rad: NonNegFloat = Field(0.5, description="largest added bend of a branch at its "
                                  "goal, rad (spread over its joints, within their limits)")
    receptacle_r: PosFloat = Field(0.02, description="receptacle cylinder radius, m")
    receptacle_gap_m: NonNegFloat = Field(0.012, description="clearance between a goal's "
                                          "cube and its receptacle's cylinder, m")
    receptacle_side: Literal["travel", "spread"] = Field(
        "travel", description="which side of its goal's cube a receptacle sits on. travel "
        "(the paper's design rule): beyond the goal along its terminal's straight start-goal "
        "travel, so the terminal meets the receptacle only at its goal, and a draw whose "
        "receptacle's clearance ring (r + r_t + r_eps, + 5 mm) lies on another terminal's "
        "straight start-goal segment is redrawn; spread (the 2026-12-15 rule): "
        "the side farther from the goal shape's junction and the other goals, whatever the "
        "travel (about half its receptacles stood between their terminal's start and goal: "
        "docs/notes/2026-12-24-random50.md)")
    mating_order: Literal["whole", "first"] = Field(
        "whole", description="with receptacle_side travel, which mates a draw must allow "
        "with every free terminal graspable (c < -5 mm) in the cable settled after the mate "
        "(dlonid/generate/orders.py): whole, some order of all terminals (the settled shape "
        "with the mated terminals pinned at their goals, least spring energy); first, only "
        "a first mate (the rest shape pinned at one goal; the rule of the morning of "
        "2026-12-24, whose cases mostly had no whole order: docs/notes/2026-12-24-deadlock.md)")
    r_eps: NonNegFloat = Field(0.02, description="grasping clearance r_epsilon, m")
    obstacle_fraction: Annotated[float, Field(ge=0, le=1)] = Field(
        0.33, description="probability that a case has obstacles (a narrowing or a wall), "
        "drawn per case from its seed: the expected fraction, not an exact count")
    obstacle_r: PosRange = Field((0.03, 0.05), description="obstacle radius range, m")
    path_clearance_m: NonNegFloat = Field(0.02, description="extra distance, beyond r_o + "
                                          "r_t + r_eps, between an obstacle and every "
                                          "terminal's straight start-goal segment and every "
                                          "goal")
    workspace_margin_m: PosFloat = Field(0.15, description="margin of the workspace box "
                                         "around the start shape, goals and receptacles, m")

    @model_validator(mode="after")
    def _check(self) -> ProblemRanges:
        for name in ("move_m", "turn_rad", "obstacle_r"):
            _ordered(name, getattr(self, name))
        return self


class SuiteConfig(Strict):
    """A benchmark suite: ``n_cases`` random (DLON, problem) cases drawn from ``seed``, run
    with the physics and Install-DLON settings of ``study``."""

    name: SafeName = Field(description="suite name: the default work directory "
                           "data/benchmark/NAME")
    description: str = Field("", description="free text")
    seed: Annotated[int, Field(ge=0, lt=2**32)] = Field(0, description="root seed: case i "
                                                        "is drawn from [seed, i]")
    n_cases: Annotated[int, Field(ge=1, le=10000)] = Field(description="cases in the suite")
    study: str = Field("paper", description="study name or path whose sim, install "
                       "(planner, MPC, limits) and seed the runs use")
    models: list[InstallModel] = Field(["rigid", "composite", "composite_guarded"],
                                       min_length=1, description="models run on every "
                                       "case (dlonid benchmark --model overrides)")
    max_attempts: Annotated[int, Field(ge=1, le=1000)] = Field(
        40, description="draws of a case's DLON before generation gives up")
    max_problem_attempts: Annotated[int, Field(ge=1, le=100000)] = Field(
        400, description="draws of a case's problem (no simulation: cheap) before "
        "generation gives up")
    dlon: DlonRanges = Field(DlonRanges(), description="the random DLONs")
    problem: ProblemRanges = Field(ProblemRanges(), description="the random problems")
    stdlo: StDloCheckConfig | None = Field(
        StDloCheckConfig(), description="the stiff-DLO check every generated DLON must pass "
        "(dlonid.stiffness.check_stiff_dlo; null: skip it)")
    _origin: Path | None = PrivateAttr(None)

    @property
    def origin(self) -> Path | None:
        """The folder of the suite file (:func:`load_suite_file`), against which a relative
        ``dlon.base`` path missing from the current directory is looked up (None: a suite
        made in code; only the current directory)."""
        return self._origin


def load_suite_file(path: Path) -> SuiteConfig:
    """The suite at ``path`` (errors name the file and field), knowing its folder."""
    from dlonid.config.loading import load_model

    suite = load_model(path, SuiteConfig)
    suite._origin = Path(path).parent
    return suite
