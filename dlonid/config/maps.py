"""``fit-maps``: the output map ĥ and its inverse Ĥ (MLPs tuned by Optuna)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, Field

from dlonid.config.base import (
    RESULT_NEUTRAL,
    PosFloat,
    PosRange,
    Steps,
    Strict,
    Trials,
    ordered,
)

# Bounds on the network sizes (far above any useful value): a width of 10^9 would allocate
# exabytes of weights before the first epoch.
LayersRange = Annotated[tuple[Annotated[int, Field(ge=1, le=32)],
                              Annotated[int, Field(ge=1, le=32)]], AfterValidator(ordered)]
WidthRange = Annotated[tuple[Annotated[int, Field(ge=1, le=8192)],
                             Annotated[int, Field(ge=1, le=8192)]], AfterValidator(ordered)]


#: fit-maps' most workers: one per network (ĥ and Ĥ at once, each study in trial order).
MAX_MAPS_JOBS = 2


def _at_most_two_workers(jobs: int) -> int:
    if jobs > MAX_MAPS_JOBS:
        raise ValueError(
            f"fit-maps runs at most {MAX_MAPS_JOBS} workers (ĥ and Ĥ at once), got {jobs}: a "
            "third worker would run two trials of one study at the same time, and which "
            "trials each one sees (and so the result) would depend on timing; use 1 or 2")
    return jobs


MapsJobs = Annotated[int, Field(ge=1), AfterValidator(_at_most_two_workers)]


class MapsSearchSpace(Strict):
    """Optuna search space of each output-map MLP (ĥ and Ĥ); [low, high] ranges."""

    n_layers: LayersRange = Field((1, 4), description="hidden layers")
    width: WidthRange = Field((16, 128), description="units per hidden layer (log-uniform)")
    activations: list[Literal["tanh", "silu", "relu"]] = Field(
        ["tanh", "silu"], min_length=1, description="hidden-layer activations to choose from")
    lr: PosRange = Field((1e-3, 2e-2), description="AdamW learning rate (log-uniform)")
    weight_decay: PosRange = Field((1e-8, 1e-3), description="AdamW weight decay (log-uniform)")
    batch_sizes: list[Annotated[int, Field(ge=1, le=2**20)]] = Field([256, 512, 1024],
                                                                     description="mini-batch "
                                                                     "sizes to choose from",
                                                                     min_length=1)


class MapsConfig(Strict):
    """`dlonid fit-maps`: the output map ĥ and its inverse Ĥ (paper SIII-B,
    docs/methods.md#output-maps)."""

    n_trials: Trials = Field(30, description="Optuna trials per network")
    solver: Literal["adamw", "lbfgs"] = Field(
        "adamw", description="trainer: 'adamw' (mini-batches; an epoch is one pass over the "
        "training set; searches lr, weight_decay, batch_sizes too) or 'lbfgs' (full-batch "
        "L-BFGS, docs/methods.md#output-maps; an epoch is lbfgs_iters iterations; searches "
        "the network only; study paper_lbfgs)")
    lbfgs_iters: Annotated[int, Field(ge=1, le=10000)] = Field(
        20, description="L-BFGS iterations per epoch (solver: lbfgs)")
    lbfgs_history: Annotated[int, Field(ge=1, le=1000)] = Field(
        20, description="L-BFGS memory, curvature pairs (solver: lbfgs)")
    train_stride: Annotated[int, Field(ge=1, le=10000)] = Field(
        1, description="train on every train_stride-th sample of each training trajectory "
        "(consecutive samples at F_c are nearly duplicates); validation and test use all")
    schedule: Literal["plateau", "cosine"] = Field(
        "plateau", description="AdamW learning-rate schedule: 'plateau' (halve after "
        "lr_patience epochs without improvement) or 'cosine' (one warm-up epoch, then a half "
        "cosine to 0 at max_epochs, per mini-batch; docs/methods.md#output-maps)")
    pruner: Literal["median", "halving"] = Field(
        "median", description="trial pruner: 'median' (prune below the median of complete "
        "trials after pruner_warmup_epochs) or 'halving' (successive halving: rungs after "
        "pruner_warmup_epochs * pruner_reduction^r epochs, the best 1/pruner_reduction go on)")
    pruner_reduction: Annotated[int, Field(ge=2, le=100)] = Field(
        3, description="successive halving's reduction factor eta (pruner: halving)")
    timeout_s: PosFloat | None = Field(None, description="wall-time budget of the whole stage, "
                                       "s: no trial starts after it (None: trials only)")
    max_epochs: Steps = Field(300, description="epochs per trial at "
                                                    "most")
    patience: Annotated[int, Field(ge=1)] = Field(20, description="early-stopping patience, "
                                                  "epochs without a better validation loss")
    lr_patience: Annotated[int, Field(ge=1)] = Field(8, description="epochs without improvement "
                                                     "before the learning rate is halved")
    n_startup_trials: Annotated[int, Field(ge=0)] = Field(8, description="random trials before "
                                                          "TPE starts modelling")
    pruner_startup_trials: Annotated[int, Field(ge=0)] = Field(
        4, description="complete trials before the median pruner prunes")
    pruner_warmup_epochs: Annotated[int, Field(ge=0)] = Field(
        10, description="epochs of a trial before it may be pruned")
    search: MapsSearchSpace = Field(MapsSearchSpace(), description="the Optuna search space")
    jobs: MapsJobs = Field(1, description="worker processes: 1 or 2 (ĥ and Ĥ at once); both "
                           "compute the same trials. More are refused: two trials of one "
                           "study at once would make the result depend on timing",
                           json_schema_extra=RESULT_NEUTRAL)

