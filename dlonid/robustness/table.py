"""The robustness tables (pure: rows of dicts in, rows out) and the curves the plots draw.

* ``runs.csv`` (:func:`run_row`): one row per run: problem, model, estimator, the sensing
  condition (``pos_std_m``, ``rot_std_rad``, ``latency_periods``, ``dropout_rate``), seed, the
  benchmark's outcome class (:func:`dlonid.benchmark.table.classify`) and the run's simulated
  numbers.
* ``results.csv`` (:func:`summarise`): one row per model x estimator x condition, pooled over
  the problems and seeds: runs, installed, **succeeded** (installed with max c(y) over all
  steps at most the sweep's ``target_max_c_m``), the success rate with its 95 % Wilson
  interval, max c(y) over all steps (median, max) and between TMs (max), violations
  (c(y) above ``violation_m`` at some step) and post-release violations (c(y) > 0 between
  TMs: a free terminal that drifted into a clearance after a release).
* :func:`curves`: per model x estimator x latency x dropout the success rate and the worst
  max c(y) against the noise level, and :func:`breaks`: the lowest noise level at which a
  series stops succeeding on every run (where it breaks).

Everything here is simulated, so both tables are the same on every executor.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dlonid.benchmark.table import classify, wilson

CONDITION = ("pos_std_m", "rot_std_rad", "latency_periods", "dropout_rate")
#: what makes a results row: the series (model, estimator) and its condition
GROUP = ("model", "estimator", *CONDITION)
RUN_KEYS = ("finished", "reason", "n_tms", "max_c_all", "max_c_between", "final_c", "time_s",
            "max_release_drift_m", "solver_failures")
RUN_COLUMNS = ("problem", *GROUP, "seed", "outcome", *RUN_KEYS)


def run_row(job: dict[str, Any], metrics: dict[str, Any], give_ups: list[int]
            ) -> dict[str, Any]:
    """One row of ``runs.csv`` from a job's grid values (:data:`RUN_COLUMNS` up to ``seed``),
    its run's metrics and the terminals of its given-up TMs."""
    row = {k: job[k] for k in ("problem", *GROUP, "seed")}
    row["outcome"] = classify(metrics, give_ups)
    row.update({k: metrics.get(k) for k in RUN_KEYS})
    return row


def _num(values: list[Any]) -> list[float]:
    return [float(v) for v in values if v is not None and np.isfinite(v)]


def _stat(values: list[Any], q: float) -> float | None:
    v = _num(values)
    return round(float(np.percentile(v, q)), 6) if v else None


def summarise(rows: list[dict[str, Any]], target_m: float, violation_m: float
              ) -> list[dict[str, Any]]:
    """``results.csv``: one row per (model, estimator, condition), in the order the rows
    first show them."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in GROUP), []).append(r)
    out = []
    for g, rs in groups.items():
        n = len(rs)
        ok = [bool(r["finished"]) and r["max_c_all"] is not None
              and r["max_c_all"] <= target_m for r in rs]
        k = sum(ok)
        lo, hi = wilson(k, n)
        between = [r["max_c_between"] for r in rs]
        out.append({
            **dict(zip(GROUP, g, strict=True)), "n_runs": n,
            "n_problems": len({r["problem"] for r in rs}), "n_seeds": len({r["seed"] for r in rs}),
            "n_finished": sum(bool(r["finished"]) for r in rs), "n_success": k,
            "success_rate": round(k / n, 6), "wilson_low": round(lo, 6),
            "wilson_high": round(hi, 6),
            "max_c_all_p50": _stat([r["max_c_all"] for r in rs], 50),
            "max_c_all_max": _stat([r["max_c_all"] for r in rs], 100),
            "max_c_between_max": _stat(between, 100),
            "n_violations": sum(r["max_c_all"] is not None and r["max_c_all"] > violation_m
                                for r in rs),
            "n_post_release_violations": sum(c is not None and c > 0 for c in between),
            "tms_mean": round(float(np.mean([r["n_tms"] for r in rs])), 6),
            "failed_problems": " ".join(sorted({r["problem"] for r, good in zip(rs, ok,
                                                                             strict=True)
                                                if not good}))})
    return out


def series_label(row: dict[str, Any]) -> str:
    """``model/estimator, latency L, dropout D %`` of a results row."""
    return (f"{row['model']}/{row['estimator']}, latency {row['latency_periods']}, "
            f"dropout {100 * float(row['dropout_rate']):g} %")


def curves(results: list[dict[str, Any]]) -> dict[str, dict[str, list[float]]]:
    """Per series (:func:`series_label`) its points sorted by noise: ``pos_std_m``,
    ``rot_std_rad``, ``success_rate``, ``wilson_low``, ``wilson_high``, ``max_c_all_max``,
    ``violation_rate`` (the plots' data)."""
    out: dict[str, dict[str, list[float]]] = {}
    for r in results:
        s = out.setdefault(series_label(r), {k: [] for k in (
            "pos_std_m", "rot_std_rad", "success_rate", "wilson_low", "wilson_high",
            "max_c_all_max", "violation_rate")})
        for k in ("pos_std_m", "rot_std_rad", "success_rate", "wilson_low", "wilson_high"):
            s[k].append(float(r[k]))
        s["max_c_all_max"].append(np.nan if r["max_c_all_max"] is None
                                  else float(r["max_c_all_max"]))
        s["violation_rate"].append(r["n_violations"] / r["n_runs"])
    for s in out.values():
        order = np.argsort(s["pos_std_m"], kind="stable")
        for k in s:
            s[k] = [s[k][i] for i in order]
    return out


def breaks(curve: dict[str, list[float]]) -> float | None:
    """The lowest noise (``pos_std_m``) at which the series' success rate is below 1: where
    it breaks (None: it succeeds on every run at every level)."""
    for x, rate in zip(curve["pos_std_m"], curve["success_rate"], strict=True):
        if rate < 1:
            return x
    return None


__all__ = ["CONDITION", "GROUP", "RUN_COLUMNS", "breaks", "curves", "run_row",
           "series_label", "summarise"]
