"""TM-MPC: the constrained adaptive MPC of one terminal manipulation (paper eq. TM-MPC,
docs/methods.md#the-tm-mpc).

One stage-structured formulation, three backends. Over a horizon of N steps of dt = 1/F_c:

    min  sum_{j<N} d_beta(rho_h,j, rho_h,g) + u_j' Q u_j + du_j' Q_delta du_j
         + p d_beta(rho_h,N, rho_h,g) + sum_{j>=1} (l1 * 1's_j + l2 * |s_j|^2)
    s.t. y_{j+1} = y_j + dt B_hat(y_j) u_j,      B_hat = alpha B_rb(y_j) + (1 - alpha) B_ls
         (r^2 - |p_t,j - p_o|^2) / r^2 <= s_{t,j}   every active terminal t, circle o, j >= 1
         workspace rows of p_t,j / L       <= s_{t,j}
         s >= 0,  u_j in U (hard)

- B_rb is evaluated symbolically at each predicted y_j (it depends on y); alpha and B_ls are
  parameters, fixed over the horizon at their values of the current step (no data arrive within
  a prediction). The held terminal's rows are the identity (rho_dot_h = u, physics).
- The state is x_j = [y_j of the active (un-mated) terminals, u_{j-1}]: carrying the previous
  input makes du_j = u_j - u_{j-1} a stage-local term, so the Hessian is block diagonal per
  stage, as fatrop's Riccati recursion needs. Mated terminals are static and are left out.
- Soft state constraints (one slack per terminal and stage, an exact L1 penalty plus a small
  quadratic; stage 0 is the measurement and is unconstrained): the start may already violate a
  constraint, and a hard-constrained QP deadlocks there. Each clearance row is the smooth form
  r^2 - |.|^2 <= 0 divided by r^2 (dimensionless), with r tightened by ``clearance_margin``.

Backends (``MpcConfig.backend``):

- ``rti``: ``sqpmethod`` with a Gauss-Newton Hessian (2 J'J of the least-squares residuals,
  given as ``hess_lag``) and ``qpsol`` (piqp by default), one SQP iteration per control step
  from the shifted previous solution: the real-time iteration. A cold start does
  ``rti_cold_iters`` iterations.
- ``fatrop``: the same NLP solved to convergence by fatrop with the stage structure given
  explicitly (N, nx, nu, ng), ``mu_init`` 1e-4; the reference.
- ``ipopt``: the same NLP with IPOPT (exact Hessian), warm-started from the shifted previous
  primal solution: the do-mpc-style baseline of the benchmark.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from dlonid.config import MpcConfig
from dlonid.control.constraints import Clearance
from dlonid.interrupts import deferred, is_interrupt, raise_if_interrupted
from dlonid.models.composite import composite_B
from dlonid.models.rigid import B_rb_casadi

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
    """

    u: np.ndarray
    ok: bool
    status: str
    solve_s: float
    plan: np.ndarray | None = None
    Y: np.ndarray | None = None
    fallback: str = ""
    iterations: int = 0


@dataclass
class _Layout:
    """Where each stage's blocks sit in the decision vector w."""

    iX: np.ndarray  # (N+1, nx)
    iU: np.ndarray  # (N, 3)
    iS: np.ndarray  # (N, n_a): slacks of stages 1..N
    n_w: int


class TmMpcProblem:
    """The TM-MPC of one (held, mated) structure, with its solver.

    Parameters
    ----------
    geom : circles and workspace.
    n_terminals : terminals of the DLON.
    held : the held terminal.
    mated : the mated terminals (static; left out of the state).
    dt : control period, s.
    cfg : horizon, weights, box U, soft-constraint and solver settings.
    form : ``"convex"`` (paper) or ``"residual"`` composite (see :mod:`dlonid.models.composite`).
    backend : overrides ``cfg.backend``.
    qp_options, nlp_options : extra options for the QP solver (rti) or the NLP solver.
    reach : [(x, y, R)] the held terminal must stay within R of each point (the mated
        terminals, whose cable to the held one cannot stretch): soft rows like the others.
    """

    def __init__(self, geom: Clearance, n_terminals: int, held: int, mated: Iterable[int],
                 dt: float, cfg: MpcConfig, form: str = "convex", backend: str | None = None,
                 qp_options: dict | None = None, nlp_options: dict | None = None,
                 reach: Iterable[tuple[float, float, float]] = ()) -> None:
        self.geom = geom
        self.n_terminals = int(n_terminals)
        self.held = int(held)
        self.mated = frozenset(int(t) for t in mated)
        self.dt = float(dt)
        self.cfg = cfg
        self.form = form
        self.backend = backend or cfg.backend
        self.active = [t for t in range(self.n_terminals) if t not in self.mated]
        self.reach = [tuple(float(v) for v in r) for r in reach]
        self._build(qp_options or {}, nlp_options or {})

    # ------------------------------------------------------------------ formulation
    def _circles(self, t: int) -> list[tuple[int, float]]:
        """(circle, tightened radius) rows of terminal t."""
        g, m = self.geom, self.cfg.clearance_margin
        rows = []
        for o in range(g.n_circles):
            if t == self.held and g.owner[o] == t:
                if self.cfg.own_receptacle == "collision":
                    rows.append((o, float(g.r_o[o] + g.r_t + m)))
                continue
            rows.append((o, float(g.r_to[o] + m)))
        return rows

    def _build(self, qp_options: dict, nlp_options: dict) -> None:
        import casadi as ca

        cfg, N, nt = self.cfg, self.cfg.N, self.n_terminals
        na = len(self.active)
        ny, nx = 3 * na, 3 * na + 3
        hi = self.active.index(self.held)
        self.n_active, self.ny, self.nx = na, ny, nx
        rows_y = [3 * t + k for t in self.active for k in range(3)]

        n_p = ny + 7 + 3 * ny
        P = ca.SX.sym("p", n_p)
        y0, u_prev, goal, alpha = P[:ny], P[ny:ny + 3], P[ny + 3:ny + 6], P[ny + 6]
        B_ls = ca.reshape(P[ny + 7:], ny, 3)  # column-major, as packed by _params
        self.n_p = n_p

        def dyn(x, u):
            y = x[:ny]
            y_full = ca.SX(3 * nt, 1)  # mated entries stay zero: their rows are zero anyway
            for i, t in enumerate(self.active):
                y_full[3 * t:3 * t + 3] = y[3 * i:3 * i + 3]
            B = composite_B(B_rb_casadi(y_full, self.held, self.mated, nt)[rows_y, :], B_ls,
                            alpha, self.form)
            B[3 * hi:3 * hi + 3, :] = ca.SX.eye(3)  # rho_dot_h = u exactly
            return ca.vertcat(y + self.dt * ca.mtimes(B, u), u)

        sb = math.sqrt(cfg.beta)

        def pose_res(x):
            r = x[3 * hi:3 * hi + 3]
            return ca.vertcat(r[0] - goal[0], r[1] - goal[1],
                              sb * (ca.cos(r[2]) - ca.cos(goal[2])),
                              sb * (ca.sin(r[2]) - ca.sin(goal[2])))

        g_ = self.geom
        w_ = g_.workspace
        m, L = cfg.clearance_margin, cfg.workspace_scale
        circ = [self._circles(t) for t in self.active]
        self.n_ineq = sum(len(c) + 4 for c in circ) + len(self.reach)

        def path(x, s):
            rows = []
            for i in range(na):
                px, py = x[3 * i], x[3 * i + 1]
                for o, r in circ[i]:
                    cx, cy = g_.centres[o]
                    rows.append((r * r - (px - cx) ** 2 - (py - cy) ** 2) / (r * r) - s[i])
                rows += [(w_.x_min + m - px) / L - s[i], (px - w_.x_max + m) / L - s[i],
                         (w_.y_min + m - py) / L - s[i], (py - w_.y_max + m) / L - s[i]]
                if i == hi:
                    for rx, ry, r in self.reach:
                        rows.append(((px - rx) ** 2 + (py - ry) ** 2 - r * r) / (r * r) - s[i])
            return ca.vertcat(*rows)

        sQ = ca.DM(np.sqrt(cfg.Q))
        sQd = ca.DM(np.sqrt(cfg.Q_delta))
        X = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
        U = [ca.SX.sym(f"u{k}", 3) for k in range(N)]
        S = [ca.SX.sym(f"s{k + 1}", na) for k in range(N)]  # S[k]: slack of stage k + 1

        w, g, res = [], [], []
        lbg, ubg = [], []
        for k in range(N + 1):
            w.append(X[k])
            if k < N:
                w.append(U[k])
            if k >= 1:
                w.append(S[k - 1])
            if k < N:
                g.append(X[k + 1] - dyn(X[k], U[k]))  # fatrop: x_{k+1} - F(x_k, u_k)
                lbg += [0.0] * nx
                ubg += [0.0] * nx
                res += [pose_res(X[k]), sQ * U[k], sQd * (U[k] - X[k][ny:])]
            if k == 0:
                g.append(X[0] - ca.vertcat(y0, u_prev))
                lbg += [0.0] * nx
                ubg += [0.0] * nx
            else:
                g.append(path(X[k], S[k - 1]))
                lbg += [-math.inf] * self.n_ineq
                ubg += [0.0] * self.n_ineq
            if k >= 1 and cfg.slack_l2 > 0:
                res.append(math.sqrt(cfg.slack_l2) * S[k - 1])
        res.append(math.sqrt(cfg.p) * pose_res(X[N]))
        wv, gv, rv = ca.vertcat(*w), ca.vertcat(*g), ca.vertcat(*res)
        f = ca.sumsqr(rv) + cfg.slack_l1 * ca.sum1(ca.vertcat(*S))

        # Index layout of w.
        idx, off = {"X": [], "U": [], "S": []}, 0
        for k in range(N + 1):
            idx["X"].append(np.arange(off, off + nx))
            off += nx
            if k < N:
                idx["U"].append(np.arange(off, off + 3))
                off += 3
            if k >= 1:
                idx["S"].append(np.arange(off, off + na))
                off += na
        self.layout = _Layout(np.array(idx["X"]), np.array(idx["U"]).reshape(N, 3),
                              np.array(idx["S"]).reshape(N, na), off)

        lbx, ubx = np.full(off, -np.inf), np.full(off, np.inf)
        lbx[self.layout.iU] = cfg.u_low
        ubx[self.layout.iU] = cfg.u_high
        lbx[self.layout.iS] = 0.0
        self._bounds = dict(lbx=ca.DM(lbx), ubx=ca.DM(ubx), lbg=ca.DM(lbg), ubg=ca.DM(ubg))
        self._eq = np.array(lbg) == np.array(ubg)
        nlp = {"x": wv, "p": P, "f": f, "g": gv}
        self.n_w, self.n_g = off, int(gv.numel())

        common = {"print_time": False, "error_on_fail": False}
        # The stage structure, for fatrop's Riccati recursion.
        structure = {"N": N, "nx": [nx] * (N + 1), "nu": [3] + [3 + na] * (N - 1) + [na],
                     "ng": [nx] + [self.n_ineq] * N}
        if self.backend == "rti":
            J = ca.jacobian(rv, wv)
            lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", gv.numel())
            H = 2 * ca.mtimes(J.T, J)  # Gauss-Newton: no constraint curvature
            hess = ca.Function("nlp_hess_l", [wv, P, lam_f, lam_g], [lam_f * H])
            opts = {**common, "qpsol": cfg.qpsol, "hess_lag": hess, "max_iter": 1,
                    "max_iter_ls": 0, "print_header": False, "print_iteration": False,
                    "print_status": False, "calc_lam_p": False,
                    "qpsol_options": {"error_on_fail": False, **qp_options}, **nlp_options}
            self.solver = ca.nlpsol("tm_mpc_rti", "sqpmethod", nlp, opts)
        elif self.backend == "fatrop":
            fopts = {"mu_init": cfg.mu_init, "tol": cfg.tol, "max_iter": cfg.max_iter,
                     "print_level": 0}
            fopts.update(nlp_options.pop("fatrop", {}))
            opts = {**common, "structure_detection": "manual", **structure, "expand": True,
                    "fatrop": fopts, **nlp_options}
            self.solver = ca.nlpsol("tm_mpc_fatrop", "fatrop", nlp, opts)
        elif self.backend == "ipopt":
            iopts = {"print_level": 0, "tol": cfg.tol, "max_iter": cfg.max_iter,
                     "sb": "yes"}
            iopts.update(nlp_options.pop("ipopt", {}))
            opts = {**common, "ipopt": iopts, **nlp_options}
            self.solver = ca.nlpsol("tm_mpc_ipopt", "ipopt", nlp, opts)
        else:
            raise ValueError(f"unknown MPC backend {self.backend!r}")

    # ------------------------------------------------------------------ numeric interface
    def params(self, y: np.ndarray, u_prev: np.ndarray, goal: np.ndarray, alpha: float,
               B_ls: np.ndarray) -> np.ndarray:
        """Pack the parameter vector: y (n_t, 3) measured poses, u_prev (3,), goal (3,) of the
        held terminal, alpha, B_ls (3 n_t, 3) (its active rows are used)."""
        y = np.asarray(y, float)
        rows = [3 * t + k for t in self.active for k in range(3)]
        y_a = y[self.active].ravel()
        B = np.asarray(B_ls, float)[rows]
        return np.concatenate([y_a, np.asarray(u_prev, float), np.asarray(goal, float),
                               [float(alpha)], B.ravel(order="F")])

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
        out[L.iX[0]] = np.concatenate([np.asarray(y, float)[self.active].ravel(), u_prev])
        return out

    def solve(self, p: np.ndarray, w0: np.ndarray, iterations: int = 1
              ) -> tuple[np.ndarray | None, bool, str, float, int]:
        """Solve from guess ``w0``. Returns (w or None, ok, status, wall time s, iterations).

        For rti, ``iterations`` SQP iterations are run (one per call of the one-iteration
        solver, full steps). A solver's exception, non-finite solution or unsuccessful status
        is a failure (ok False); a failed solver's iterate is still returned for diagnostics.

        An interrupt is never a failure: a SIGINT / SIGTERM during a solve is held until the
        solver returns (:func:`~dlonid.interrupts.deferred`) and then raised, and an exception
        that carries a KeyboardInterrupt (Python's own handler ran inside CasADi) is raised as
        one."""
        t0 = time.perf_counter()
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(w0))):
            # a NaN measurement or model parameter never reaches a solver (fatrop can hang)
            return None, False, "non-finite measurement or parameter", 0.0, 0
        w, status, iters, ok = w0, "", 0, True
        try:
            with deferred():  # casadi calls (the solve, its stats) end before a signal counts
                for _ in range(iterations if self.backend == "rti" else 1):
                    sol = self.solver(x0=w, p=p, **self._bounds)
                    st = self.solver.stats()
                    w = np.asarray(sol["x"], float).ravel()
                    status = str(st.get("return_status", ""))
                    iters += int(st.get("iter_count", 0) or 0)
                    ok = (status in _RTI_OK) if self.backend == "rti" else bool(st.get("success"))
                    if not ok:
                        break
            if ok and self.backend == "rti":
                gap = float(np.abs(np.asarray(sol["g"], float).ravel()[self._eq]).max())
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
        dt = time.perf_counter() - t0
        if ok and not np.all(np.isfinite(w)):
            ok, status = False, f"{status} (non-finite solution)"
        return w, ok, status, dt, iters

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
    geom, n_terminals, dt, cfg, form, backend : as for :class:`TmMpcProblem`.
    qp_options, nlp_options : passed to every problem built.
    cable : (n_t, n_t) cable length between terminals (:func:`~dlonid.control.constraints.
        cable_lengths`); with ``anchors`` it adds the reach rows of ``cfg.reach_fraction``.
    anchors : where each terminal sits once mated (its goal), {t: (x, y, theta)}.
    """

    geom: Clearance
    n_terminals: int
    dt: float
    cfg: MpcConfig
    form: str = "convex"
    backend: str | None = None
    qp_options: dict = field(default_factory=dict)
    nlp_options: dict = field(default_factory=dict)
    cable: np.ndarray | None = None
    anchors: dict = field(default_factory=dict)
    failures_: int = 0
    _problems: dict = field(default_factory=dict, repr=False)
    _problem: TmMpcProblem | None = field(default=None, repr=False)

    def problem(self, held: int, mated: Iterable[int]) -> TmMpcProblem:
        """The (cached) problem of this structure."""
        key = (int(held), frozenset(mated))
        if key not in self._problems:
            reach = []
            if self.cable is not None:
                reach = [(self.anchors[m][0], self.anchors[m][1],
                          self.cfg.reach_fraction * self.cable[held, m]) for m in sorted(key[1])]
            self._problems[key] = TmMpcProblem(
                self.geom, self.n_terminals, held, mated, self.dt, self.cfg, self.form,
                self.backend, dict(self.qp_options), dict(self.nlp_options), reach)
        return self._problems[key]

    def start(self, held: int, mated: Iterable[int], goal: np.ndarray) -> None:
        """Begin a TM: choose the problem, forget the previous plan (cold start)."""
        self._problem = self.problem(held, mated)
        self.goal = np.asarray(goal, float)
        self._w: np.ndarray | None = None
        self._plan: np.ndarray | None = None
        self._since_ok = 0
        self.u_prev = np.zeros(3)

    def control(self, y: np.ndarray, alpha: float, B_ls: np.ndarray) -> MpcStep:
        """One control step: the input for measured poses y (n_t, 3), the model's alpha and
        B_ls (3 n_t, 3)."""
        pb = self._problem
        if pb is None:
            raise RuntimeError("call start() before control()")
        p = pb.params(y, self.u_prev, self.goal, alpha, B_ls)
        if not np.all(np.isfinite(p)):
            # Never hand a solver non-finite data: fatrop was measured to loop on a NaN
            # parameter. It is a failed step like any other (fallback, counted, cold start).
            w, ok, status, dt, n_it = None, False, "non-finite parameters", 0.0, 0
        else:
            cold = self._w is None
            w0 = pb.cold_guess(y, self.u_prev) if cold else pb.shift(self._w, y, self.u_prev)
            iters = self.cfg.rti_cold_iters if cold else 1
            w, ok, status, dt, n_it = pb.solve(p, w0, iters)
        if ok:
            plan = pb.inputs(w)
            self._w, self._plan, self._since_ok = w, plan, 0
            step = MpcStep(plan[0].copy(), True, status, dt, plan, pb.states(w),
                           iterations=n_it)
        else:
            self.failures_ += 1
            self._since_ok += 1
            self._w = None  # cold-start the next solve
            k = self._since_ok
            if self._plan is not None and k <= self.cfg.fallback_steps and k < len(self._plan):
                u, kind = self._plan[k].copy(), "shifted"
            else:
                u, kind = np.zeros(3), "zero"
            step = MpcStep(u, False, status, dt, fallback=kind, iterations=n_it)
        self.u_prev = step.u
        return step
