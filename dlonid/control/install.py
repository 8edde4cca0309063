"""Install-DLON (paper Algorithm 1) in closed loop with the simulator
(docs/methods.md#install-dlon, Table III).

Verbatim: observe; SELECT a terminal (none -> stop; the planner ``install.planner``, paper by
default, :mod:`dlonid.control.planners`); grasp it; reset alpha and the LS buffers;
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

Every TM is watched by a stall detector (:mod:`dlonid.control.stall`: the held terminal not
following the commanded translation); a stall is a ``stall`` event, and a planner with
``stop_on_stall`` (stall_aware) ends the TM there instead of running to N_bar. The planner is
told how each TM ended (mate, give_up, stall) and from which measured state it started.

A run that cannot finish (no graspable terminal left, the planner's verdict "infeasible
order", or the TM limit ``max_tms`` reached) ends cleanly with ``finished = False``, its reason
and its ``verdict``. Terminals without a receptacle are not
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
from typing import Any

import numpy as np

from dlonid.config import DlonConfig, InstallConfig, ProblemConfig, SimConfig
from dlonid.control import planners
from dlonid.control.constraints import (
    Clearance,
    d_beta,
    free_mask,
    terminal_clearance,
    workspace_excess,
)
from dlonid.control.mpc import TmMpc
from dlonid.control.recording import Event, InstallRun, Recorder
from dlonid.control.release import ReleaseGate
from dlonid.control.sensing import PoseTracker
from dlonid.control.stall import StallDetector
from dlonid.errors import ConfigError, SimulationError
from dlonid.interrupts import raise_if_interrupted
from dlonid.models import registry
from dlonid.models.base import OutputModel
from dlonid.models.estimators import make_state_filter
from dlonid.sim.model import cable_lengths, sim_model
from dlonid.sim.scene import problem_scene
from dlonid.sim.simulator import DlonSim

PHASE_IDLE, PHASE_CONTROL = 0, 1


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
        cable = cable_lengths(self.model)  # (n_t, n_t) m: the MPC's and the planner's bound
        # the MPC predicts with this model: its B_casadi(y, p), p read at every step
        self.mpc = TmMpc(self.geom, self.dyn, self.dt, cfg.mpc,
                         cable=cable, anchors=self.goals, **mpc_overrides)
        self.sim = DlonSim(self.model, sim_cfg, self.scene)
        self.planner = planners.get(cfg.planner).build(cfg.stall)
        self.planner.reset(self.geom, self.candidates, goals=self.goals,
                           reach=cfg.mpc.reach_fraction * cable)
        st = cfg.stall
        self.stall = StallDetector(max(1, round(st.window_s * cfg.control_rate_hz)), self.dt,
                                   st.ratio, st.min_command_m)
        self.rng = np.random.default_rng(seed)
        # latency and dropout (off: the measurement is the controller's pose estimate)
        self.tracker = PoseTracker(cfg.sensing, self.n_t, self.dt, seed,
                                   make_state_filter(cfg, self.n_t))
        self.gate = ReleaseGate(cfg.release, cfg.settle_tol,
                                round(cfg.release_max_s * cfg.control_rate_hz), self.dt,
                                cfg.release_tau_s, cfg.mpc.clearance_margin)
        self.y_meas = np.zeros((self.n_t, 3))  # the latest capture, recorded
        self.progress = progress
        self.next_report = 1.0
        self.rec = Recorder(self.n_t)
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
        finished, reason, verdict = False, "", ""
        with self.sim:
            self.sim.reset(base_pose=np.array(self.problem.initial_pose))
            try:
                y = self.observe()
                self.k = self.record(None, -1, PHASE_IDLE)
                while True:
                    if all(t in self.mated for t in self.candidates):
                        finished, reason = True, "installed"
                        verdict = reason
                        break
                    self.between_k.append(self.k)
                    # c(y) of the sample just recorded (nothing held, the same mated set)
                    self.between_c.append(self.rec.rows["c"][self.k])
                    choice = self.planner.choose(y, self.mated)
                    for t, why in choice.skipped:
                        self.event("skip", t, why)
                    if choice.terminal is None:
                        reason = choice.verdict
                        verdict = reason.split(":", 1)[0]
                        self.event("stop", detail=reason)
                        break
                    if self.n_tms >= self.cfg.max_tms:
                        reason = f"TM limit ({self.cfg.max_tms}) reached"
                        verdict = "TM limit"
                        self.event("stop", detail=reason)
                        break
                    self.event("select", choice.terminal)
                    y0, mated0 = y, sorted(self.mated)
                    y, outcome = self.terminal_manipulation(choice.terminal, y, choice.via)
                    self.planner.tm_ended(choice.terminal, y0, mated0, outcome, y_end=y)
                    y = self.settle(y)
            except SimulationError as exc:  # a failed simulation ends this run, not the study
                reason = f"simulation failed: {exc}"
                verdict = "simulation failed"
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
            wall_s=time.perf_counter() - wall0, planner=self.cfg.planner, verdict=verdict)

    def terminal_manipulation(self, t_h: int, y: np.ndarray,
                              via: tuple[float, float, float] | None = None
                              ) -> tuple[np.ndarray, str]:
        """Grasp t_h, control it to its goal (mate), for N_bar steps (give up) or, with a
        planner that stops on a stall, until it stalls; release. With a ``via`` pose the MPC
        steers to it first and, within ``install.stall.via_tol_m`` of it, on to the goal (one
        TM, one N_bar). Returns the last measured poses and how the TM ended (mate, give_up,
        stall)."""
        cfg, rec, sim = self.cfg, self.rec, self.sim
        tm, goal = self.n_tms, self.goals[t_h]
        self.n_tms += 1
        sim.grasp(t_h)
        self.event("grasp", t_h)
        self.dyn.reset(held=t_h, mated=sorted(self.mated))  # alpha_0 = 1, empty LS buffers
        via_goal = None if via is None else np.asarray(via, float)
        if via_goal is not None:
            self.event("via", t_h, "intermediate goal ({:.3f}, {:.3f}, {:.3f})".format(
                *via_goal))
        self.mpc.start(goal if via_goal is None else via_goal)
        self.gate.start()
        self.stall.reset(y[t_h])
        outcome, check, stalled = "give_up", None, False
        u_prev = np.zeros(3)
        for step in range(cfg.N_bar + 1):
            sample = self.tracker.sample_
            if step > 0:
                if sample is not None:  # None: a marker was missing (no difference)
                    # ydot_{k-1} from measured outputs only, paired with the input applied
                    # then; a model that does not learn online ignores the sample.
                    self.dyn.update(*sample)
                # a missing held pose is the tracker's prediction; the window's ends decide
                check = self.stall.update(u_prev, y[t_h])
            if via_goal is not None and self.past_via(t_h, y, via_goal, goal):
                via_goal, check = None, None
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
                outcome = "mate"
                break
            if check is not None and not stalled:  # logged once per TM
                stalled = True
                stop = self.planner.stop_on_stall
                self.event("stall", t_h, check.describe() + (
                    f" over {cfg.stall.window_s:g} s; TM ended" if stop else
                    f" over {cfg.stall.window_s:g} s; the TM goes on (planner {cfg.planner})"))
                if stop:
                    outcome = "stall"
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
            u_prev = st.u
            y = self.observe(st.u, self.dyn)
            self.k = self.record(t_h, tm, PHASE_CONTROL)
        sim.release()
        self.event("release", t_h)
        return y, outcome

    def past_via(self, t_h: int, y: np.ndarray, via: np.ndarray, goal: np.ndarray) -> bool:
        """Whether the held terminal is within ``install.stall.via_tol_m`` of its via pose; if
        so the TM turns to the goal: a new MPC problem (the model keeps what it learnt) and a
        new stall window."""
        if np.hypot(*(y[t_h, :2] - via[:2])) >= self.cfg.stall.via_tol_m:
            return False
        self.event("via_reached", t_h)
        self.mpc.start(goal)
        self.stall.reset(y[t_h])
        return True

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


__all__ = ["Event", "InstallRun", "install_dlon", "make_model"]
