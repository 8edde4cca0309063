"""Typed configs: one pydantic model per stage, loaded from YAML with errors naming file and field.

Defaults live in ``configs/`` (the shipped study, DLON and problem files); the models here only
say what a valid value is. Unknown keys are refused everywhere (``extra='forbid'``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from pathlib import Path
from typing import Annotated, Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from dlonid.errors import ConfigError

PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Pose = tuple[FiniteFloat, FiniteFloat, FiniteFloat]


class Strict(BaseModel):
    """Base of every config model: unknown keys are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", frozen=True)


# ----------------------------------------------------------------------------- DLON description
class BranchMaterial(Strict):
    """Per-branch geometry and material; every field may come from the DLON's ``defaults``."""

    links: Annotated[int, Field(ge=1, le=200)] = Field(description="rigid links in the branch")
    radius: PosFloat = Field(description="cable radius, m")
    linear_density: PosFloat = Field(description="mass per length, kg/m")
    bending_stiffness: PosFloat = Field(description="EI, N m^2; joint spring k = EI / link length")
    damping: NonNegFloat = Field(description="joint damping c, N m s/rad")
    joint_limit_deg: Annotated[float, Field(gt=0, le=180)] = Field(
        description="max |q - q_rest| per joint, degrees"
    )
    joint_friction: NonNegFloat = Field(description="Coulomb joint friction torque, N m")
    rest_curvature: FiniteFloat = Field(0.0, description="signed rest curvature, 1/m")


class Branch(BranchMaterial):
    """One stiff DLO of the network: it starts at the junction or part-way along another branch
    and always ends in a terminal."""

    name: str = Field(min_length=1)
    parent: str | None = Field(None, description="branch it starts on; None: the junction")
    at: float = Field(
        0.0, description="where along the parent it starts, fraction of the parent's length"
    )
    heading_deg: FiniteFloat = Field(
        description="start direction: from the junction's x axis, or from the parent's tangent"
    )
    length: PosFloat = Field(description="branch length, m (terminal not included)")

    @model_validator(mode="after")
    def _check_at(self) -> Branch:
        if self.parent is None and self.at != 0.0:
            raise ValueError("'at' is only meaningful with a 'parent' branch")
        if self.parent is not None and not 0.0 < self.at < 1.0:
            raise ValueError("'at' must lie strictly between 0 and 1 (a fraction of the parent)")
        return self


class Terminal(Strict):
    size: PosFloat = Field(description="cube side length, m")
    mass: PosFloat = Field(description="kg")


class Junction(Strict):
    radius: PosFloat = Field(description="collision sphere radius, m")
    mass: PosFloat = Field(description="kg")


class Drag(Strict):
    """Medium drag, PyBullet's per-link ``linearDamping`` / ``angularDamping``."""

    linear: NonNegFloat = 0.5
    angular: NonNegFloat = 0.5


class Stabiliser(Strict):
    """Numerical stabiliser of the explicit joint springs at the simulation rate: every body's
    rotational inertia is raised to at least ``spring_factor * k_max * dt^2`` and
    ``damping_factor * c_max * dt``. It is not physics; it keeps the explicit spring stable."""

    spring_factor: NonNegFloat = 5.0
    damping_factor: NonNegFloat = 8.0


class DlonConfig(Strict):
    """A DLON: a tree of branches from one junction, each ending in a cube terminal.

    Terminal ``i`` is at the end of branch ``i`` (the order of ``branches``)."""

    name: str
    description: str = ""
    junction: Junction
    terminal: Terminal
    drag: Drag = Drag()
    stabiliser: Stabiliser = Stabiliser()
    branches: list[Branch] = Field(min_length=2)

    @model_validator(mode="before")
    @classmethod
    def _apply_defaults(cls, data: Any) -> Any:
        # Per-branch material may be given once under `defaults`; a branch's own value wins.
        if isinstance(data, dict) and "defaults" in data:
            data = dict(data)
            defaults = data.pop("defaults") or {}
            if not isinstance(defaults, dict):
                raise ValueError("'defaults' must be a mapping of branch fields")
            unknown = set(defaults) - set(BranchMaterial.model_fields)
            if unknown:
                raise ValueError(f"'defaults' has unknown branch fields: {sorted(unknown)}")
            branches = data.get("branches")
            if isinstance(branches, list):
                data["branches"] = [
                    {**defaults, **b} if isinstance(b, dict) else b for b in branches
                ]
        return data

    @model_validator(mode="after")
    def _check_tree(self) -> DlonConfig:
        seen: set[str] = set()
        for i, b in enumerate(self.branches):
            if b.name in seen:
                raise ValueError(f"branches[{i}]: duplicate branch name {b.name!r}")
            if b.parent is not None and b.parent not in seen:
                raise ValueError(
                    f"branches[{i}] ({b.name!r}): parent {b.parent!r} must be a branch listed "
                    "before it"
                )
            seen.add(b.name)
        return self

    @property
    def n_terminals(self) -> int:
        return len(self.branches)


# ----------------------------------------------------------------------------- simulation / collect
class SimConfig(Strict):
    """Physics settings shared by every stage that simulates."""

    rate_hz: Annotated[int, Field(ge=30, le=10000)] = 240
    hold_max_force: PosFloat = Field(200.0, description="N, bound of the holding constraint")
    hold_lead: NonNegFloat = Field(
        5.0,
        description="pivot lead in steps of u*dt: PyBullet's fixed constraint lags the pivot by "
        "about 5 steps (its internal ERP is 0.2 and changeConstraint's erp does not reach a "
        "multibody constraint), so leading by 5 removes the lag",
    )
    max_joint_speed: PosFloat = Field(
        90.0, description="rad/s; above this the simulation is declared diverged"
    )


class FilterConfig(Strict):
    cutoff_hz: PosFloat = 5.0
    order: Annotated[int, Field(ge=1, le=10)] = 4


class NoiseConfig(Strict):
    pos_std_m: NonNegFloat = 0.0
    rot_std_rad: NonNegFloat = 0.0


class CollectConfig(Strict):
    """`dlonid collect`: paper SIII-A, SPEC S3."""

    n_trajectories: Annotated[int, Field(ge=3)] = 300
    duration_s: PosFloat = 15.0
    sample_rate_hz: Annotated[int, Field(ge=1)] = 30
    held_terminal: Annotated[int, Field(ge=0)] = 0
    initial_pose: Pose = Field((0.0, 0.0, 0.0), description="junction pose [x, y, theta]")
    u_low: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = (-0.05, -0.05, -0.3)
    u_high: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = (0.05, 0.05, 0.3)
    trim_s: tuple[NonNegFloat, NonNegFloat] = Field(
        (1.0, 4.0), description="per-trajectory trim drawn uniformly from [min, max], s"
    )
    end_margin_s: NonNegFloat = Field(
        0.5, description="dropped at the end, where the zero-phase filter has edge effects"
    )
    filter: FilterConfig = FilterConfig()
    noise: NoiseConfig = NoiseConfig()
    splits: tuple[PosFloat, PosFloat, PosFloat] = (0.70, 0.15, 0.15)
    jobs: Annotated[int, Field(ge=1)] = 1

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


# ----------------------------------------------------------------------------- problems
class WorkspaceConfig(Strict):
    x_min: FiniteFloat
    x_max: FiniteFloat
    y_min: FiniteFloat
    y_max: FiniteFloat

    @model_validator(mode="after")
    def _check(self) -> WorkspaceConfig:
        if self.x_min >= self.x_max or self.y_min >= self.y_max:
            raise ValueError("workspace needs x_min < x_max and y_min < y_max")
        return self


class ObstacleConfig(Strict):
    x: FiniteFloat
    y: FiniteFloat
    r: PosFloat = Field(description="radius, m")


class ReceptacleConfig(Strict):
    terminal: Annotated[int, Field(ge=0)] = Field(description="the terminal that mates here")
    pose: Pose = Field(description="receptacle pose [x, y, theta] in the world")
    r: PosFloat = Field(description="radius of the receptacle's cylinder, m")
    offset: Pose = Field(description="insertion offset: the terminal's goal in the receptacle "
                         "frame [x, y, theta]")


class ProblemConfig(Strict):
    """An installation problem (SPEC S7): a DLON, where it starts, and what surrounds it."""

    name: str
    description: str = ""
    dlon: str
    initial_pose: Pose = Field(description="junction pose at the start [x, y, theta]")
    workspace: WorkspaceConfig
    r_t: PosFloat = Field(description="circumscribed terminal radius, m")
    r_eps: NonNegFloat = Field(description="grasping clearance r_epsilon, m")
    receptacles: list[ReceptacleConfig] = Field(min_length=1)
    obstacles: list[ObstacleConfig] = []

    @model_validator(mode="after")
    def _check(self) -> ProblemConfig:
        terms = [r.terminal for r in self.receptacles]
        if len(set(terms)) != len(terms):
            raise ValueError("receptacles: each terminal may have one receptacle only")
        return self


# ----------------------------------------------------------------------------- study
class StudyConfig(Strict):
    """A study: the DLON, the simulation and every stage's settings, in one file."""

    name: str = Field(pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    seed: Annotated[int, Field(ge=0, lt=2**32)] = 0
    dlon: str = Field(description="DLON name (configs/dlon/NAME.yaml) or a path to a DLON file")
    sim: SimConfig = SimConfig()
    collect: CollectConfig = CollectConfig()

    @field_validator("dlon")
    @classmethod
    def _nonempty(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("must name a DLON")
        return v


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


# ----------------------------------------------------------------------------- loading
M = TypeVar("M", bound=BaseModel)


def configs_dir() -> Path:
    """Where named configs are looked up: ``$DLONID_CONFIGS``, else ``./configs``, else the
    ``configs/`` beside the package (an editable install from the repository)."""
    env = os.environ.get("DLONID_CONFIGS")
    if env:
        return Path(env)
    local = Path.cwd() / "configs"
    if local.is_dir():
        return local
    return Path(__file__).resolve().parent.parent / "configs"


def resolve_config_path(name_or_path: str | os.PathLike[str], kind: str) -> Path:
    """``NAME`` means ``configs/<kind>/NAME.yaml``; anything with a suffix or a slash is a path."""
    s = str(name_or_path)
    p = Path(s)
    if p.suffix in {".yaml", ".yml"} or os.sep in s or "/" in s:
        return p
    return configs_dir() / kind / f"{s}.yaml"


def _format_validation(path: Path, err: ValidationError) -> str:
    lines = [f"{path}: invalid config ({err.error_count()} problem(s)):"]
    for e in err.errors():
        field = ".".join(str(x) for x in e["loc"]) or "(top level)"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown key (check its spelling; see the shipped configs for valid keys)"
        lines.append(f"  {field}: {msg}")
    return "\n".join(lines)


def read_yaml(path: Path) -> Any:
    """Parse a YAML file, turning every failure into a ConfigError naming the file."""
    if not path.is_file():
        raise ConfigError(f"{path}: config file not found")
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc


def load_model(path: Path, model: type[M], data: Any = None) -> M:
    """Validate ``data`` (or the YAML at ``path``) as ``model``; errors name file and field."""
    if data is None:
        data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys at the top level")
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_validation(path, exc)) from exc


def load_dlon(
    name_or_path: str | os.PathLike[str], base: Path | None = None
) -> tuple[DlonConfig, Path]:
    """Load a DLON description by name or path (relative paths resolve against ``base``)."""
    path = resolve_config_path(name_or_path, "dlon")
    if base is not None and not path.is_absolute() and not path.exists():
        path = base / path
    return load_model(path, DlonConfig), path


def load_study(
    name_or_path: str | os.PathLike[str], overrides: dict[str, Any] | None = None
) -> Study:
    """Load a study config and its DLON. ``overrides`` maps dotted keys (``collect.jobs``) to
    values given on the command line; they win over the file and are validated like it."""
    path = resolve_config_path(name_or_path, "study")
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of keys at the top level")
    for dotted, value in (overrides or {}).items():
        if value is None:
            continue
        node = data
        *parents, leaf = dotted.split(".")
        for key in parents:
            node = node.setdefault(key, {})
        node[leaf] = value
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

