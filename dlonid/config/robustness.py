"""A robustness sweep (``dlonid robustness``): Install-DLON on a study's problems under a grid
of sensing conditions (pose noise x latency x marker dropout), for every model and estimator,
on several seeds (docs/robustness.md)."""

from __future__ import annotations

import copy
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, Field, model_validator

from dlonid.config.base import NonNegFloat, PosFloat, SafeName, Strict
from dlonid.config.install import InstallConfig, InstallModel, _registered_estimator

#: A seed of a run (the install's noise and dropout draws; the study's seed is replaced).
Seed = Annotated[int, Field(ge=0, lt=2**32)]
Estimator = Annotated[str, AfterValidator(_registered_estimator)]


class NoiseLevel(Strict):
    """One pose-noise level of the sweep (``install.noise`` of its runs)."""

    pos_std_m: Annotated[float, Field(ge=0, le=0.05, allow_inf_nan=False)] = Field(
        description="std of the Gaussian noise on every measured terminal position, m")
    rot_std_rad: Annotated[float, Field(ge=0, le=0.5, allow_inf_nan=False)] = Field(
        description="std of the Gaussian noise on every measured terminal angle, rad")


def _distinct(name: str, values: list[Any]) -> None:
    if len(values) != len({repr(v) for v in values}):
        raise ValueError(f"{name}: a value is given twice (each is one level of the grid)")


class RobustnessConfig(Strict):
    """A robustness sweep: every problem x model x estimator x noise level x latency x dropout
    rate x seed, one run-install run each, with the physics and install settings of ``study``
    (the grid's values replace ``install.noise``, ``install.sensing``, ``install.estimator``
    and the seed). Estimators apply to the adaptive models only (those whose registry spec
    needs N_e); the others run once per condition, with the first estimator."""

    name: SafeName = Field(description="sweep name: the default work directory "
                           "data/robustness/NAME")
    description: str = Field("", description="free text")
    study: str = Field("paper", description="study name or path whose sim and install "
                       "settings (planner, MPC, limits, release) the runs use")
    problems: list[str] | None = Field(
        None, min_length=1, description="problem names or paths (relative: against the "
        "study's folder) [default: the study's install.problems]")
    models: list[InstallModel] = Field(
        ["rigid", "composite", "composite_guarded"], min_length=1,
        description="closed-loop models run (dlonid/models/registry.py); not one that reads "
        "a fitted artifact (sindy)")
    estimators: list[Estimator] = Field(
        ["raw", "rigid_prior"], min_length=1, description="install.estimator values "
        "(dlonid/models/estimators.py) the adaptive models are run with; raw is the paper's")
    noise: list[NoiseLevel] = Field(
        [{"pos_std_m": 0.0, "rot_std_rad": 0.0}, {"pos_std_m": 5e-4, "rot_std_rad": 5e-3}],
        min_length=1, validate_default=True,
        description="pose-noise levels (the x axis of the plots: pos_std_m)")
    latency_periods: list[Annotated[int, Field(ge=0, le=30)]] = Field(
        [0, 1], min_length=1, description="install.sensing.latency_periods values, control "
        "periods")
    dropout_rates: list[Annotated[float, Field(ge=0, lt=0.5, allow_inf_nan=False)]] = Field(
        [0.0, 0.02], min_length=1, description="install.sensing.dropout_rate values")
    dropout_burst: Annotated[float, Field(ge=1, le=300)] = Field(
        3.0, description="install.sensing.dropout_burst of every run, control periods")
    latency_compensation: Literal["model", "none"] = Field(
        "model", description="install.sensing.latency_compensation of every run")
    install: dict[str, Any] = Field(
        {}, description="install settings of every run, over the study's (dotted keys, e.g. "
        "release: predicted, estimator_prior_frac: 2.0); not the grid's own keys (estimator, "
        "noise, sensing, problems, models)")
    seeds: list[Seed] = Field([0, 1, 2, 3, 4], min_length=1, description="run seeds (the "
                              "noise and dropout draws)")
    target_max_c_m: NonNegFloat = Field(
        0.002, description="a run succeeds when it installs with max c(y) over all steps at "
        "most this, m (issue #12's target)")
    violation_m: PosFloat = Field(
        0.005, description="c(y) above this at any step counts the run as a violation, m "
        "(the benchmark's line)")

    @model_validator(mode="after")
    def _check(self) -> RobustnessConfig:
        for name in ("problems", "models", "estimators", "noise", "latency_periods",
                     "dropout_rates", "seeds"):
            _distinct(name, getattr(self, name) or [])
        grid = {k.split(".")[0] for k in self.install} & GRID_KEYS
        if grid:
            raise ValueError(f"install: {', '.join(sorted(grid))} is set by the grid (use "
                             "the sweep's own lists)")
        InstallConfig.model_validate(install_with(InstallConfig().model_dump(mode="json"),
                                                  self.install))
        return self


#: install keys the grid sets; a sweep's ``install`` may not
GRID_KEYS = frozenset({"estimator", "noise", "sensing", "problems", "models"})


def install_with(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``base`` (an install section as a mapping) with the dotted ``overrides`` set."""
    out = copy.deepcopy(base)
    for dotted, value in overrides.items():
        node = out
        *parents, last = dotted.split(".")
        for p in parents:
            child = node.get(p)
            if not isinstance(child, dict):
                raise ValueError(f"install.{dotted}: {p} is not a section of install")
            node = child
        node[last] = value
    return out


__all__ = ["GRID_KEYS", "NoiseLevel", "RobustnessConfig", "install_with"]
