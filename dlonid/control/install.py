"""Install-DLON (paper Algorithm 1) in closed loop with the simulator
(docs/methods.md#install-dlon, Table III).

Verbatim: observe; SELECT a terminal (none -> stop); grasp it; reset alpha and the LS buffers;
control at F_c with the TM-MPC until d_beta(rho_h, rho_h,g) < eps_g (mate) or N_bar steps (give
up this TM); release; repeat. After a release nothing holds the DLON (gravity off, the medium's
drag damps it): the loop waits, reading only measurements, until no terminal moves more than
``settle_tol`` per control period (at most ``settle_max_s``) before the next SELECT.

The controller reads only measured terminal poses (``DlonSim.observe``), never the simulator's
state. The LS buffers get ydot_{k-1} = (y_k - y_{k-1}) / dt, a backward difference of measured
outputs, paired with the input u_{k-1} applied over that period. Latency and marker dropout
(``install.sensing``) pass through :class:`~dlonid.control.sensing.PoseTracker` (what the
controller does with a late or missing pose is said there); when a TM at its goal may end is
:class:`~dlonid.control.release.ReleaseGate`'s (``install.release``).

A run that cannot finish (no graspable terminal left, or the TM limit ``max_tms`` reached) ends
cleanly with ``finished = False`` and its reason. Terminals without a receptacle are not
installed and never selected.

Table III's columns: c(y) "between TMs" is sampled at every SELECT (the initial state and after
each release and settling), over the un-mated terminals. ``max_c_between`` is their maximum,
``final_c`` the last one (for a finished run: before its last TM, when the last terminal is
still free; afterwards no terminal is free and c(y) is undefined). ``max_c_all`` is the maximum
of c(y) over the free terminals at every control sample, during TMs and between them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dlonid.config import DlonConfig, InstallConfig, ProblemConfig, SimConfig
from dlonid.control.constraints import (
    Clearance,
    cable_lengths,
    d_beta,
    free_mask,
    terminal_clearance,
    workspace_excess,
)
from dlonid.control.mpc import TmMpc
from dlonid.control.release import ReleaseGate
from dlonid.control.select import select
from dlonid.control.sensing import PoseTracker
from dlonid.errors import ConfigError, SimulationError
from dlonid.interrupts import raise_if_interrupted
from dlonid.models import registry
from dlonid.models.base import OutputModel
from dlonid.sim.model import sim_model
from dlonid.sim.scene import problem_scene
from dlonid.sim.simulator import DlonSim

PHASE_IDLE, PHASE_CONTROL = 0, 1


@dataclass
class Event:
    """Something that happened at control sample ``k`` (time ``t``, s)."""

    k: int
    t: float
    kind: str  # select, grasp, mate, give_up, release, settled, fallback, stop
    terminal: int
    detail: str = ""


@dataclass
class InstallRun:
    """One Install-DLON run: the recording at F_c and its summary.

    Arrays have one row per control sample (n samples):

    t (n,) s; y (n, n_t, 3) measured poses; u (n, 3) input applied after the sample (0 when
    nothing is held); held (n,) held terminal or -1; tm (n,) TM index or -1; phase (n,) 0 idle /
    settling, 1 control; alpha (n,) the model's ``alpha_``, weight of B_rb (NaN idle); c (n,)
    c(y) over free terminals (-inf when none is free); c_terminal (n, n_t) max_o c_{t,o} per
    terminal (the held terminal's own receptacle excluded; NaN when mated); ws_excess (n, n_t)
    distance outside W (<= 0 inside); solve_ms (n,) MPC wall time (NaN without a solve);
    solve_ok (n,) bool; base_pose (n, 3) junction pose and q (n, n_joints) joint angles, rad:
    the simulator's state, recorded only so the report can draw the cable (the controller never
    reads it).
    """

    problem: str
    model: str
    n_terminals: int
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    held: np.ndarray
    tm: np.ndarray
    phase: np.ndarray
    alpha: np.ndarray
    c: np.ndarray
    c_terminal: np.ndarray
    ws_excess: np.ndarray
    solve_ms: np.ndarray
    solve_ok: np.ndarray
    base_pose: np.ndarray
    q: np.ndarray
    between_k: np.ndarray
    between_c: np.ndarray
    events: list[Event]
    finished: bool
    reason: str
    n_tms: int
    mated: tuple[int, ...]
    solver_failures: int
    goals: dict[int, tuple[float, float, float]]
    wall_s: float = 0.0

    def metrics(self) -> dict:
        """Table III's numbers for this run (docs/formats.md#install keys, plus a few more)."""
        finite = self.c[np.isfinite(self.c)]
        solves = self.solve_ms[np.isfinite(self.solve_ms)]
        held_c = [self.c_terminal[i, h] for i, h in enumerate(self.held) if h >= 0]

        def num(v: float | None) -> float | None:
            return None if v is None or not np.isfinite(v) else round(float(v), 6)

        bc = self.between_c[np.isfinite(self.between_c)]
        return {
            "finished": bool(self.finished), "reason": self.reason,
            "max_c_between": num(bc.max()) if bc.size else None,
            "final_c": num(bc[-1]) if bc.size else None,
            "max_c_all": num(finite.max()) if finite.size else None,
            "n_tms": int(self.n_tms), "n_mated": len(self.mated),
            "time_s": num(self.t[-1]),
            "solve_ms_median": num(np.median(solves)) if solves.size else None,
            "solve_ms_p95": num(np.percentile(solves, 95)) if solves.size else None,
            "solve_ms_max": num(solves.max()) if solves.size else None,
            "n_solves": int(solves.size),
            "solver_failures": int(self.solver_failures),
            "max_c_held": num(max(held_c)) if held_c else None,
            "max_ws_excess": num(np.nanmax(self.ws_excess)),
            "max_release_drift_m": num(self.release_drift().max(initial=0.0)),
            "wall_s": round(self.wall_s, 2),
        }

    def release_drift(self) -> np.ndarray:
        """(n_releases,) how far the free terminals moved, m (the largest of them), between
        each release and the end of the settling after it: the cable relaxing on its own,
        which no model of ydot = B(y) u predicts."""
        out, start = [], None
        for e in self.events:
            if e.kind == "release":
                start = e.k
            elif e.kind == "settled" and start is not None:
                free = ~np.isnan(self.c_terminal[e.k])  # mated terminals are NaN
                d = np.hypot(*(self.y[e.k, :, :2] - self.y[start, :, :2]).T)[free]
                out.append(float(d.max(initial=0.0)))
                start = None
        return np.array(out)


@dataclass
class _Recorder:
    n_t: int
    rows: dict = field(default_factory=lambda: {k: [] for k in (
        "t", "y", "u", "held", "tm", "phase", "alpha", "c", "c_terminal", "ws_excess",
        "solve_ms", "solve_ok", "base_pose", "q")})

    def add(self, t: float, y: np.ndarray, geom: Clearance, held: int | None, mated: set,
            tm: int, phase: int, shape: tuple[np.ndarray, np.ndarray],
            alpha: float = np.nan) -> int:
        ct = terminal_clearance(geom, y, held)
        free = free_mask(self.n_t, held, mated)
        c = float(ct[free].max()) if free.any() else -np.inf  # c(y), as c_value computes it
        ct[list(mated)] = np.nan
        r = self.rows
        r["t"].append(t)
        r["y"].append(y.copy())
        r["u"].append(np.zeros(3))
        r["held"].append(-1 if held is None else held)
        r["tm"].append(tm)
        r["phase"].append(phase)
        r["alpha"].append(alpha)
        r["c"].append(c)
        r["c_terminal"].append(ct)
        r["ws_excess"].append(workspace_excess(geom, y))
        r["solve_ms"].append(np.nan)
        r["solve_ok"].append(True)
        r["base_pose"].append(shape[0])
        r["q"].append(shape[1])
        return len(r["t"]) - 1

    def arrays(self) -> dict[str, np.ndarray]:
        out = {k: np.asarray(v) for k, v in self.rows.items()}
        out["y"] = out["y"].reshape(-1, self.n_t, 3)
        out["u"] = out["u"].reshape(-1, 3)
        return out


def make_model(name: str, n_terminals: int, held: int, cfg: InstallConfig, N_e: int,
               artifact: Any = None) -> OutputModel:
    """The registered output model ``name`` (:mod:`dlonid.models.registry`), built for a
    DLON of ``n_terminals`` holding ``held`` first; ``artifact`` is what its spec's ``load``
    read (None for a model that needs none).

    Raises
    ------
    UnknownModelError : ``name`` is not registered (a ConfigError listing the registered).
    NotInstallableError : it is an open-loop baseline (persistence), not a closed-loop model.
    """
    spec = registry.get(registry.check_installable(name))
    if "artifact" in spec.needs and artifact is None:
        raise ConfigError(f"model {name!r} needs its artifact (read by its spec's load from "
                          "the work directory)")
    return spec.build(registry.ModelContext(n_terminals, held, cfg, N_e, artifact))


def install_dlon(problem: ProblemConfig, dlon: DlonConfig, sim_cfg: SimConfig,
                 cfg: InstallConfig, model_name: str, seed: int = 0,
                 progress: Callable[[float], None] | None = None,
                 mpc_overrides: dict | None = None, artifact: Any = None) -> InstallRun:
    """Run Install-DLON on one problem with one output model.

    Parameters
    ----------
    problem : the installation problem (its DLON is ``dlon``).
    dlon : the DLON description.
    sim_cfg : physics settings.
    cfg : Install-DLON, model and TM-MPC settings.
    model_name : a closed-loop model (:func:`dlonid.models.registry.installable`): ``rigid``,
        ``composite`` (paper), ``composite_residual``, ``composite_guarded`` (ours), ...
    seed : seeds the measurement noise (used only when ``cfg.noise`` is non-zero).
    progress : called with the simulated time, s, about every simulated second.
    mpc_overrides : extra keyword arguments of :class:`~dlonid.control.mpc.TmMpc` (tests).
    artifact : what the model's spec loaded from the work directory (its ``needs``).

    Returns
    -------
    InstallRun : the recording and its summary; a run that cannot finish (or whose simulation
    fails) is returned with ``finished = False`` and its reason, never raised.
    """
    if sim_cfg.rate_hz % cfg.control_rate_hz:
        raise ConfigError(f"install.control_rate_hz ({cfg.control_rate_hz}) must divide "
                          f"sim.rate_hz ({sim_cfg.rate_hz})")
    registry.check_installable(model_name)  # refused before anything is simulated
    if cfg.hold_max_force is not None:
        sim_cfg = sim_cfg.model_copy(update={"hold_max_force": cfg.hold_max_force})
    loop = _Loop(problem, dlon, sim_cfg, cfg, model_name, seed, progress, mpc_overrides or {},
                 artifact)
    return loop.run()


class _Loop:
    """Algorithm 1 with its recording; one instance per run."""

    def __init__(self, problem: ProblemConfig, dlon: DlonConfig, sim_cfg: SimConfig,
                 cfg: InstallConfig, model_name: str, seed: int,
                 progress: Callable[[float], None] | None, mpc_overrides: dict,
                 artifact: Any = None) -> None:
        self.problem, self.cfg, self.model_name = problem, cfg, model_name
        self.n_sub = sim_cfg.rate_hz // cfg.control_rate_hz
        self.dt = 1.0 / cfg.control_rate_hz
        self.model = sim_model(dlon, sim_cfg)
        self.n_t = self.model.n_terminals
        self.scene = problem_scene(problem)
        self.geom = Clearance.from_scene(self.scene, problem.r_t, problem.r_eps)
        self.goals = {r.terminal: np.array(r.goal) for r in self.scene.receptacles}
        self.candidates = sorted(self.goals)
        N_e = max(1, round(cfg.n_e_s * cfg.control_rate_hz))
        self.dyn = make_model(model_name, self.n_t, self.candidates[0], cfg, N_e, artifact)
        # the MPC predicts with this model: its B_casadi(y, p), p read at every step
        self.mpc = TmMpc(self.geom, self.dyn, self.dt, cfg.mpc,
                         cable=cable_lengths(self.model), anchors=self.goals, **mpc_overrides)
        self.sim = DlonSim(self.model, sim_cfg, self.scene)
        self.rng = np.random.default_rng(seed)
        # latency and dropout (off: the measurement is the controller's pose estimate)
        self.tracker = PoseTracker(cfg.sensing, self.n_t, self.dt, seed)
        self.gate = ReleaseGate(cfg.release, cfg.settle_tol,
                                round(cfg.release_max_s * cfg.control_rate_hz), self.dt,
                                cfg.release_tau_s, cfg.mpc.clearance_margin)
        self.y_meas = np.zeros((self.n_t, 3))  # the latest capture, recorded
        self.progress = progress
        self.next_report = 1.0
        self.rec = _Recorder(self.n_t)
        self.events: list[Event] = []
        self.between_k: list[int] = []
        self.between_c: list[float] = []
        self.mated: set[int] = set()
        self.n_tms = 0
        self.k = 0

    # ------------------------------------------------------------------ measurement
    def observe(self, u: np.ndarray | None = None, model: OutputModel | None = None
                ) -> np.ndarray:
        """Measure (with noise) and return the controller's pose estimate (n_t, 3): the
        measurement itself unless latency or dropout are on (:class:`PoseTracker`). ``u`` is
        the input applied since the last call (None: the first call of the run), ``model`` the
        output model in use (None: nothing held)."""
        n = self.cfg.noise
        y = self.sim.observe(self.rng, n.pos_std_m, n.rot_std_rad)
        self.y_meas = y
        if self.progress is not None and self.sim.time >= self.next_report:
            self.progress(self.sim.time)
            self.next_report = self.sim.time + 1.0
        if u is None:
            return self.tracker.start(y)
        return self.tracker.ingest(y, u, model)

    def record(self, held: int | None, tm: int, phase: int) -> int:
        """Add the latest capture (not delayed, every marker; and, for drawing only, the
        cable's state) to the recording: c(y) is judged on where the terminals are now."""
        return self.rec.add(self.sim.time, self.y_meas, self.geom, held, self.mated, tm, phase,
                            (self.sim.base_pose(), self.sim.joint_angles()))

    def event(self, kind: str, terminal: int = -1, detail: str = "") -> None:
        self.events.append(Event(self.k, self.sim.time, kind, terminal, detail))

    # ------------------------------------------------------------------ Algorithm 1
    def run(self) -> InstallRun:
        wall0 = time.perf_counter()
        finished, reason = False, ""
        with self.sim:
            self.sim.reset(base_pose=np.array(self.problem.initial_pose))
            try:
                y = self.observe()
                self.k = self.record(None, -1, PHASE_IDLE)
                while True:
                    if all(t in self.mated for t in self.candidates):
                        finished, reason = True, "installed"
                        break
                    self.between_k.append(self.k)
                    # c(y) of the sample just recorded (nothing held, the same mated set)
                    self.between_c.append(self.rec.rows["c"][self.k])
                    t_h = select(self.geom, y, self.mated, self.candidates)
                    if t_h is None:
                        reason = "no graspable terminal left"
                        self.event("stop", detail=reason)
                        break
                    if self.n_tms >= self.cfg.max_tms:
                        reason = f"TM limit ({self.cfg.max_tms}) reached"
                        self.event("stop", detail=reason)
                        break
                    self.event("select", t_h)
                    y = self.terminal_manipulation(t_h, y)
                    y = self.settle(y)
            except SimulationError as exc:  # a failed simulation ends this run, not the study
                reason = f"simulation failed: {exc}"
                self.event("stop", detail=reason)
        # A run that saw a signal is not a result, whatever caught it on the way.
        raise_if_interrupted()
        arrays = self.rec.arrays()
        return InstallRun(
            problem=self.problem.name, model=self.model_name, n_terminals=self.n_t, **arrays,
            between_k=np.array(self.between_k, int), between_c=np.array(self.between_c, float),
            events=self.events, finished=finished, reason=reason, n_tms=self.n_tms,
            mated=tuple(sorted(self.mated)), solver_failures=self.mpc.failures_,
            goals={t: (float(g[0]), float(g[1]), float(g[2])) for t, g in self.goals.items()},
            wall_s=time.perf_counter() - wall0)

    def terminal_manipulation(self, t_h: int, y: np.ndarray) -> np.ndarray:
        """Grasp t_h, control it to its goal (mate) or for N_bar steps (give up), release."""
        cfg, rec, sim = self.cfg, self.rec, self.sim
        tm, goal = self.n_tms, self.goals[t_h]
        self.n_tms += 1
        sim.grasp(t_h)
        self.event("grasp", t_h)
        self.dyn.reset(held=t_h, mated=sorted(self.mated))  # alpha_0 = 1, empty LS buffers
        self.mpc.start(goal)
        self.gate.start()
        for step in range(cfg.N_bar + 1):
            sample = self.tracker.sample_
            if step > 0 and sample is not None:  # None: a marker was missing (no difference)
                # ydot_{k-1} from measured outputs only, paired with the input applied then;
                # a model that does not learn online ignores the sample.
                self.dyn.update(*sample)
            for key, v in (("alpha", self.dyn.alpha_), ("phase", PHASE_CONTROL), ("held", t_h),
                           ("tm", tm)):
                rec.rows[key][self.k] = v
            # no mate decision on a missing held-terminal pose
            at_goal = self.tracker.valid[t_h] and d_beta(y[t_h], goal, cfg.mpc.beta) < cfg.eps_g
            self.gate.observe(y, self.tracker.valid)
            if not at_goal:
                self.gate.reset()
            elif self.gate.ready(y, free_mask(self.n_t, t_h, self.mated) & self.tracker.valid,
                                 lambda yr: np.maximum(terminal_clearance(self.geom, yr, t_h),
                                                       workspace_excess(self.geom, yr))):
                sim.mate(t_h, goal)
                self.mated.add(t_h)
                self.event("mate", t_h, f"{self.gate.dwell_} periods held at the goal"
                           if cfg.release != "immediate" else "")
                break
            if step == cfg.N_bar:
                self.event("give_up", t_h, f"goal not reached in N_bar = {cfg.N_bar} steps")
                break
            st = self.mpc.control(y)
            rec.rows["u"][self.k] = st.u
            rec.rows["solve_ms"][self.k] = st.solve_s * 1e3
            rec.rows["solve_ok"][self.k] = st.ok
            if not st.ok:
                self.event("fallback", t_h, f"{st.fallback}: {st.status}")
            sim.step(st.u, self.n_sub)
            y = self.observe(st.u, self.dyn)
            self.k = self.record(t_h, tm, PHASE_CONTROL)
        sim.release()
        self.event("release", t_h)
        return y

    def settle(self, y: np.ndarray) -> np.ndarray:
        """Nothing held: wait, on measurements only, until no terminal moves more than
        settle_tol per control period (at most settle_max_s)."""
        waited = 0.0
        while waited < self.cfg.settle_max_s:
            self.sim.step(None, self.n_sub)
            waited += self.dt
            seen = self.tracker.valid.copy()
            y_new = self.observe(np.zeros(3), None)
            self.k = self.record(None, -1, PHASE_IDLE)
            # on the terminals measured in both samples; settled only with every marker seen
            both = seen & self.tracker.valid
            moved = float(np.abs(y_new[both, :2] - y[both, :2]).max(initial=0.0))
            y = y_new
            if moved < self.cfg.settle_tol and self.tracker.valid.all():
                break
        self.event("settled", detail=f"{waited:.2f} s")
        return y
