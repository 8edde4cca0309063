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
from typing import Annotated, Any, Literal, TypeVar

import yaml
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from dlonid.errors import ConfigError
from dlonid.paths import check_name

PosFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
#: A coordinate in the plane, m, or an angle, rad: finite and within 1 km (or 1000 rad) of
#: the origin, far beyond any robot's reach (PyBullet diverges on poses near 1e308).
Coord = Annotated[float, Field(ge=-1e3, le=1e3, allow_inf_nan=False)]
Pose = tuple[Coord, Coord, Coord]
#: Worker processes: the same bound as the commands' --jobs.
Jobs = Annotated[int, Field(ge=1, le=256)]
#: A name that becomes a file name or a metrics key (:data:`dlonid.paths.NAME_PATTERN`).
SafeName = Annotated[str, AfterValidator(check_name)]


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

    name: SafeName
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


# ----------------------------------------------------------------------------- fit-maps
# Bounds on the network sizes (far above any useful value): a width of 10^9 would allocate
# exabytes of weights before the first epoch.
LayersRange = tuple[Annotated[int, Field(ge=1, le=32)], Annotated[int, Field(ge=1, le=32)]]
WidthRange = tuple[Annotated[int, Field(ge=1, le=8192)], Annotated[int, Field(ge=1, le=8192)]]
PosRange = tuple[PosFloat, PosFloat]


class MapsSearchSpace(Strict):
    """Optuna search space of each output-map MLP (ĥ and Ĥ); [low, high] ranges."""

    n_layers: LayersRange = Field((1, 4), description="hidden layers")
    width: WidthRange = Field((16, 128), description="units per hidden layer (log-uniform)")
    activations: list[Literal["tanh", "silu", "relu"]] = Field(["tanh", "silu"], min_length=1)
    lr: PosRange = Field((1e-3, 2e-2), description="AdamW learning rate (log-uniform)")
    weight_decay: PosRange = Field((1e-8, 1e-3), description="AdamW weight decay (log-uniform)")
    batch_sizes: list[Annotated[int, Field(ge=1, le=2**20)]] = Field([256, 512, 1024],
                                                                     min_length=1)

    @model_validator(mode="after")
    def _check(self) -> MapsSearchSpace:
        for name in ("n_layers", "width", "lr", "weight_decay"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ValueError(f"{name}: [low, high] needs low <= high")
        return self


class MapsConfig(Strict):
    """`dlonid fit-maps`: the output map ĥ and its inverse Ĥ (paper SIII-B,
    docs/methods.md#output-maps)."""

    n_trials: Annotated[int, Field(ge=1)] = Field(30, description="Optuna trials per network")
    timeout_s: PosFloat | None = Field(None, description="wall-time budget of the whole stage, "
                                       "s: no trial starts after it (None: trials only)")
    max_epochs: Annotated[int, Field(ge=1)] = 300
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
    search: MapsSearchSpace = MapsSearchSpace()
    jobs: Jobs = Field(1, description="worker processes (>= 2: ĥ and Ĥ "
                                              "in parallel; more: parallel trials)")


# ----------------------------------------------------------------------------- fit-sindy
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
    n_trials: Annotated[int, Field(ge=1)] = Field(200, description="Optuna trials (lambda, T)")
    lam_range: PosRange = Field((1e-3, 1e3), description="lambda search range (log-uniform)")
    threshold_range: PosRange = Field((1e-3, 1.0), description="T search range (log-uniform), "
                                      "raw coefficient units")
    paper_trial: bool = Field(True, description="evaluate the paper's (0.957, 0.108) first")
    max_iter: Annotated[int, Field(ge=1)] = Field(20, description="threshold rounds")
    unbias: bool = Field(False, description="refit each final support by least squares")
    lasso_max_steps: Annotated[int, Field(ge=1)] = Field(2000, description="stlasso: cap on "
                                                         "feature-sign steps per Lasso solve")
    rollout_s: PosFloat = Field(11.0, description="open-loop rollout length for the figure, s "
                                "(clipped to the trajectory length)")
    rollout_trajectory: Annotated[int, Field(ge=0)] = Field(
        0, description="which test trajectory to roll out (index within the test split)")

    @model_validator(mode="after")
    def _check(self) -> SindyConfig:
        for name in ("lam_range", "threshold_range"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ValueError(f"{name}: [low, high] needs low <= high")
        return self


# ----------------------------------------------------------------------------- eval-composite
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


# ----------------------------------------------------------------------------- problems
class WorkspaceConfig(Strict):
    x_min: Coord
    x_max: Coord
    y_min: Coord
    y_max: Coord

    @model_validator(mode="after")
    def _check(self) -> WorkspaceConfig:
        if self.x_min >= self.x_max or self.y_min >= self.y_max:
            raise ValueError("workspace needs x_min < x_max and y_min < y_max")
        return self


class ObstacleConfig(Strict):
    x: Coord
    y: Coord
    r: PosFloat = Field(description="radius, m")


class ReceptacleConfig(Strict):
    terminal: Annotated[int, Field(ge=0)] = Field(description="the terminal that mates here")
    pose: Pose = Field(description="receptacle pose [x, y, theta] in the world")
    r: PosFloat = Field(description="radius of the receptacle's cylinder, m")
    offset: Pose = Field(description="insertion offset: the terminal's goal in the receptacle "
                         "frame [x, y, theta]")


class ProblemConfig(Strict):
    """An installation problem (docs/methods.md#install-dlon): a DLON, where it starts, and what
    surrounds it."""

    name: SafeName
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


# ----------------------------------------------------------------------------- run-install
Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]
NonNegVec3 = tuple[NonNegFloat, NonNegFloat, NonNegFloat]


def _registered_model(name: str) -> str:
    from dlonid.models.registry import UnknownModelError, check_name  # the registry lists them

    try:
        return check_name(name)
    except UnknownModelError as exc:  # as a ValueError pydantic names the file and the field
        raise ValueError(str(exc)) from None


#: An output model of the registry (dlonid/models/registry.py); unknown names are refused.
InstallModel = Annotated[str, AfterValidator(_registered_model)]


class MpcConfig(Strict):
    """TM-MPC (paper eq. TM-MPC, docs/methods.md#install-dlon): horizon, weights, input box U, soft
    constraints and
    the solver backend. Costs are in SI units: d_beta in m^2, u in m/s and rad/s."""

    N: Annotated[int, Field(ge=1, le=200)] = Field(20, description="horizon, control steps")
    Q: NonNegVec3 = Field((0.25, 0.25, 0.0125), description="diagonal input weight, s^2 "
                          "(m^2/(m/s)^2): sqrt(Q/1) is the approach time constant, s")
    Q_delta: NonNegVec3 = Field((1.0, 1.0, 0.05), description="diagonal input-increment weight")
    p: NonNegFloat = Field(10.0, description="terminal-cost factor on d_beta")
    beta: NonNegFloat = Field(0.05, description="rotational weight of d_beta, m^2")
    u_low: Vec3 = Field((-0.05, -0.05, -0.3), description="box U, lower [vx, vy, wz]")
    u_high: Vec3 = Field((0.05, 0.05, 0.3), description="box U, upper [vx, vy, wz]")
    backend: Literal["rti", "fatrop", "ipopt"] = Field(
        "rti", description="rti: sqpmethod, one Gauss-Newton SQP iteration per step (real "
        "time); fatrop: converged interior point exploiting the stage structure; ipopt: the "
        "same NLP with IPOPT (a do-mpc-style baseline)")
    qpsol: Literal["piqp", "qpoases"] = Field(
        "piqp", description="QP solver of the rti backend (bench/bench_mpc.py: piqp 3 ms, "
        "qpoases as accurate but ~15x slower; osqp and daqp were inaccurate here and hpipm "
        "does not accept this stage layout)")
    rti_cold_iters: Annotated[int, Field(ge=1)] = Field(
        3, description="SQP iterations of a cold-started rti solve (first step of a TM)")
    clearance_margin: NonNegFloat = Field(0.001, description="tightening of every clearance "
                                          "radius and of the workspace box, m")
    workspace_scale: PosFloat = Field(0.05, description="workspace rows are divided by this "
                                      "length, m, to be dimensionless like the clearance rows")
    slack_l1: PosFloat = Field(1000.0, description="exact L1 penalty on constraint slacks")
    slack_l2: NonNegFloat = Field(100.0, description="quadratic penalty on constraint slacks")
    own_receptacle: Literal["exclude", "collision"] = Field(
        "collision", description="the held terminal's own receptacle, excluded from c(y) while "
        "it is inserted: exclude it from the MPC too, or keep a collision-only row of radius "
        "r_o + r_t (no r_eps) so the cube goes around the cylinder, not into it")
    reach_fraction: Annotated[float, Field(gt=0, le=1)] = Field(
        0.995, description="the held terminal stays within this fraction of the cable length "
        "from every mated terminal (pulling the cable taut jams the simulated DLON)")
    fallback_steps: Annotated[int, Field(ge=0)] = Field(
        3, description="after a solver failure, steps of the shifted previous plan before "
        "zero velocity")
    tol: PosFloat = Field(1e-6, description="fatrop / ipopt tolerance")
    max_iter: Annotated[int, Field(ge=0)] = Field(200, description="fatrop / ipopt iterations")
    mu_init: PosFloat = Field(1e-4, description="fatrop initial barrier parameter")

    @model_validator(mode="after")
    def _check(self) -> MpcConfig:
        if any(lo >= hi for lo, hi in zip(self.u_low, self.u_high, strict=True)):
            raise ValueError("u_low must be below u_high in every component")
        if any(lo > 0 or hi < 0 for lo, hi in zip(self.u_low, self.u_high, strict=True)):
            raise ValueError("the box U must contain u = 0 (the fallback command)")
        return self


class InstallConfig(Strict):
    """`dlonid run-install`: Install-DLON (paper Algorithm 1) in simulation
    (docs/methods.md#install-dlon, Table
    III)."""

    problems: list[str] = Field(["easy", "rotated", "obstacles", "wall"], min_length=1,
                                description="problem names (configs/problems/NAME.yaml) or "
                                "paths")
    models: list[InstallModel] = Field(
        ["rigid", "composite"], min_length=1, description="registered output models "
        "(dlonid/models/registry.py), e.g. rigid: alpha = 1; composite: the paper's alpha B_rb "
        "+ (1 - alpha) B_ls; composite_residual: ours, B_rb + (1 - alpha) B_res; "
        "composite_guarded: ours, the paper's form with alpha kept up while the least squares "
        "predicts worse than the rigid body")
    control_rate_hz: Annotated[int, Field(ge=1)] = Field(30, description="F_c; must divide "
                                                         "sim.rate_hz")
    eps_g: PosFloat = Field(2.5e-5, description="goal tolerance on d_beta, m^2")
    N_bar: Annotated[int, Field(ge=1)] = Field(1800, description="max control steps of one TM")
    max_tms: Annotated[int, Field(ge=1)] = Field(12, description="max TMs of one run")
    gamma: Annotated[float, Field(gt=0, le=1)] = Field(
        0.99, description="alpha discount per control step of the composite model (0.95 drops "
        "alpha below 0.05 in 2 s and the min-norm B_ls of a few samples makes the MPC chatter)")
    gamma_residual: Annotated[float, Field(gt=0, le=1)] = Field(
        0.99, description="alpha discount of composite_residual, as for the composite (on "
        "`obstacles` 0.98 and 0.93 let a free terminal violate its clearance by 25 and 17 mm)")
    n_e_s: PosFloat = Field(1.0, description="least-squares window N_e, s")
    ls_rcond: PosFloat = 1e-3
    ls_lam: NonNegFloat = 0.0
    settle_tol: PosFloat = Field(2e-5, description="after a release: settled when no terminal "
                                 "moves more than this per control period, m (measured)")
    settle_max_s: PosFloat = Field(4.0, description="longest wait for the DLON to settle, s")
    hold_max_force: PosFloat | None = Field(
        20.0, description="force limit of the gripper and of the mating constraints during "
        "installation, N (None: sim.hold_max_force, 200 N). A gripper of 100 N or more "
        "pulling a taut cable away from a mated terminal makes PyBullet diverge "
        "(tests/test_sim.py); 20 N yields instead")
    noise: NoiseConfig = NoiseConfig()
    mpc: MpcConfig = MpcConfig()
    jobs: Jobs = Field(1, description="runs in parallel processes "
                                              "(solve times are measured under that load)")


# ----------------------------------------------------------------------------- study
class StudyConfig(Strict):
    """A study: the DLON, the simulation and every stage's settings, in one file."""

    name: SafeName
    description: str = ""
    seed: Annotated[int, Field(ge=0, lt=2**32)] = 0
    dlon: str = Field(description="DLON name (configs/dlon/NAME.yaml) or a path to a DLON file")
    sim: SimConfig = SimConfig()
    collect: CollectConfig = CollectConfig()
    maps: MapsConfig = MapsConfig()
    sindy: SindyConfig = SindyConfig()
    composite: CompositeConfig = CompositeConfig()
    install: InstallConfig = InstallConfig()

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
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a text (UTF-8) file, so not a YAML config ({exc}); "
                          "give the study, DLON or problem YAML file") from exc
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config file: {exc.strerror or exc}") from exc
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    except RecursionError as exc:  # the parser recurses once per nesting level
        raise ConfigError(f"{path}: the YAML is nested too deeply to read; a config needs a "
                          "few levels, so flatten it") from exc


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


def _set_dotted(data: dict[str, Any], dotted: str, value: Any, path: Path) -> None:
    """``data[a][b][c] = value`` for ``'a.b.c'``, making missing sections; ConfigError naming
    the key when a part is empty or a parent is not a section (``seed.x``)."""
    parts = dotted.split(".")
    if not all(p.strip() for p in parts):
        raise ConfigError(f"{path}: setting {dotted!r}: every part of a dotted key needs a "
                          "name (e.g. install.gamma)")
    node = data
    for i, key in enumerate(parts[:-1]):
        child = node.get(key)
        if child is None:
            child = node[key] = {}
        elif not isinstance(child, dict):
            where = ".".join(parts[:i + 1])
            raise ConfigError(f"{path}: setting {dotted!r}: {where} is a value "
                              f"({child!r}), not a section with keys; set {where} itself")
        node = child
    node[parts[-1]] = value


def set_dotted(data: dict[str, Any], overrides: dict[str, Any],
               path: Path = Path("(command line)")) -> None:
    """Set each dotted key (``collect.jobs``) of ``overrides`` in the nested mapping ``data``,
    creating sections as needed; a None value leaves the key alone (an option not given)."""
    for dotted, value in overrides.items():
        if value is not None:
            _set_dotted(data, dotted, value, path)


def load_study(
    name_or_path: str | os.PathLike[str], overrides: dict[str, Any] | None = None, *,
    sets: dict[str, Any] | None = None,
) -> Study:
    """Load a study config and its DLON.

    Parameters
    ----------
    name_or_path : ``NAME`` (``configs/study/NAME.yaml``) or a path.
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
        _set_dotted(data, dotted, value, path)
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


# ----------------------------------------------------------------------------- calibrate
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

    @model_validator(mode="after")
    def _check(self) -> CalibrateSearch:
        ranges = {k: v for k, v in self if v is not None}
        if not ranges:
            raise ValueError("every search range is null: there is nothing to calibrate")
        for name, (lo, hi) in ranges.items():
            if lo > hi:
                raise ValueError(f"{name}: [low, high] needs low <= high")
        if self.joint_limit_deg is not None and self.joint_limit_deg[1] > 180:
            raise ValueError("joint_limit_deg: a joint limit is at most 180 degrees")
        return self


class CalibrateProtocol(Strict):
    """The short collection each trial runs: the study's collect settings with these changes."""

    n_trajectories: Annotated[int, Field(ge=3)] = 24
    duration_s: PosFloat | None = Field(None, description="s (None: the study's)")
    trim_s: tuple[NonNegFloat, NonNegFloat] | None = Field(None, description="None: the "
                                                           "study's")
    jobs: Annotated[int, Field(ge=1)] = Field(1, description="worker processes per collection")


class StDloCheckConfig(Strict):
    """The stiff-DLO constraint (dlonid.stiffness.check_stiff_dlo); the paper's definition."""

    n_perturbations: Annotated[int, Field(ge=1)] = 3
    amplitude_rad: PosFloat = 0.15
    settle_s: PosFloat = 10.0
    tol_m: PosFloat = 0.002
    hold_s: NonNegFloat | None = Field(None, description="it must stay within tol_m this long "
                                       "after settle_s, s (None: settle_s / 2)")
    seed: Annotated[int, Field(ge=0)] = 0


class CalibrateConfig(Strict):
    """`dlonid calibrate`: search a DLON's material for target behaviour (issue #11)."""

    name: SafeName | None = Field(None, description="name of the calibrated DLON (None: "
                                  "<base>_cal); it becomes a file name")
    n_trials: Annotated[int, Field(ge=1)] = 30
    n_startup_trials: Annotated[int, Field(ge=0)] = Field(8, description="random trials "
                                                          "before TPE models")
    seed: Annotated[int, Field(ge=0, lt=2**32)] = 0
    evaluate_base: bool = Field(True, description="also score the base DLON on the protocol")
    targets: CalibrateTargets
    search: CalibrateSearch = CalibrateSearch()
    protocol: CalibrateProtocol = CalibrateProtocol()
    stdlo: StDloCheckConfig = StDloCheckConfig()
