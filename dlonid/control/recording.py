"""What an Install-DLON run records (:mod:`dlonid.control.install`): its events, the samples
at F_c, and the summary of Table III (docs/methods.md#table-iii-columns)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dlonid.control.constraints import (
    Clearance,
    free_mask,
    terminal_clearance,
    workspace_excess,
)


@dataclass
class Event:
    """Something that happened at control sample ``k`` (time ``t``, s)."""

    k: int
    t: float
    kind: str  # select, skip, grasp, mate, stall, give_up, release, settled, fallback, stop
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
    planner: str = "paper"
    verdict: str = ""  # installed, no graspable terminal, infeasible order, TM limit, ...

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
            "planner": self.planner, "verdict": self.verdict,
            "n_stalls": self.count("stall"), "n_give_ups": self.count("give_up"),
            "n_skips": self.count("skip"), "n_detours": self.count("via"),
        }

    def count(self, kind: str) -> int:
        """How many events of ``kind`` the run logged."""
        return sum(e.kind == kind for e in self.events)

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
class Recorder:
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


__all__ = ["Event", "InstallRun", "Recorder"]
