"""``collect``: the simulated data collection (paper SIII-A)."""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field, model_validator

from dlonid.config.base import (
    RESULT_NEUTRAL,
    FiniteFloat,
    Jobs,
    NonNegFloat,
    Pose,
    PosFloat,
    Strict,
)

#: A half-width of the initial-pose box: m or rad, within the bounds of a pose coordinate.
Spread = Annotated[float, Field(ge=0, le=1e3, allow_inf_nan=False)]


class FilterConfig(Strict):
    cutoff_hz: PosFloat = Field(5.0, description="cut-off of the zero-phase Butterworth "
                                "low-pass, Hz")
    order: Annotated[int, Field(ge=1, le=10)] = Field(4, description="Butterworth filter "
                                                      "order")


class NoiseConfig(Strict):
    pos_std_m: NonNegFloat = Field(0.0, description="std of Gaussian noise on measured "
                                   "positions, m (0: none)")
    rot_std_rad: NonNegFloat = Field(0.0, description="std of Gaussian noise on measured "
                                     "angles, rad (0: none)")


class CollectConfig(Strict):
    """`dlonid collect`: paper SIII-A, docs/methods.md#collection."""

    n_trajectories: Annotated[int, Field(ge=3)] = Field(300, description="trajectories "
                                                        "simulated (at least one per split)")
    duration_s: PosFloat = Field(15.0, description="simulated length of one trajectory, s")
    sample_rate_hz: Annotated[int, Field(ge=1)] = Field(30, description="stored sample "
                                                        "rate F_c, Hz")
    held_terminal: Annotated[int, Field(ge=0)] = Field(0, description="index of the terminal "
                                                       "held and driven")
    initial_pose: Pose = Field((0.0, 0.0, 0.0), description="junction pose [x, y, theta]")
    initial_pose_spread: tuple[Spread, Spread, Spread] = Field(
        (0.1, 0.1, math.pi), description="per-trajectory initial junction pose drawn "
        "uniformly from initial_pose +- these half-widths [m, m, rad], seeded per trajectory; "
        "[0, 0, 0]: every trajectory starts at initial_pose (the paper's protocol). A spread "
        "makes the rigid-body terms of fit-sindy's library identifiable "
        "(docs/methods.md#identifiable-protocol)")
    u_segment_s: NonNegFloat = Field(
        0.0, description="u is piecewise constant in segments of this length, s, each drawn "
        "uniformly from U (seeded per trajectory); 0: one constant u per trajectory (the "
        "paper's protocol)")
    u_low: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = Field(
        (-0.05, -0.05, -0.15), description="input box U, lower [vx m/s, vy m/s, wz rad/s]")
    u_high: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = Field(
        (0.05, 0.05, 0.15), description="input box U, upper [vx m/s, vy m/s, wz rad/s]")
    trim_s: tuple[NonNegFloat, NonNegFloat] = Field(
        (1.0, 4.0), description="per-trajectory trim drawn uniformly from [min, max], s"
    )
    end_margin_s: NonNegFloat = Field(
        0.5, description="dropped at the end, where the zero-phase filter has edge effects"
    )
    filter: FilterConfig = Field(FilterConfig(), description="low-pass filter of the poses "
                                 "before differentiation")
    noise: NoiseConfig = Field(NoiseConfig(), description="measurement noise added to the "
                               "poses")
    splits: tuple[PosFloat, PosFloat, PosFloat] = Field(
        (0.70, 0.15, 0.15), description="train / validation / test fractions of the "
        "trajectories; they sum to 1")
    jobs: Jobs = Field(1, description="worker processes (the dataset does not depend on it)",
                       json_schema_extra=RESULT_NEUTRAL)

    @model_validator(mode="after")
    def _check(self) -> CollectConfig:
        if any(lo > hi for lo, hi in zip(self.u_low, self.u_high, strict=True)):
            raise ValueError("u_low must not exceed u_high in any component")
        if self.trim_s[0] > self.trim_s[1]:
            raise ValueError("trim_s must be [min, max] with min <= max")
        if not math.isclose(sum(self.splits), 1.0, abs_tol=1e-9):
            raise ValueError("splits must sum to 1")
        if 0 < self.u_segment_s < 1.0 / self.filter.cutoff_hz:
            raise ValueError("u_segment_s must be 0 (constant u) or at least one period of "
                             "the filter's cut-off (1 / filter.cutoff_hz s): shorter "
                             "segments are smoothed away before differentiation")
        if self.stored_duration_s * self.sample_rate_hz < 3:
            raise ValueError(
                "duration_s - trim_s max - end_margin_s leaves fewer than 3 stored samples"
            )
        return self

    @property
    def stored_duration_s(self) -> float:
        return self.duration_s - self.trim_s[1] - self.end_margin_s

