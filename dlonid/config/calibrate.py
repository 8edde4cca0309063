"""``calibrate``: search a DLON's material for target behaviour."""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import Field, model_validator

from dlonid.config.base import (
    FiniteFloat,
    Jobs,
    NonNegFloat,
    PosFloat,
    PosRange,
    SafeName,
    Strict,
    Trials,
)


class CalibrateTargets(Strict):
    """Behaviour a calibrated DLON should show: the rigid-body R² of ẏ as fit-sindy reports it
    (whole dataset, averaged over the free terminals), and optionally the joint excursion."""

    r2_trans: FiniteFloat = Field(description="translational R² target (paper: 0.972)")
    r2_rot: FiniteFloat = Field(description="rotational R² target (paper: 0.477)")
    tol_trans: PosFloat = Field(0.02, description="translational tolerance (objective unit)")
    tol_rot: PosFloat = Field(0.08, description="rotational tolerance (objective unit)")
    joint_excursion_rad: PosFloat | None = Field(
        None, description="median joint peak-to-peak over the collection, rad (None: no target)")
    tol_excursion_rad: PosFloat = Field(0.05, description="joint-excursion tolerance, rad")

    @model_validator(mode="after")
    def _check(self) -> CalibrateTargets:
        for name in ("r2_trans", "r2_rot"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} = {v:g}: a rigid-body R² target must lie in [0, 1] "
                                 "(1: the terminals move rigidly with the held one; 0: the "
                                 "rigid-body model explains nothing)")
        return self


def _range_field(default: tuple[float, float] | None, what: str) -> Any:
    return Field(default, description=f"{what}; [low, high], searched log-uniformly; null: "
                 "kept at the base DLON's value")


class CalibrateSearch(Strict):
    """The material parameters `calibrate` searches (geometry and link counts stay fixed)."""

    stiffness_scale: PosRange | None = _range_field((0.05, 2.0), "factor on every branch's EI")
    stiffness_ratio: PosRange | None = _range_field(
        (0.2, 5.0), "extra factor on the EI of each branch but the first (per-branch ratios)")
    damping_scale: PosRange | None = _range_field((0.1, 10.0), "factor on every joint damping")
    drag_linear: PosRange | None = _range_field((1.0, 40.0), "medium drag, linear")
    drag_angular: PosRange | None = _range_field(
        None, "medium drag, angular (null: it scales with the linear drag)")
    friction_scale: PosRange | None = _range_field((0.1, 10.0), "factor on joint friction")
    joint_limit_deg: PosRange | None = _range_field((10.0, 60.0), "every joint's limit, deg")
    # The levers of a compliant lead and a dragging connector (issue #11, 2026-12-15); null
    # (the default) leaves the base DLON's tip / terminal alone.
    tip_links: tuple[Annotated[int, Field(ge=1)], Annotated[int, Field(ge=1)]] | None = Field(
        None, description="links in the soft lead (Branch.tip.links) of every branch but the "
        "first (whose terminal the protocol holds); [low, high], searched uniformly over the "
        "integers; null: kept at the base DLON's")
    tip_stiffness_scale: PosRange | None = _range_field(
        None, "factor on EI of the soft lead of every branch but the first "
        "(Branch.tip.bending_stiffness_scale, at most 1); a branch without a tip gets one of "
        "tip_links (1 if null) links")
    terminal_drag_linear: PosRange | None = _range_field(
        None, "extra linear drag on every terminal (DlonConfig.terminal.drag.linear), N s/m")
    terminal_drag_angular: PosRange | None = _range_field(
        None, "extra angular drag on every terminal (terminal.drag.angular), N m s/rad")
    terminal_mass: PosRange | None = _range_field(None, "mass of every terminal cube, kg")
    swivel_stiffness: PosRange | None = _range_field(
        None, "torsion spring of a swivel at the terminal of every branch but the first "
        "(Branch.swivel.stiffness), N m/rad")

    @model_validator(mode="after")
    def _check(self) -> CalibrateSearch:
        ranges = {k: v for k, v in self if v is not None}
        if not ranges:
            raise ValueError("every search range is null: there is nothing to calibrate")
        if self.joint_limit_deg is not None and self.joint_limit_deg[1] > 180:
            raise ValueError("joint_limit_deg: a joint limit is at most 180 degrees")
        if self.tip_stiffness_scale is not None and self.tip_stiffness_scale[1] > 1.0:
            raise ValueError("tip_stiffness_scale: the lead is softer than its branch, so the "
                             "factor is at most 1")
        if self.tip_links is not None and self.tip_links[0] > self.tip_links[1]:
            raise ValueError("tip_links: low must not exceed high")
        return self


class CalibrateProtocol(Strict):
    """The short collection each trial runs: the study's collect settings with these changes."""

    n_trajectories: Annotated[int, Field(ge=3)] = Field(24, description="trajectories per "
                                                        "trial")
    duration_s: PosFloat | None = Field(None, description="s (None: the study's)")
    trim_s: tuple[NonNegFloat, NonNegFloat] | None = Field(None, description="None: the "
                                                           "study's")
    jobs: Jobs = Field(1, description="worker processes per collection")


class StDloCheckConfig(Strict):
    """The stiff-DLO constraint (dlonid.stiffness.check_stiff_dlo); the paper's definition."""

    n_perturbations: Annotated[int, Field(ge=1, le=100)] = Field(
        3, description="random joint perturbations tried (each one simulates settle_s + "
        "hold_s)")
    amplitude_rad: Annotated[float, Field(gt=0, le=math.pi, allow_inf_nan=False)] = Field(
        0.15, description="largest perturbation per joint, rad (clipped to 95 % of the "
        "joint's limit)")
    settle_s: Annotated[float, Field(gt=0, le=600, allow_inf_nan=False)] = Field(
        10.0, description="time to return to the rest shape, s")
    tol_m: PosFloat = Field(0.002, description="terminal distance from rest counted as "
                            "returned, m")
    hold_s: Annotated[float, Field(ge=0, le=600, allow_inf_nan=False)] | None = Field(
        None, description="it must stay within tol_m this long after settle_s, s (None: "
        "settle_s / 2)")
    tol_rad: PosFloat | None = Field(
        None, description="if given, every free terminal's heading must also be within this "
        "of the equilibrium's from settle_s on, rad (None: headings are reported, not bounded)")
    seed: Annotated[int, Field(ge=0)] = Field(0, description="seed of the perturbations")


class CalibrateConfig(Strict):
    """`dlonid calibrate`: search a DLON's material for target behaviour (issue #11)."""

    name: SafeName | None = Field(None, description="name of the calibrated DLON (None: "
                                  "<base>_cal); it becomes a file name")
    n_trials: Trials = Field(30, description="Optuna trials in total")
    n_startup_trials: Annotated[int, Field(ge=0)] = Field(8, description="random trials "
                                                          "before TPE models")
    seed: Annotated[int, Field(ge=0, lt=2**32)] = Field(0, description="root seed of the "
                                                        "trials")
    evaluate_base: bool = Field(True, description="also score the base DLON on the protocol")
    targets: CalibrateTargets = Field(description="the behaviour to reach")
    search: CalibrateSearch = Field(CalibrateSearch(), description="the parameters searched")
    protocol: CalibrateProtocol = Field(CalibrateProtocol(), description="each trial's "
                                        "collection")
    stdlo: StDloCheckConfig = Field(StDloCheckConfig(), description="the stiff-DLO check of "
                                    "a candidate")
