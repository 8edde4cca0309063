"""``fit-sindy``: sparse polynomial output dynamics and the rigid-body term."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from dlonid.config.base import (
    PosFloat,
    PosRange,
    Steps,
    Strict,
    Trials,
)


class SindyConfig(Strict):
    """`dlonid fit-sindy`: sparse output dynamics and the rigid-body term (paper SIII-C,
    docs/methods.md#sindy-optimizers). Units of lambda: see dlonid/sindy/optimizer.py (both
    optimizers weigh their
    penalty against the sum of squared residuals over the training samples)."""

    degree: Annotated[int, Field(ge=1, le=4)] = Field(2, description="polynomial library "
                                                      "degree on [y, u]")
    optimizer: Literal["stlasso", "stlsq"] = Field(
        "stlasso", description="stlasso: the paper's least squares + lambda*L1 with minimum "
        "magnitude T (sequentially thresholded Lasso); stlsq: pysindy's STLSQ (ridge + T)")
    n_trials: Trials = Field(200, description="Optuna trials (lambda, T)")
    lam_range: PosRange = Field((1e-3, 1e3), description="lambda search range (log-uniform)")
    threshold_range: PosRange = Field((1e-3, 1.0), description="T search range (log-uniform), "
                                      "raw coefficient units")
    paper_trial: bool = Field(True, description="evaluate the paper's (0.957, 0.108) first")
    max_iter: Steps = Field(20, description="threshold rounds")
    unbias: bool = Field(False, description="refit each final support by least squares")
    lasso_max_steps: Steps = Field(2000, description="stlasso: cap on "
                                                         "feature-sign steps per Lasso solve")
    c_estimate: Literal["pattern", "centred", "per_terminal"] = Field(
        "per_terminal", description="the headline rigid-body gain C read off coefficients: "
        "pattern (least squares of the fitted coefficients onto the rigid-body pattern, the "
        "paper-style reading), centred (the same with the model re-expanded about the data's "
        "mean pose) or per_terminal (the centred reading of a refit at the same lambda, T in "
        "which each terminal's rows see only its own and the held terminal's features); all "
        "are reported (docs/methods.md#rigid-body-extraction)")
    rollout_s: PosFloat = Field(11.0, description="open-loop rollout length for the figure, s "
                                "(clipped to the trajectory length)")
    rollout_trajectory: Annotated[int, Field(ge=0)] = Field(
        0, description="which test trajectory to roll out (index within the test split)")

