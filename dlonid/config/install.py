"""Installation problems and ``run-install``: the TM-MPC and Install-DLON (Table III)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, Field, model_validator

from dlonid.config.base import (
    MAX_STEPS,
    RESULT_NEUTRAL,
    Coord,
    FiniteFloat,
    Jobs,
    NonNegFloat,
    Pose,
    PosFloat,
    SafeName,
    Steps,
    Strict,
    WaitSeconds,
)
from dlonid.config.collect import NoiseConfig
from dlonid.errors import ConfigError


class WorkspaceConfig(Strict):
    x_min: Coord = Field(description="lower x bound, m")
    x_max: Coord = Field(description="upper x bound, m")
    y_min: Coord = Field(description="lower y bound, m")
    y_max: Coord = Field(description="upper y bound, m")

    @model_validator(mode="after")
    def _check(self) -> WorkspaceConfig:
        if self.x_min >= self.x_max or self.y_min >= self.y_max:
            raise ValueError("workspace needs x_min < x_max and y_min < y_max")
        return self


class ObstacleConfig(Strict):
    x: Coord = Field(description="centre x, m")
    y: Coord = Field(description="centre y, m")
    r: PosFloat = Field(description="radius, m")


class ReceptacleConfig(Strict):
    terminal: Annotated[int, Field(ge=0)] = Field(description="the terminal that mates here")
    pose: Pose = Field(description="receptacle pose [x, y, theta] in the world")
    r: PosFloat = Field(description="radius of the receptacle's cylinder, m")
    offset: Pose = Field(description="insertion offset: the terminal's goal in the receptacle "
                         "frame [x, y, theta]")


#: The most obstacles of one problem: the MPC has a clearance row per terminal, obstacle and
#: stage, and the scene checks test every pair (100 000 of them hung `dlonid show`).
MAX_OBSTACLES = 200


class ProblemConfig(Strict):
    """An installation problem (docs/methods.md#install-dlon): a DLON, where it starts, and what
    surrounds it."""

    name: SafeName = Field(description="problem name; it becomes a file name and a metrics "
                           "key")
    description: str = Field("", description="free text")
    dlon: str = Field(description="DLON name or path (a relative path resolves against "
                      "the current directory, else this problem file's folder)")
    initial_pose: Pose = Field(description="junction pose at the start [x, y, theta]")
    workspace: WorkspaceConfig = Field(description="box the terminals must stay in")
    r_t: PosFloat = Field(description="circumscribed terminal radius, m")
    r_eps: NonNegFloat = Field(description="grasping clearance r_epsilon, m")
    receptacles: list[ReceptacleConfig] = Field(min_length=1, description="where terminals "
                                                "mate (one per terminal at most)")
    obstacles: list[ObstacleConfig] = Field([], max_length=MAX_OBSTACLES,
                                            description="circular obstacles")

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
    from dlonid.models.registry import (  # the registry lists them
        NotInstallableError,
        UnknownModelError,
        check_installable,
    )

    try:
        return check_installable(name)
    except (UnknownModelError, NotInstallableError) as exc:  # as a ValueError pydantic names
        raise ValueError(str(exc)) from None                 # the file and the field


#: An output model of the registry (dlonid/models/registry.py) that can run in closed loop;
#: unknown names and open-loop baselines (persistence) are refused.
InstallModel = Annotated[str, AfterValidator(_registered_model)]


def _registered_backend(name: str) -> str:
    from dlonid.control.backends import names  # the registry lists them

    if name not in names():
        raise ValueError(f"unknown MPC backend {name!r}; registered: {', '.join(names())}")
    return name


#: A TM-MPC backend of the registry (dlonid/control/backends.py).
BackendName = Annotated[str, AfterValidator(_registered_backend)]


def _registered_backoff(name: str) -> str:
    from dlonid.control.backoff import names  # the registry lists them

    if name not in names():
        raise ValueError(f"unknown clearance back-off {name!r}; registered: "
                         f"{', '.join(names())}")
    return name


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
    backend: BackendName = Field(
        "rti", description="rti: sqpmethod, one Gauss-Newton SQP iteration per step (real "
        "time); rti_hpipm: the same step with its QP solved by HPIPM's Riccati interior "
        "point (faster: docs/methods.md#the-tm-mpc); fatrop: converged interior point "
        "exploiting the stage structure; ipopt: the same NLP with IPOPT (a do-mpc-style "
        "baseline)")
    qpsol: Literal["piqp", "qpoases"] = Field(
        "piqp", description="QP solver of the rti backend (the choice: "
        "docs/methods.md#the-tm-mpc)")
    circle_slots: Annotated[int, Field(ge=0)] = Field(
        0, description="0: one clearance row per terminal and circle (the paper's "
        "formulation); k > 0: k rows for each terminal with at least k + 2 circles, given "
        "each solve the circles nearest its predicted path, the full problem solved instead "
        "when a circle left out would bind (the same solution with fewer rows; "
        "docs/methods.md#the-tm-mpc)")
    rti_cold_iters: Annotated[int, Field(ge=1, le=1000)] = Field(
        3, description="SQP iterations of a cold-started rti solve (first step of a TM)")
    clearance_margin: NonNegFloat = Field(0.001, description="tightening of every clearance "
                                          "radius and of the workspace box, m")
    backoff: Annotated[str, AfterValidator(_registered_backoff)] = Field(
        "none", description="clearance back-off of the free terminals' rows for the model's "
        "measured prediction error (dlonid/control/backoff.py): none: the paper's; tube: "
        "the running maximum e of each free terminal's one-step residual, stage j tightened "
        "by min(j e, backoff_max_m); gain: the residual per metre the held terminal moved, "
        "times its planned displacement; coast: its measured approach speed towards its "
        "nearest circle times backoff_coast_s, at every stage "
        "(docs/methods.md#the-clearance-back-off)")
    backoff_window: Annotated[int, Field(ge=1)] = Field(
        15, description="tube, gain: control periods of the running maximum of the residuals")
    backoff_max_m: PosFloat = Field(0.01, description="tube, gain: the largest back-off of "
                                    "any clearance row, m")
    backoff_floor_m: PosFloat = Field(
        0.0005, description="gain: the smallest held-terminal displacement per period a "
        "residual is divided by, m")
    backoff_coast_s: PosFloat = Field(
        0.1, description="coast: how long a free terminal goes on towards a circle after the "
        "controller's response, s (its approach speed times this is the back-off)")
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
    max_iter: Annotated[int, Field(ge=0, le=MAX_STEPS)] = Field(
        200, description="fatrop / ipopt iterations")
    mu_init: PosFloat = Field(1e-4, description="fatrop initial barrier parameter")

    @model_validator(mode="after")
    def _check(self) -> MpcConfig:
        if any(lo >= hi for lo, hi in zip(self.u_low, self.u_high, strict=True)):
            raise ValueError("u_low must be below u_high in every component")
        if any(lo > 0 or hi < 0 for lo, hi in zip(self.u_low, self.u_high, strict=True)):
            raise ValueError("the box U must contain u = 0 (the fallback command)")
        return self


def _registered_planner(name: str) -> str:
    from dlonid.control.planners import get  # the registry lists them

    try:
        get(name)
    except ConfigError as exc:  # as a ValueError pydantic names the file and the field
        raise ValueError(str(exc)) from None
    return name


#: A planner of the registry (dlonid/control/planners.py).
PlannerName = Annotated[str, AfterValidator(_registered_planner)]


class StallConfig(Strict):
    """Stall detection (docs/methods.md#planners): over the last ``window_s`` the held terminal
    followed less than ``ratio`` of a commanded translation of at least ``min_command_m``."""

    window_s: WaitSeconds = Field(2.0, description="window of the comparison, s")
    ratio: Annotated[float, Field(gt=0, lt=1)] = Field(
        0.25, description="a stall: the held terminal moved less than this fraction of the "
        "commanded translation along its direction")
    min_command_m: PosFloat = Field(0.03, description="commanded translations over the window "
                                    "shorter than this are never a stall (the slow approach "
                                    "near the goal), m")
    same_state_m: PosFloat = Field(0.01, description="stall_aware planner: a start state is "
                                   "the same as a failed TM's when the mated set is and no "
                                   "terminal is farther than this (planar) from where it was, or "
                                   "no other terminal was manipulated since, m")
    max_give_ups: Annotated[int, Field(ge=1)] = Field(
        2, description="stall_aware planner: a terminal is passed over after this many TMs "
        "given up (N_bar steps, no stall) from the same state; one stall suffices")
    max_failures: Annotated[int, Field(ge=1)] = Field(
        2, description="stall_aware and detour planners: a terminal is passed over, from any "
        "state, after this many failed TMs (stall or give-up) with the same mated set, until "
        "the next mate: the bound that ends a cycle between terminals in a verdict")
    progress_m: PosFloat = Field(0.02, description="stall_aware and detour planners: a TM "
                                 "given up (N_bar, no stall) that ended at least this much "
                                 "closer (planar) to its terminal's goal than the terminal had "
                                 "ever been with this mated set made progress and is not "
                                 "counted as a failure, m")
    detour_m: PosFloat = Field(0.08, description="detour planner: after a stall the terminal "
                               "is tried again through an intermediate goal this far to the "
                               "side of its straight path, away from the cylinder its cable is "
                               "caught on, m")
    via_tol_m: PosFloat = Field(0.01, description="detour planner: the TM turns from the "
                                "intermediate goal to the terminal's goal within this "
                                "(planar) distance of it, m")


class SensingConfig(Strict):
    """Latency and marker dropout of the measured terminal poses (docs/methods.md#sensing);
    the pose noise is ``install.noise``. Off by default."""

    latency_periods: Annotated[int, Field(ge=0, le=30)] = Field(
        0, description="measurements reach the controller this many control periods after "
        "they were taken")
    latency_compensation: Literal["model", "none"] = Field(
        "model", description="model: predict a late measurement forward over the inputs "
        "applied since, with the current output model; none: use it as it is")
    dropout_rate: Annotated[float, Field(ge=0, lt=0.5)] = Field(
        0.0, description="probability that a terminal's pose is missing in a control period "
        "(stationary rate of a two-state Markov chain per terminal)")
    dropout_burst: Annotated[float, Field(ge=1, le=300)] = Field(
        3.0, description="mean length of a dropout burst, control periods")


def _registered_estimator(name: str) -> str:
    from dlonid.models.estimators import names

    if name not in names():
        raise ValueError(f"unknown estimator {name!r}; registered: {', '.join(names())}")
    return name


class InstallConfig(Strict):
    """`dlonid run-install`: Install-DLON (paper Algorithm 1) in simulation
    (docs/methods.md#install-dlon, Table
    III)."""

    problems: list[str] = Field(["easy", "rotated", "obstacles", "wall"], min_length=1,
                                description="problem names (dlonid/configs/problems/NAME.yaml) "
                                "or paths (relative: against the current directory, else the "
                                "study's folder)")
    dlon_from: Literal["problem", "study"] = Field(
        "problem", description="whose DLON the problems are installed with: problem: each "
        "problem file's `dlon:`; study: the study's `dlon:` (the DLON its models were fitted "
        "on), so one set of problems serves DLON variants of one geometry; the problem checks "
        "(receptacles, start clear of the obstacles) run on that DLON")
    models: list[InstallModel] = Field(
        ["rigid", "composite"], min_length=1, description="registered output models "
        "(dlonid/models/registry.py), e.g. rigid: alpha = 1; composite: the paper's alpha B_rb "
        "+ (1 - alpha) B_ls; composite_residual: ours, B_rb + (1 - alpha) B_res; "
        "composite_guarded: ours, the paper's form with alpha kept up while the least squares "
        "predicts worse than the rigid body; not the open-loop baselines of Table II "
        "(persistence)")
    control_rate_hz: Annotated[int, Field(ge=1)] = Field(30, description="F_c; must divide "
                                                         "sim.rate_hz")
    eps_g: PosFloat = Field(2.5e-5, description="goal tolerance on d_beta, m^2")
    N_bar: Steps = Field(1800, description="max control steps of one TM")
    max_tms: Annotated[int, Field(ge=1, le=1000)] = Field(12, description="max TMs of one run")
    planner: PlannerName = Field(
        "paper", description="how the next terminal is chosen (dlonid/control/planners.py): "
        "paper: the paper's SELECT, stateless, a stalled TM runs to N_bar; stall_aware: ours, "
        "a stalled TM ends early and a (terminal, start state) that failed is not tried again; "
        "detour: ours, stall_aware and after a stall the terminal once more through an "
        "intermediate goal beside its path (docs/methods.md#planners)")
    stall: StallConfig = Field(StallConfig(), description="stall detection (both planners "
                               "log it as an event; stall_aware also ends the TM)")
    gamma: Annotated[float, Field(gt=0, le=1)] = Field(
        0.99, description="alpha discount per control step of the composite model (why not "
        "faster: docs/methods.md#install-dlon)")
    gamma_residual: Annotated[float, Field(gt=0, le=1)] = Field(
        0.99, description="alpha discount of composite_residual, as for the composite "
        "(docs/methods.md#install-dlon)")
    n_e_s: PosFloat = Field(1.0, description="least-squares window N_e, s")
    ls_rcond: PosFloat = Field(1e-3, description="singular-value cut-off of the minimum-norm "
                               "least squares, relative to the largest")
    ls_lam: NonNegFloat = Field(0.0, description="ridge weight per sample (0: minimum-norm)")
    settle_tol: PosFloat = Field(2e-5, description="after a release: settled when no terminal "
                                 "moves more than this per control period, m (measured)")
    settle_max_s: WaitSeconds = Field(4.0, description="longest wait for the DLON to settle, s")
    hold_max_force: PosFloat | None = Field(
        20.0, description="force limit of the gripper during installation, N (None: "
        "sim.hold_max_force); a mated terminal holds sim.mate_force_factor times it; why 20 N: "
        "docs/methods.md#gripper-force")
    noise: NoiseConfig = Field(NoiseConfig(), description="noise on the measured terminal "
                               "poses the controller reads")
    sensing: SensingConfig = Field(SensingConfig(), description="latency and marker dropout "
                                   "of the measurements")
    estimator: Annotated[str, AfterValidator(_registered_estimator)] = Field(
        "raw", description="how the adaptive models estimate B from the measured samples "
        "(dlonid/models/estimators.py): raw: the paper's least squares on finite differences; "
        "rigid_prior: the posterior mean with B_rb as prior mean, weighted by install.noise; "
        "integral_prior: the same fitted to the integrated samples (pose displacements); "
        "kalman: a Kalman filter on the terminal poses (process model: the current output "
        "model) gives the paper's least squares its samples (and, by install.kalman_feeds, "
        "the controller its state)")
    estimator_prior_frac: PosFloat = Field(
        1.0, description="rigid_prior, integral_prior: prior std of the response to a "
        "full-scale input, as a fraction of the held terminal's full-scale speed")
    kalman_q_frac: PosFloat = Field(
        0.1, description="kalman: process noise std per control period, as a fraction of the "
        "held terminal's full-scale displacement per period (speed or turn rate times 1 / "
        "control_rate_hz); the measurement noise is install.noise")
    kalman_feeds: Literal["both", "state", "samples"] = Field(
        "samples", description="kalman: what reads the filtered poses: samples: the adaptive "
        "least squares' samples only (the controller's state is the measurement, as with raw); "
        "both: also the controller's state; state: the state only (the samples are raw "
        "differences). Why samples: docs/notes/2026-12-24-kalman.md")
    release: Literal["immediate", "settled", "predicted"] = Field(
        "immediate", description="immediate: the paper's, mate and release as soon as the "
        "goal is reached; settled: keep the terminal held at its goal under the TM-MPC until "
        "no free terminal moves more than settle_tol per period (at most release_max_s), then "
        "mate and release, so the cable relaxes under control; predicted: release at once "
        "when the predicted rest of the relaxation (velocity times release_tau_s) keeps every "
        "free terminal clear by mpc.clearance_margin, else hold as settled does")
    release_tau_s: PosFloat = Field(
        4.0, description="predicted release: the cable's relaxation time constant assumed, s")
    release_max_s: WaitSeconds = Field(
        8.0, description="settled / predicted release: longest hold at the goal, s")
    mpc: MpcConfig = Field(MpcConfig(), description="the TM-MPC")
    jobs: Jobs = Field(1, description="runs in parallel processes (the runs do not depend on "
                       "it; their solve times are measured under that load)",
                       json_schema_extra=RESULT_NEUTRAL)

