"""TM-MPC: the constrained adaptive MPC of one terminal manipulation (paper eq. TM-MPC,
docs/methods.md#the-tm-mpc).

One stage-structured formulation, four backends. Over a horizon of N steps of dt = 1/F_c:

    min  sum_{j<N} d_beta(rho_h,j, rho_h,g) + u_j' Q u_j + du_j' Q_delta du_j
         + p d_beta(rho_h,N, rho_h,g) + sum_{j>=1} (l1 * 1's_j + l2 * |s_j|^2)
    s.t. y_{j+1} = y_j + dt B_hat(y_j) u_j,      B_hat = alpha B_rb(y_j) + (1 - alpha) B_ls
         (r^2 - |p_t,j - p_o|^2) / r^2 <= s_{t,j}   every active terminal t, circle o, j >= 1
         workspace rows of p_t,j / L       <= s_{t,j}
         s >= 0,  u_j in U (hard)

- B(y) is evaluated symbolically at each predicted y_j (it depends on y); the model's
  parameters (alpha and B_ls for the composite) are NLP parameters, fixed over the horizon at
  their values of the current step (no data arrive within a prediction). The held
  terminal's rows are the identity (rho_dot_h = u, physics).
- The state is x_j = [y_j of the active (un-mated) terminals, u_{j-1}]: carrying the previous
  input makes du_j = u_j - u_{j-1} a stage-local term, so the Hessian is block diagonal per
  stage, as fatrop's Riccati recursion needs. Mated terminals are static and are left out.
- Soft state constraints (one slack per terminal and stage, an exact L1 penalty plus a small
  quadratic; stage 0 is the measurement and is unconstrained): the start may already violate a
  constraint, and a hard-constrained QP deadlocks there. Each clearance row is the smooth form
  r^2 - |.|^2 <= 0 divided by r^2 (dimensionless), with r tightened by ``clearance_margin``
  and, for the free terminals, by a back-off b_{t,j} >= 0 for the model's measured prediction
  error (``backoff``, :mod:`dlonid.control.backoff`; ``none``, the paper's, by default).

The dynamics come from the model the MPC is given (its ``B_casadi(y, p)``:
:mod:`dlonid.control.formulation`); the formula above is the composite's. The solvers are a
small registry, :mod:`dlonid.control.backends` (``rti``, ``rti_hpipm``, ``fatrop``,
``ipopt``).
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from dlonid.config import MpcConfig
from dlonid.control.backends import get_backend
from dlonid.control.backoff import Backoff, make_backoff
from dlonid.control.constraints import Clearance
from dlonid.control.formulation import formulate
from dlonid.control.slots import assign, left_out_binds
from dlonid.interrupts import deferred, is_interrupt, raise_if_interrupted
from dlonid.models.base import OutputModel

_RTI_OK = ("Maximum_Iterations_Exceeded", "Solve_Succeeded",
           "Search_Direction_Becomes_Too_Small")
# sqpmethod does not report its QP's status (a QP stopped early still returns
# "Maximum_Iterations_Exceeded"), so an RTI solution is also checked: after a Newton step the
# shooting gaps and the initial-state rows close up to the linearisation error (about 1 mm from
# a cold start, far less warm); a failed QP leaves centimetres, m or rad.
_GAP_TOL = 1e-2


@dataclass
class MpcStep:
    """One solve of the TM-MPC.

    Attributes
    ----------
    u : (3,) the input to apply (the first of the plan; the fallback on failure).
    ok : the solver succeeded and its solution was used.
    status : solver's return status (or the exception text).
    solve_s : wall time of the solver call(s), s.
    plan : (N, 3) planned inputs of the solution used (None after a failure).
    Y : (N + 1, n_active, 3) predicted poses of the active terminals (None after a failure).
    fallback : "" when the solution was used; "shifted" or "zero" after a failure.
    iterations : solver iterations.
    solve_cpu_s : CPU time of this thread in the solver call(s), s (unlike ``solve_s``, not
        inflated when other processes take the core; for benchmarks on a shared machine).
    backoff : (N, n_active) the clearance back-off of this solve, m (None: no back-off).
    """

    u: np.ndarray
    ok: bool
    status: str
    solve_s: float
    plan: np.ndarray | None = None
    Y: np.ndarray | None = None
    fallback: str = ""
    iterations: int = 0
    solve_cpu_s: float = 0.0
    backoff: np.ndarray | None = None


class TmMpcProblem:
    """The TM-MPC of one (held, mated) structure of a model, with its solver.

    Parameters
    ----------
    geom : circles and workspace.
    model : the output model, in the roles of this manipulation (``model.held``,
        ``model.mated``); its ``B_casadi(y, p)`` gives the dynamics.
    dt : control period, s.
    cfg : horizon, weights, box U, soft-constraint and solver settings.
    backend : a name of :data:`~dlonid.control.backends.BACKENDS`; overrides ``cfg.backend``.
    qp_options, nlp_options : extra options for the QP solver (rti) or the NLP solver.
    reach : [(x, y, R)] the held terminal must stay within R of each point (the mated
        terminals, whose cable to the held one cannot stretch): soft rows like the others.
    """

    def __init__(self, geom: Clearance, model: OutputModel, dt: float, cfg: MpcConfig,
                 backend: str | None = None, qp_options: dict | None = None,
                 nlp_options: dict | None = None,
                 reach: Iterable[tuple[float, float, float]] = ()) -> None:
        self.geom = geom
        self.n_terminals = model.n_terminals
        self.held = model.held
        self.mated = frozenset(model.mated)
        self.dt = float(dt)
        self.cfg = cfg
        self.backend = get_backend(backend or cfg.backend)
        self.reach = [tuple(float(v) for v in r) for r in reach]
        self.form = formulate(geom, model, self.dt, cfg, self.reach,  # type: ignore[arg-type]
                              terminal_slack_state=self.backend.terminal_slack_state,
                              circle_slots=cfg.circle_slots, backoff=cfg.backoff != "none")
        f = self.form
        self.active, self.n_active, self.ny, self.nx = f.active, len(f.active), f.ny, f.nx
        self.n_ineq, self.n_p, self.layout = f.n_ineq, f.n_p - f.n_slot_p, f.layout
        self.n_w, self.n_g = f.layout.n_w, int(f.g.numel())
        self._bounds, self._eq = self._casadi_bounds(), f.lbg == f.ubg
        self.solver = self.backend.build(f, cfg, dict(qp_options or {}), dict(nlp_options or {}))
        self.last_cpu_s = 0.0  # thread CPU time of the last solve, s
        # With circle slots, the problem with every row, for the solves where a row left out
        # binds (dlonid/control/slots.py); built now, while the model has these roles.
        self.full_solves_ = 0
        self._full = None if not any(f.slots) else TmMpcProblem(
            geom, model, dt, cfg.model_copy(update={"circle_slots": 0}), backend, qp_options,
            nlp_options, self.reach)  # type: ignore[arg-type]

    def _casadi_bounds(self) -> dict:
        import casadi as ca

        f = self.form
        return dict(lbx=ca.DM(f.lbx), ubx=ca.DM(f.ubx), lbg=ca.DM(f.lbg), ubg=ca.DM(f.ubg))

    # ------------------------------------------------------------------ numeric interface
    def params(self, y: np.ndarray, u_prev: np.ndarray, goal: np.ndarray,
               model_p: np.ndarray, backoff: np.ndarray | None = None) -> np.ndarray:
        """Pack the parameter vector: y (n_t, 3) measured poses (active and mated), u_prev
        (3,), goal (3,) of the held terminal, the model's parameter vector (n_params,) and,
        when the formulation has the block, the back-off b (N, n_active), m (None: zero)."""
        y = np.asarray(y, float)
        model_p = np.asarray(model_p, float).ravel()
        if model_p.size != self.form.n_model_p:
            raise ValueError(f"the model has {self.form.n_model_p} parameters, got "
                             f"{model_p.size}")
        n_bo = self.form.n_backoff_p
        bo = np.zeros(n_bo) if backoff is None or not n_bo else \
            np.asarray(backoff, float).ravel()
        if bo.size != n_bo:
            raise ValueError(f"the back-off block has {n_bo} values, got {bo.size}")
        return np.concatenate([y[self.active].ravel(), np.asarray(u_prev, float),
                               np.asarray(goal, float), y[self.form.mated].ravel(), model_p,
                               bo])

    def cold_guess(self, y: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """Every predicted state at the measurement, zero inputs and slacks."""
        w = np.zeros(self.n_w)
        x0 = np.concatenate([np.asarray(y, float)[self.active].ravel(), u_prev])
        w[self.layout.iX] = x0
        return w

    def shift(self, w: np.ndarray, y: np.ndarray, u_prev: np.ndarray) -> np.ndarray:
        """The previous solution shifted by one stage, the last stage repeated, and the first
        state replaced by the new measurement."""
        L = self.layout
        out = w.copy()
        out[L.iX[:-1]] = w[L.iX[1:]]
        out[L.iU[:-1]] = w[L.iU[1:]]
        out[L.iS[:-1]] = w[L.iS[1:]]
        if L.iSig.size:  # sigma = s_N (rti_hpipm's layout)
            out[L.iSig] = out[L.iS[-1]]
        out[L.iX[0]] = np.concatenate([np.asarray(y, float)[self.active].ravel(), u_prev])
        return out

    def solve(self, p: np.ndarray, w0: np.ndarray, iterations: int = 1
              ) -> tuple[np.ndarray | None, bool, str, float, int]:
        """Solve from guess ``w0``. Returns (w or None, ok, status, wall time s, iterations).

        For a real-time backend (rti, rti_hpipm), ``iterations`` SQP iterations are run (one
        per call of the one-iteration solver, full steps). A solver's exception, non-finite
        solution or unsuccessful status is a failure (ok False); a failed solver's iterate is
        still returned for diagnostics.

        An interrupt is never a failure: a SIGINT / SIGTERM during a solve is held until the
        solver returns (:func:`~dlonid.interrupts.deferred`) and then raised, and an exception
        that carries a KeyboardInterrupt (Python's own handler ran inside CasADi) is raised as
        one."""
        t0, c0 = time.perf_counter(), time.thread_time()
        self.last_cpu_s = 0.0
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(w0))):
            # a NaN measurement or model parameter never reaches a solver (fatrop can hang)
            return None, False, "non-finite measurement or parameter", 0.0, 0
        w, status, iters, ok = w0, "", 0, True
        try:
            with deferred():  # casadi calls (the solve, its stats) end before a signal counts
                rt = self.backend.real_time
                for _ in range(iterations if rt else 1):
                    sol, used = self._call(p, w, rt)
                    st = used.solver.stats()
                    w = np.asarray(sol["x"], float).ravel()
                    status = str(st.get("return_status", ""))
                    iters += int(st.get("iter_count", 0) or 0)
                    ok = (status in _RTI_OK) if rt else bool(st.get("success"))
                    if not ok:
                        break
            if ok and rt:
                gap = float(np.abs(np.asarray(sol["g"], float).ravel()[used._eq]).max())
                if not gap <= _GAP_TOL:
                    ok, status = False, f"{status}; QP step rejected (gap {gap:.2g})"
        except (RuntimeError, SystemError) as exc:
            if is_interrupt(exc):
                raise_if_interrupted()  # SIGTERM stays Terminated
                raise KeyboardInterrupt from exc
            if isinstance(exc, SystemError):
                raise  # a broken call, not the solver's failure
            # casadi raises on a failed QP inside sqpmethod
            return None, False, f"exception: {str(exc).splitlines()[0][:200]}", \
                time.perf_counter() - t0, iters
        dt, self.last_cpu_s = time.perf_counter() - t0, time.thread_time() - c0
        if ok and not np.all(np.isfinite(w)):
            ok, status = False, f"{status} (non-finite solution)"
        return w, ok, status, dt, iters

    def _call(self, p: np.ndarray, w: np.ndarray, rt: bool) -> tuple[dict, TmMpcProblem]:
        """One solver call from ``w``; with circle slots, filled from ``w``'s path, and the
        full problem's instead when a row left out binds. Returns (solution, problem used)."""
        if self._full is None:
            return self.solver(x0=w, p=p, **self._bounds), self
        P0 = self.states(w)[1:, :, :2]
        sp, left = assign(self.geom, self.form.candidates, self.form.slots, P0)
        sol = self.solver(x0=w, p=np.concatenate([p, sp]), **self._bounds)
        w1 = np.asarray(sol["x"], float).ravel()
        if np.all(np.isfinite(w1)) and not left_out_binds(
                left, P0, self.states(w1)[1:, :, :2], w1[self.layout.iS], linearised=rt):
            return sol, self
        self.full_solves_ += 1
        return self._full.solver(x0=w, p=p, **self._full._bounds), self._full

    def inputs(self, w: np.ndarray) -> np.ndarray:
        """(N, 3) planned inputs of a solution, clipped to U (the QP meets bounds to its own
        tolerance only)."""
        return np.clip(w[self.layout.iU], self.cfg.u_low, self.cfg.u_high)

    def states(self, w: np.ndarray) -> np.ndarray:
        """(N + 1, n_active, 3) predicted poses of the active terminals."""
        return w[self.layout.iX][:, :self.ny].reshape(-1, self.n_active, 3)


@dataclass
class TmMpc:
    """The TM-MPC controller: problems cached per (held, mated), warm starts, and the failure
    handling of docs/methods.md#the-tm-mpc.

    After a failure the failed iterate is never applied: the shifted previous plan is used for
    up to ``cfg.fallback_steps`` consecutive failures, then zero velocity; the next solve is
    cold-started. Failures are counted in ``failures_``.

    Parameters
    ----------
    geom, model, dt, cfg, backend : as for :class:`TmMpcProblem`. The model is the one the
        install loop updates: at :meth:`start` its roles choose the problem, at every
        :meth:`control` its :meth:`~dlonid.models.base.OutputModel.param_vector` is read.
    qp_options, nlp_options : passed to every problem built.
    cable : (n_t, n_t) cable length between terminals (:func:`~dlonid.sim.model.
        cable_lengths`); with ``anchors`` it adds the reach rows of ``cfg.reach_fraction``.
    anchors : where each terminal sits once mated (its goal), {t: (x, y, theta)}.

    With a back-off rule (``cfg.backoff`` not ``none``) every :meth:`control` first feeds the
    rule the residual of the model's one-step prediction of the free terminals (from the
    previous call's poses and the input it returned, with the model as it was then) and
    tightens their clearance rows by the rule's margins (:mod:`dlonid.control.backoff`).
    """

    geom: Clearance
    model: OutputModel
    dt: float
    cfg: MpcConfig
    backend: str | None = None
    qp_options: dict = field(default_factory=dict)
    nlp_options: dict = field(default_factory=dict)
    cable: np.ndarray | None = None
    anchors: dict = field(default_factory=dict)
    failures_: int = 0
    _problems: dict = field(default_factory=dict, repr=False)
    _problem: TmMpcProblem | None = field(default=None, repr=False)
    _backoff: Backoff | None = field(default=None, repr=False)

    @property
    def n_terminals(self) -> int:
        return self.model.n_terminals

    def problem(self) -> TmMpcProblem:
        """The (cached) problem of the model's current roles (held, mated)."""
        held, mated = self.model.held, frozenset(self.model.mated)
        key = (held, mated)
        if key not in self._problems:
            reach = []
            if self.cable is not None:
                reach = [(self.anchors[m][0], self.anchors[m][1],
                          self.cfg.reach_fraction * self.cable[held, m]) for m in sorted(mated)]
            self._problems[key] = TmMpcProblem(
                self.geom, self.model, self.dt, self.cfg, self.backend, dict(self.qp_options),
                dict(self.nlp_options), reach)
        return self._problems[key]

    def start(self, goal: np.ndarray) -> None:
        """Begin a TM with the model's current roles (``reset`` it first): choose the
        problem, forget the previous plan (cold start)."""
        self._problem = self.problem()
        self.goal = np.asarray(goal, float)
        self._w: np.ndarray | None = None
        self._plan: np.ndarray | None = None
        self._since_ok = 0
        self.u_prev = np.zeros(3)
        c = self.cfg
        pb = self._problem
        self._backoff = make_backoff(c.backoff, c.N, c.backoff_window, c.backoff_max_m,
                                     c.backoff_floor_m, c.backoff_coast_s, self.dt,
                                     self.geom.centres, self.geom.r_to)
        self._backoff.start(pb.active, [t for t in pb.active if t != pb.held], pb.held)
        self._y_last: np.ndarray | None = None
        self._y_pred: np.ndarray | None = None

    def _margins(self, y: np.ndarray) -> np.ndarray | None:
        """The back-off of this solve (N, n_active), m, after feeding the rule this period's
        residual; None without a rule."""
        bo, pb = self._backoff, self._problem
        if bo is None or not bo.active or pb is None:
            return None
        bo.observe(y, self._y_last, self._y_pred)
        disp = None
        if self._w is not None:  # the held terminal's planned displacement, previous solve
            X = pb.states(self._w)[:, pb.active.index(pb.held), :2]
            disp = np.hypot(*(X[1:] - X[0]).T)
        return bo.margins(disp)

    def _predict(self, y: np.ndarray, u: np.ndarray) -> None:
        """Keep the model's one-step prediction of y under u for the next residual."""
        if self._backoff is None or not self._backoff.active:
            return
        y = np.asarray(y, float)
        self._y_last = y.copy()
        self._y_pred = self.model.step(y.ravel(), u, self.dt).reshape(y.shape)

    def control(self, y: np.ndarray, model_p: np.ndarray | None = None) -> MpcStep:
        """One control step: the input for measured poses y (n_t, 3), with the model's
        current parameter vector (or ``model_p``, (n_params,), instead)."""
        pb = self._problem
        if pb is None:
            raise RuntimeError("call start() before control()")
        if (pb.held, pb.mated) != (self.model.held, frozenset(self.model.mated)):
            raise RuntimeError("the model's roles changed since start(); call start() again")
        bo = self._margins(y)
        p = pb.params(y, self.u_prev, self.goal,
                      self.model.param_vector() if model_p is None else model_p, bo)
        if not np.all(np.isfinite(p)):
            # Never hand a solver non-finite data: fatrop was measured to loop on a NaN
            # parameter. It is a failed step like any other (fallback, counted, cold start).
            w, ok, status, dt, n_it = None, False, "non-finite parameters", 0.0, 0
        else:
            cold = self._w is None
            w0 = (pb.cold_guess(y, self.u_prev) if self._w is None
                  else pb.shift(self._w, y, self.u_prev))
            iters = self.cfg.rti_cold_iters if cold else 1
            w, ok, status, dt, n_it = pb.solve(p, w0, iters)
        if ok and w is not None:  # (a successful solve always returns its w)
            plan = pb.inputs(w)
            self._w, self._plan, self._since_ok = w, plan, 0
            step = MpcStep(plan[0].copy(), True, status, dt, plan, pb.states(w),
                           iterations=n_it, solve_cpu_s=pb.last_cpu_s, backoff=bo)
        else:
            self.failures_ += 1
            self._since_ok += 1
            self._w = None  # cold-start the next solve
            k = self._since_ok
            if self._plan is not None and k <= self.cfg.fallback_steps and k < len(self._plan):
                u, kind = self._plan[k].copy(), "shifted"
            else:
                u, kind = np.zeros(3), "zero"
            step = MpcStep(u, False, status, dt, fallback=kind, iterations=n_it,
                           solve_cpu_s=pb.last_cpu_s, backoff=bo)
        self.u_prev = step.u
        self._predict(y, step.u)
        return step
