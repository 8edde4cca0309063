"""A study: the DLON, the simulation and every stage's settings in one file, and its loader."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from dlonid.config.base import SafeName, Strict
from dlonid.config.collect import CollectConfig
from dlonid.config.composite import CompositeConfig
from dlonid.config.dlon import DlonConfig, SimConfig
from dlonid.config.install import InstallConfig
from dlonid.config.loading import load_model, read_yaml, set_dotted_key
from dlonid.config.maps import MapsConfig
from dlonid.config.resolve import load_dlon, resolve_config_path
from dlonid.config.sindy import SindyConfig
from dlonid.errors import ConfigError


class StudyConfig(Strict):
    """A study: the DLON, the simulation and every stage's settings, in one file."""

    name: SafeName = Field(description="study name: the default work directory data/NAME "
                           "and the report's")
    description: str = Field("", description="free text")
    seed: Annotated[int, Field(ge=0, lt=2**32)] = Field(0, description="root seed of every "
                                                        "stage")
    dlon: str = Field(description="DLON name (dlonid/configs/dlon/NAME.yaml) or a "
                      "path (relative: against the current directory, else the study's folder)")
    sim: SimConfig = Field(SimConfig(), description="physics of every simulating stage")
    collect: CollectConfig = Field(CollectConfig(), description="dlonid collect")
    maps: MapsConfig = Field(MapsConfig(), description="dlonid fit-maps")
    sindy: SindyConfig = Field(SindyConfig(), description="dlonid fit-sindy")
    composite: CompositeConfig = Field(CompositeConfig(), description="dlonid eval-composite")
    install: InstallConfig = Field(InstallConfig(), description="dlonid run-install")

    @field_validator("dlon")
    @classmethod
    def _nonempty(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("must name a DLON")
        return v

    @model_validator(mode="after")
    def _rates_divide(self) -> StudyConfig:
        # the stored and control rates step the simulation in whole steps; refused here, in
        # the file's message, not by the stage that first simulates (after work has started)
        for key, rate in (("collect.sample_rate_hz", self.collect.sample_rate_hz),
                          ("install.control_rate_hz", self.install.control_rate_hz)):
            if self.sim.rate_hz % rate:
                raise ValueError(f"{key} ({rate}) must divide sim.rate_hz "
                                 f"({self.sim.rate_hz})")
        return self


class Study(BaseModel):
    """A loaded study: the validated config, its resolved DLON, and where they came from."""

    model_config = ConfigDict(frozen=True, arbitrary_types_allowed=True)

    config: StudyConfig
    dlon: DlonConfig
    path: Path
    dlon_path: Path

    def resolved(self) -> dict[str, Any]:
        """The study with its DLON inlined: what a stage's artifact records as its config."""
        d = self.config.model_dump(mode="json")
        d["dlon"] = self.dlon.model_dump(mode="json")
        return d



def load_study(
    name_or_path: str | os.PathLike[str], overrides: dict[str, Any] | None = None, *,
    sets: dict[str, Any] | None = None,
) -> Study:
    """Load a study config and its DLON.

    Parameters
    ----------
    name_or_path : ``NAME`` (``dlonid/configs/study/NAME.yaml``) or a path
        (:mod:`dlonid.config.resolve`).
    overrides : dotted keys (``collect.jobs``) to values of the command's own options; a None
        value means "not given" and is skipped. They win over ``sets`` and the file.
    sets : dotted keys to values of ``--set KEY=VALUE``, applied verbatim (None sets None).

    Everything is validated like the file; errors name the file and the field.
    """
    path = resolve_config_path(name_or_path, "study")
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys at the top level")
    given = {k: v for k, v in (overrides or {}).items() if v is not None}
    for dotted, value in {**(sets or {}), **given}.items():
        set_dotted_key(data, dotted, value, path)
    cfg = load_model(path, StudyConfig, data)
    dlon, dlon_path = load_dlon(cfg.dlon, base=path.parent)
    if cfg.collect.held_terminal >= dlon.n_terminals:
        raise ConfigError(
            f"{path}: collect.held_terminal: {cfg.collect.held_terminal} but DLON "
            f"{dlon.name!r} has {dlon.n_terminals} terminals (0..{dlon.n_terminals - 1})"
        )
    return Study(config=cfg, dlon=dlon, path=path, dlon_path=dlon_path)


def config_sha256(obj: Any) -> str:
    """SHA-256 of a config's canonical JSON (sorted keys): the same config, the same hash."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
