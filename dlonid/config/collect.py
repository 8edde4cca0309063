"""``collect``: the simulated data collection (paper SIII-A)."""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field, model_validator

from dlonid.config.base import (
    FiniteFloat,
    Jobs,
    NonNegFloat,
    Pose,
    PosFloat,
    Strict,
)


class FilterConfig(Strict):
    cutoff_hz: PosFloat = 5.0
    order: Annotated[int, Field(ge=1, le=10)] = 4


class NoiseConfig(Strict):
    pos_std_m: NonNegFloat = 0.0
    rot_std_rad: NonNegFloat = 0.0


class CollectConfig(Strict):
    """`dlonid collect`: paper SIII-A, docs/methods.md#collection."""

    n_trajectories: Annotated[int, Field(ge=3)] = 300
    duration_s: PosFloat = 15.0
    sample_rate_hz: Annotated[int, Field(ge=1)] = 30
    held_terminal: Annotated[int, Field(ge=0)] = 0
    initial_pose: Pose = Field((0.0, 0.0, 0.0), description="junction pose [x, y, theta]")
    u_low: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = (-0.05, -0.05, -0.15)
    u_high: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = (0.05, 0.05, 0.15)
    trim_s: tuple[NonNegFloat, NonNegFloat] = Field(
        (1.0, 4.0), description="per-trajectory trim drawn uniformly from [min, max], s"
    )
    end_margin_s: NonNegFloat = Field(
        0.5, description="dropped at the end, where the zero-phase filter has edge effects"
    )
    filter: FilterConfig = FilterConfig()
    noise: NoiseConfig = NoiseConfig()
    splits: tuple[PosFloat, PosFloat, PosFloat] = (0.70, 0.15, 0.15)
    jobs: Jobs = 1

    @model_validator(mode="after")
    def _check(self) -> CollectConfig:
        if any(lo > hi for lo, hi in zip(self.u_low, self.u_high, strict=True)):
            raise ValueError("u_low must not exceed u_high in any component")
        if self.trim_s[0] > self.trim_s[1]:
            raise ValueError("trim_s must be [min, max] with min <= max")
        if not math.isclose(sum(self.splits), 1.0, abs_tol=1e-9):
            raise ValueError("splits must sum to 1")
        if self.stored_duration_s * self.sample_rate_hz < 3:
            raise ValueError(
                "duration_s - trim_s max - end_margin_s leaves fewer than 3 stored samples"
            )
        return self

    @property
    def stored_duration_s(self) -> float:
        return self.duration_s - self.trim_s[1] - self.end_margin_s

