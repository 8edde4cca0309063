"""``eval-composite``: the output-dynamics models on open-loop windows (Table II)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from dlonid.config.base import (
    NonNegFloat,
    PosFloat,
    Strict,
)

GammaValue = Annotated[float, Field(gt=0, le=1)]


class CompositeConfig(Strict):
    """`dlonid eval-composite`: the output-dynamics models on open-loop windows (paper SIV-B,
    Table II; docs/methods.md#eval-composite)."""

    n_e_s: PosFloat = Field(1.0, description="least-squares window N_e, s: N_e = "
                            "round(n_e_s * F_c) samples (paper: N_e = F_c, one second)")
    horizon_s: PosFloat = Field(5.0, description="open-loop prediction horizon, s (paper: 5 s)")
    gamma_rule: Literal["validation", "fixed"] = Field(
        "validation", description="validation: gamma = the gamma_grid value with the least "
        "validation-split score (composite mean max errors, translational and rotational, each "
        "divided by the rigid model's, summed); fixed: use `gamma`")
    gamma: GammaValue = Field(0.95, description="alpha discount per step when gamma_rule=fixed")
    gamma_grid: list[GammaValue] = Field(
        [0.8, 0.85, 0.9, 0.93, 0.95, 0.96, 0.97, 0.98, 0.985, 0.99, 0.995, 0.998],
        min_length=1, description="the gamma sweep (figure data and the validation rule)")
    alpha_schedule: Literal["fixed", "decay"] = Field(
        "fixed", description="alpha over the prediction window: fixed at gamma^N_e (the MPC "
        "holds alpha over its horizon; no new data arrive) or decay by gamma per step")
    terminal_reduce: Literal["max", "mean"] = Field(
        "max", description="per step, combine the free terminals' errors by their max or mean; "
        "the window's error is then the max over the horizon")
    ls_rcond: PosFloat = Field(1e-3, description="singular-value cut-off of the minimum-norm "
                               "least squares, relative to the largest")
    ls_lam: NonNegFloat = Field(0.0, description="ridge weight per sample (0: minimum-norm)")
    include_sindy: bool = Field(True, description="add the fitted SINDy model when sindy/ "
                                "exists")

