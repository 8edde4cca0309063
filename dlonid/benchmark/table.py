"""The benchmark's tables: every run's outcome class, and per model the success rate with its
95 % Wilson interval, the max c(y) distribution, TMs and time to install.

Outcome of a run (:func:`classify`), first match wins:

* ``success``: installed, and c(y) never above ``VIOLATION_M`` (the issue's +5 mm);
* ``violation``: installed, but c(y) rose above ``VIOLATION_M`` at some step;
* ``divergence``: the simulation failed (PyBullet diverged);
* ``no graspable terminal``: SELECT found no terminal it could grasp;
* ``infeasible order``: the stall-aware planner ruled out every graspable terminal
  (:mod:`dlonid.control.stall_aware`);
* ``stuck in a local minimum``: the TM limit was reached and the last ``STUCK_REPEATS`` TMs
  were all given up on the same terminal (the planner repeats one failing TM);
* ``TM limit``: the TM limit was reached otherwise.

Everything in ``runs.csv`` and ``results.csv`` is simulated (sim time, c(y), counts), so it is
the same on every executor; wall and solve times, which are measured, go to ``timing.csv``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from dlonid.control.stall_aware import INFEASIBLE

#: c(y) above this, m, at any step is a violation (issue #13: "no violation over +5 mm").
VIOLATION_M = 0.005
#: Given-up TMs in a row on one terminal that make a TM-limit run "stuck".
STUCK_REPEATS = 3
#: The 97.5 % standard normal quantile: a two-sided 95 % interval.
Z95 = 1.959963984540054
OUTCOMES = ("success", "violation", "divergence", "no graspable terminal", "infeasible order",
            "stuck in a local minimum", "TM limit")


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion k / n (closed form); (nan, nan) for
    n = 0."""
    if n <= 0:
        return math.nan, math.nan
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def classify(metrics: dict[str, Any], give_ups: list[int]) -> str:
    """The outcome class of one run (module docstring) from its metrics and the terminals of
    its given-up TMs, in order."""
    max_c = metrics.get("max_c_all")
    if metrics.get("finished"):
        return "violation" if max_c is not None and max_c > VIOLATION_M else "success"
    reason = str(metrics.get("reason", ""))
    if reason.startswith("simulation failed"):
        return "divergence"
    if reason.startswith("no graspable terminal"):
        return "no graspable terminal"
    if reason.startswith(INFEASIBLE):
        return "infeasible order"
    last = give_ups[-STUCK_REPEATS:]
    if len(last) == STUCK_REPEATS and len(set(last)) == 1:
        return "stuck in a local minimum"
    return "TM limit"


RUN_COLUMNS = ("case", "model", "n_terminals", "obstacles", "outcome", "finished", "reason",
               "n_mated", "n_tms", "max_c_all", "max_c_between", "final_c", "time_s",
               "solver_failures")


def run_row(case: dict[str, Any], model: str, metrics: dict[str, Any], give_ups: list[int]
            ) -> dict[str, Any]:
    """One row of ``runs.csv``: the case, the model, the outcome and the simulated numbers."""
    row = {"case": case["name"], "model": model, "n_terminals": case["n_terminals"],
           "obstacles": case["obstacles"], "outcome": classify(metrics, give_ups)}
    row.update({k: metrics.get(k) for k in RUN_COLUMNS if k not in row})
    return row


def _q(values: list[Any], q: float) -> float | None:
    v = [x for x in values if x is not None and np.isfinite(x)]
    return round(float(np.percentile(v, q)), 6) if v else None


def summarise(rows: list[dict[str, Any]], models: list[str]) -> list[dict[str, Any]]:
    """``results.csv``: one row per model over its runs."""
    out = []
    for m in models:
        rs = [r for r in rows if r["model"] == m]
        n, k = len(rs), sum(r["outcome"] == "success" for r in rs)
        lo, hi = wilson(k, n)
        max_c = [r["max_c_all"] for r in rs]
        ok_time = [r["time_s"] for r in rs if r["outcome"] == "success"]
        row: dict[str, Any] = {
            "model": m, "n_cases": n, "n_success": k,
            "success_rate": round(k / n, 6) if n else None,
            "wilson_low": round(lo, 6) if n else None, "wilson_high": round(hi, 6) if n else None,
            "max_c_all_p50": _q(max_c, 50), "max_c_all_p95": _q(max_c, 95),
            "max_c_all_max": _q(max_c, 100),
            "n_violations": sum(c is not None and c > VIOLATION_M for c in max_c),
            "tms_mean": round(float(np.mean([r["n_tms"] for r in rs])), 6) if n else None,
            "tms_max": max((r["n_tms"] for r in rs), default=None),
            "time_to_install_s_p50": _q(ok_time, 50), "time_to_install_s_p95": _q(ok_time, 95)}
        for o in OUTCOMES[1:]:
            row[f"n_{o.replace(' ', '_')}"] = sum(r["outcome"] == o for r in rs)
        out.append(row)
    return out


def timing_rows(runs: list[tuple[str, str, dict[str, Any]]], models: list[str]
                ) -> list[dict[str, Any]]:
    """``timing.csv``: per model the measured solve-time p95 (median and max over its runs)
    and wall time per run (sum, median): what a projection to W workers starts from."""
    out = []
    for m in models:
        ms = [x for (_, mm, x) in runs if mm == m]
        p95 = [x.get("solve_ms_p95") for x in ms]
        wall = [float(x.get("wall_s") or 0.0) for x in ms]
        out.append({"model": m, "n_runs": len(ms), "solve_ms_p95_median": _q(p95, 50),
                    "solve_ms_p95_max": _q(p95, 100),
                    "wall_s_sum": round(sum(wall), 2),
                    "wall_s_median": round(float(np.median(wall)), 2) if wall else None,
                    "wall_s_max": round(max(wall), 2) if wall else None})
    return out


def project(wall_s: list[float], workers: int) -> float:
    """Projected wall time of the runs on ``workers`` workers, s: longest-first greedy
    scheduling of the measured per-run times (a projection, not a measurement)."""
    loads = [0.0] * max(1, workers)
    for w in sorted(wall_s, reverse=True):
        loads[loads.index(min(loads))] += w
    return round(max(loads), 1)
