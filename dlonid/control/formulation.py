"""The TM-MPC's formulation as CasADi symbols: dynamics from the output model, costs and
constraints of one terminal manipulation (paper eq. TM-MPC, docs/methods.md#the-tm-mpc).

:func:`formulate` knows nothing of solvers; :mod:`dlonid.control.backends` turns a
:class:`Formulation` into a solver. The dynamics are those of the model the MPC is given:
``model.B_casadi(y, p)`` with ``p`` its parameter vector (a block of the NLP's parameters), so
a new model needs no change here.

Parameter vector of the NLP (``Formulation.P``), in this order:
``[y0 (3 n_active), u_prev (3), goal (3), y_mated (3 n_mated), model p (n_params),
backoff (N n_active)]`` -- the measured poses of the active terminals, the previous input, the
held terminal's goal, the (static) poses of the mated terminals (a model whose B of a free
terminal depends on where the mated ones are, e.g. SINDy, sees them), the model's current
parameters and, with ``backoff``, the extra tightening b (m) of each active terminal's
clearance radii at stages 1..N, stage-major (:mod:`dlonid.control.backoff`; without it the
block is absent and the NLP is the paper's).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dlonid.config import MpcConfig
from dlonid.control.constraints import Clearance
from dlonid.models.base import OutputModel


@dataclass
class Layout:
    """Where each stage's blocks sit in the decision vector w."""

    iX: np.ndarray  # (N+1, nx)
    iU: np.ndarray  # (N, 3)
    iS: np.ndarray  # (N, n_a): slacks of stages 1..N
    n_w: int
    iSig: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # (n_a,) or (0,)


@dataclass
class Formulation:
    """One TM-MPC as CasADi SX expressions.

    Attributes
    ----------
    w, P : decision variables (n_w,) and parameters (n_p,).
    f, g, res : cost, constraints (n_g,), and the least-squares residuals whose squared norm
        is the smooth part of f (for a Gauss-Newton Hessian).
    lbx, ubx, lbg, ubg : bounds (numpy).
    layout : indices of x_k, u_k, s_k in w.
    structure : the stage structure (N, nx, nu, ng) of fatrop, or of HPIPM with
        ``terminal_slack_state``.
    candidates : per active terminal, its (circle, tightened radius) clearance rows
        (:func:`circles`).
    slots : per active terminal, its clearance rows with the circle as parameters (0: one
        fixed row per candidate circle); ``n_slot_p`` = 3 sum(slots) parameters at the end
        of P, (x, y, r) per slot.
    active, mated : the un-mated terminals (in the state) and the mated ones (parameters).
    ny, nx, n_ineq, n_model_p : sizes (outputs, state, path rows per stage, model parameters).
    n_backoff_p : N n_active back-off parameters after the model's (0: no back-off block).
    """

    w: Any
    P: Any
    f: Any
    g: Any
    res: Any
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    layout: Layout
    structure: dict[str, Any]
    active: list[int]
    mated: list[int]
    ny: int
    nx: int
    n_ineq: int
    n_model_p: int
    candidates: list[list[tuple[int, float]]] = field(default_factory=list)
    slots: list[int] = field(default_factory=list)
    n_backoff_p: int = 0

    @property
    def n_slot_p(self) -> int:
        return 3 * sum(self.slots)

    @property
    def n_p(self) -> int:
        return int(self.P.numel())


def circles(geom: Clearance, cfg: MpcConfig, held: int, t: int) -> list[tuple[int, float]]:
    """(circle, tightened radius) clearance rows of terminal t while ``held`` is held."""
    m = cfg.clearance_margin
    rows = []
    for o in range(geom.n_circles):
        if t == held and geom.owner[o] == t:
            if cfg.own_receptacle == "collision":
                rows.append((o, float(geom.r_o[o] + geom.r_t + m)))
            continue
        rows.append((o, float(geom.r_to[o] + m)))
    return rows


def _dynamics(model: OutputModel, active: list[int], mated: list[int], ny: int, dt: float,
              y_mated: Any, p_model: Any) -> Any:
    """F(x, u) = [y + dt B(y) u, u] over the active terminals; rho_dot_h = u exactly."""
    import casadi as ca

    nt, hi = model.n_terminals, active.index(model.held)
    rows_y = [3 * t + k for t in active for k in range(3)]

    def dyn(x: Any, u: Any) -> Any:
        y = x[:ny]
        y_full = ca.SX(3 * nt, 1)
        for i, t in enumerate(active):
            y_full[3 * t:3 * t + 3] = y[3 * i:3 * i + 3]
        for j, t in enumerate(mated):
            y_full[3 * t:3 * t + 3] = y_mated[3 * j:3 * j + 3]
        B = model.B_casadi(y_full, p_model)[rows_y, :]
        B[3 * hi:3 * hi + 3, :] = ca.SX.eye(3)  # rho_dot_h = u exactly
        return ca.vertcat(y + dt * ca.mtimes(B, u), u)

    return dyn


def _path_rows(geom: Clearance, cfg: MpcConfig, active: list[int], held: int,
               reach: Sequence[tuple[float, float, float]], slots: list[int], slot_p: Any
               ) -> tuple[Any, int]:
    """path(x, s, b): the soft clearance, workspace and reach rows of one stage; their count.

    A terminal with ``slots[i] > 0`` has that many clearance rows whose circle (x, y, r) is
    read from ``slot_p`` (3 parameters a slot, terminal by terminal) instead of one row per
    circle. ``b`` (n_active,) or None: each terminal's clearance radii are r + b[i] (m),
    the rows still divided by r^2 so that a slack means what it means without back-off."""
    import casadi as ca

    w_, hi = geom.workspace, active.index(held)
    m, L = cfg.clearance_margin, cfg.workspace_scale
    circ = [circles(geom, cfg, held, t) for t in active]
    first = np.concatenate([[0], np.cumsum(slots)]).astype(int)

    def path(x: Any, s: Any, b: Any = None) -> Any:
        rows = []
        for i in range(len(active)):
            px, py = x[3 * i], x[3 * i + 1]
            if slots[i]:
                for j in range(first[i], first[i + 1]):
                    cx, cy, r = slot_p[3 * j], slot_p[3 * j + 1], slot_p[3 * j + 2]
                    rb = r if b is None else r + b[i]
                    rows.append((rb * rb - (px - cx) ** 2 - (py - cy) ** 2) / (r * r) - s[i])
            for o, r in ([] if slots[i] else circ[i]):
                cx, cy = geom.centres[o]
                rb = r if b is None else r + b[i]
                rows.append((rb * rb - (px - cx) ** 2 - (py - cy) ** 2) / (r * r) - s[i])
            rows += [(w_.x_min + m - px) / L - s[i], (px - w_.x_max + m) / L - s[i],
                     (w_.y_min + m - py) / L - s[i], (py - w_.y_max + m) / L - s[i]]
            if i == hi:
                for rx, ry, r in reach:
                    rows.append(((px - rx) ** 2 + (py - ry) ** 2 - r * r) / (r * r) - s[i])
        return ca.vertcat(*rows)

    n = sum((slots[i] or len(c)) + 4 for i, c in enumerate(circ)) + len(reach)
    return path, n


def _layout(N: int, nx: int, na: int, sig: bool) -> Layout:
    idx: dict[str, list[np.ndarray]] = {"X": [], "U": [], "S": []}
    off, iSig = 0, np.zeros(0, int)
    for k in range(N + 1):
        idx["X"].append(np.arange(off, off + nx))
        off += nx
        if k < N:
            idx["U"].append(np.arange(off, off + 3))
            off += 3
        if k >= 1:
            idx["S"].append(np.arange(off, off + na))
            off += na
        if sig and k == N - 1:
            iSig = np.arange(off, off + na)
            off += na
    return Layout(np.array(idx["X"]), np.array(idx["U"]).reshape(N, 3),
                  np.array(idx["S"]).reshape(N, na), off, iSig)


def _structure(N: int, nx: int, na: int, n_ineq: int, sig: bool) -> dict[str, Any]:
    """Stage sizes (N, nx, nu, ng): a stage's "controls" are its input and its slack.

    fatrop takes the last stage's slack s_N as that stage's control; HPIPM (through CasADi)
    has no controls at the last stage, so with ``sig`` s_N is part of the last state, set by
    the extra control sigma of stage N - 1 (row s_N - sigma = 0)."""
    if not sig:
        return {"N": N, "nx": [nx] * (N + 1), "nu": [3] + [3 + na] * (N - 1) + [na],
                "ng": [nx] + [n_ineq] * N}
    nu = [3 + (na if k >= 1 else 0) + (na if k == N - 1 else 0) for k in range(N)]
    return {"N": N, "nx": [nx] * N + [nx + na], "nu": nu + [0], "ng": [nx] + [n_ineq] * N}


def formulate(geom: Clearance, model: OutputModel, dt: float, cfg: MpcConfig,
              reach: Sequence[tuple[float, float, float]] = (),
              terminal_slack_state: bool = False, circle_slots: int = 0,
              backoff: bool = False) -> Formulation:
    """The TM-MPC of the model's current roles (``model.held``, ``model.mated``).

    Parameters
    ----------
    geom : circles and workspace.
    model : the output model; its ``B_casadi(y, p)`` gives the dynamics.
    dt : control period, s.
    cfg : horizon, weights, box U and soft-constraint settings.
    reach : [(x, y, R)] soft rows keeping the held terminal within R of each point.
    terminal_slack_state : add sigma (n_a,) to the controls of stage N - 1 and the rows
        s_N - sigma = 0 after that stage's dynamics, so that s_N belongs to the last state
        (the stage layout of HPIPM); the optimum is the same NLP's.
    circle_slots : 0: one clearance row per (terminal, circle); k > 0: each active terminal
        with at least k + 2 circles has k rows whose circles are parameters, chosen per
        solve (:class:`~dlonid.control.mpc.TmMpcProblem`); the others keep a row per circle.
    backoff : add the N n_active parameters b (m) after the model's: active terminal i's
        clearance radii at stage j are tightened by b[j - 1, i] (:mod:`dlonid.control.backoff`).
    """
    import casadi as ca

    N, nt = cfg.N, model.n_terminals
    mated = sorted(model.mated)
    active = [t for t in range(nt) if t not in model.mated]
    na = len(active)
    ny, nx = 3 * na, 3 * na + 3
    hi = active.index(model.held)
    n_mp = model.n_params
    cand = [circles(geom, cfg, model.held, t) for t in active]
    # slots only where they remove two rows or more: choosing the circles each solve costs
    # about what a row or two costs the QP (docs/notes/2026-12-15-mpc-speed.md)
    slots = [circle_slots if circle_slots and len(c) - circle_slots >= 2 else 0 for c in cand]
    n0, n_bo = ny + 6 + 3 * len(mated), (N * na if backoff else 0)
    P = ca.SX.sym("p", n0 + n_mp + n_bo + 3 * sum(slots))
    y0, u_prev, goal = P[:ny], P[ny:ny + 3], P[ny + 3:ny + 6]
    y_mated, p_model = P[ny + 6:n0], P[n0:n0 + n_mp]
    p_bo = P[n0 + n_mp:n0 + n_mp + n_bo]
    dyn = _dynamics(model, active, mated, ny, dt, y_mated, p_model)
    path, n_ineq = _path_rows(geom, cfg, active, model.held, list(reach), slots,
                              P[n0 + n_mp + n_bo:])
    sb = math.sqrt(cfg.beta)

    def pose_res(x: Any) -> Any:
        r = x[3 * hi:3 * hi + 3]
        return ca.vertcat(r[0] - goal[0], r[1] - goal[1], sb * (ca.cos(r[2]) - ca.cos(goal[2])),
                          sb * (ca.sin(r[2]) - ca.sin(goal[2])))

    sQ, sQd = ca.DM(np.sqrt(cfg.Q)), ca.DM(np.sqrt(cfg.Q_delta))
    X = [ca.SX.sym(f"x{k}", nx) for k in range(N + 1)]
    U = [ca.SX.sym(f"u{k}", 3) for k in range(N)]
    S = [ca.SX.sym(f"s{k + 1}", na) for k in range(N)]  # S[k]: slack of stage k + 1
    sig = ca.SX.sym("sigma", na if terminal_slack_state else 0)
    w, g, res, lbg, ubg = [], [], [], [], []
    for k in range(N + 1):
        w += [X[k]] + ([U[k]] if k < N else []) + ([S[k - 1]] if k >= 1 else [])
        if k < N:
            g.append(X[k + 1] - dyn(X[k], U[k]))  # fatrop: x_{k+1} - F(x_k, u_k)
            lbg += [0.0] * nx
            ubg += [0.0] * nx
            res += [pose_res(X[k]), sQ * U[k], sQd * (U[k] - X[k][ny:])]
        if k == N - 1 and terminal_slack_state:
            w.append(sig)
            g.append(S[N - 1] - sig)
            lbg += [0.0] * na
            ubg += [0.0] * na
        if k == 0:
            g.append(X[0] - ca.vertcat(y0, u_prev))
            lbg += [0.0] * nx
            ubg += [0.0] * nx
        else:
            g.append(path(X[k], S[k - 1],
                          p_bo[(k - 1) * na:k * na] if backoff else None))
            lbg += [-math.inf] * n_ineq
            ubg += [0.0] * n_ineq
        if k >= 1 and cfg.slack_l2 > 0:
            res.append(math.sqrt(cfg.slack_l2) * S[k - 1])
    res.append(math.sqrt(cfg.p) * pose_res(X[N]))
    wv, gv, rv = ca.vertcat(*w), ca.vertcat(*g), ca.vertcat(*res)
    f = ca.sumsqr(rv) + cfg.slack_l1 * ca.sum1(ca.vertcat(*S))
    layout = _layout(N, nx, na, terminal_slack_state)
    lbx, ubx = np.full(layout.n_w, -np.inf), np.full(layout.n_w, np.inf)
    lbx[layout.iU] = cfg.u_low
    ubx[layout.iU] = cfg.u_high
    lbx[layout.iS] = 0.0
    structure = _structure(N, nx, na, n_ineq, terminal_slack_state)
    return Formulation(w=wv, P=P, f=f, g=gv, res=rv, lbx=lbx, ubx=ubx, lbg=np.array(lbg),
                       ubg=np.array(ubg), layout=layout, structure=structure, active=active,
                       mated=mated, ny=ny, nx=nx, n_ineq=n_ineq, n_model_p=n_mp,
                       candidates=cand, slots=slots, n_backoff_p=n_bo)
