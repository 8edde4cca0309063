"""The report's robustness section (``dlonid robustness``): for every sweep run with the
report's study, its per model x estimator x condition table (success rate with the 95 %
Wilson interval, max c(y) over all steps and between TMs, violations, post-release
violations), where each series breaks, and the success-vs-noise and violation-vs-noise plots
(redrawn from ``results.csv``). It reads ``results.csv`` and ``metrics.json`` of ``<the work
directory's parent>/robustness/<sweep>/`` (the default sweep work directories beside
``data/<study>``); with no sweep of the study there, the page has no section."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pandas as pd

from dlonid.report import cells as C
from dlonid.report.page import Figure, Section
from dlonid.robustness import plots
from dlonid.robustness.table import breaks, curves


def find_sweeps(workdir: Path, study: str) -> list[Path]:
    """The robustness work directories beside ``workdir`` whose metrics name ``study``."""
    found = []
    for m in sorted((Path(workdir).parent / "robustness").glob("*/metrics.json")):
        try:
            data = json.loads(m.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue
        if isinstance(data, dict) and data.get("study") == study and \
                (m.parent / "results.csv").is_file():
            found.append(m.parent)
    return found


def _records(path: Path) -> list[dict[str, Any]]:
    """``results.csv`` as rows with None for empty cells."""
    frame = pd.read_csv(path, keep_default_na=False, na_values=[""],
                        dtype={"estimator": str, "failed_problems": str})
    return [{str(k): (None if isinstance(v, float) and math.isnan(v) else v)
             for k, v in r.items()}
            for r in frame.to_dict("records")]


def _mm(v: Any) -> C.Cell:
    """A clearance in m as signed mm (CSV: the value in m)."""
    if v is None:
        return C.Cell(C.MISSING, value="")
    return C.Cell(f"{float(v) * 1e3:+.1f}", value=float(v))


def _table(sweep: str, rows: list[dict[str, Any]], target_m: float) -> C.Table:
    cols = [C.Column("model", "model"), C.Column("estimator", "estimator"),
            C.Column("noise, mm / mrad", "noise"), C.Column("latency", "latency_periods"),
            C.Column("dropout", "dropout_rate"), C.Column("runs", "n_runs"),
            C.Column("installed", "n_finished"), C.Column("succeeded", "n_success"),
            C.Column("success rate", "success_rate"),
            C.Column("95 % Wilson interval", "wilson"),
            C.Column("max c(y) median, mm", "max_c_all_p50"),
            C.Column("max c(y) max, mm", "max_c_all_max"),
            C.Column("max c(y) between TMs, mm", "max_c_between_max"),
            C.Column("violations", "n_violations"),
            C.Column("post-release violations", "n_post_release_violations"),
            C.Column("failed on", "failed_problems")]
    out = []
    for r in rows:
        out.append([
            C.text(str(r["model"]), "mono"), C.text(str(r["estimator"] or "-"), "mono"),
            C.Cell(f"{float(r['pos_std_m']) * 1e3:g} / {float(r['rot_std_rad']) * 1e3:g}"),
            C.cell(r["latency_periods"], C.integer),
            C.Cell(f"{100 * float(r['dropout_rate']):g} %"), C.cell(r["n_runs"], C.integer),
            C.cell(r["n_finished"], C.integer), C.cell(r["n_success"], C.integer),
            C.cell(r["success_rate"], C.fixed),
            C.Cell(f"[{C.fixed(r['wilson_low'])}, {C.fixed(r['wilson_high'])}]"),
            _mm(r["max_c_all_p50"]), _mm(r["max_c_all_max"]), _mm(r["max_c_between_max"]),
            C.cell(r["n_violations"], C.integer),
            C.cell(r["n_post_release_violations"], C.integer),
            C.Cell(str(r["failed_problems"] or ""))])
    return C.Table(f"table-robustness-{sweep}", f"Robustness {sweep}: Install-DLON under "
                   "pose noise, latency and marker dropout, over the problems and seeds",
                   cols, out, [
                       f"Succeeded: installed with max c(y) over all steps ≤ "
                       f"+{target_m * 1e3:g} mm. Violations: c(y) above the benchmark's "
                       "+5 mm line at some step; post-release: c(y) > 0 between TMs. "
                       "Estimator '-': the model does not adapt (no estimator)."])


def robustness_section(dirs: list[Path]) -> Section | None:
    """The section for the sweep work directories ``dirs`` (None when there are none)."""
    if not dirs:
        return None
    sec = Section("robustness", "Robustness: sensing noise, latency and dropout "
                  "(dlonid robustness)")
    for d in dirs:
        metrics: dict[str, Any] = json.loads((d / "metrics.json").read_text(encoding="utf-8"))
        rows = _records(d / "results.csv")
        sweep = str(metrics.get("sweep", d.name))
        target = float(metrics.get("target_max_c_m", 0.002))
        violation = float(metrics.get("violation_m", 0.005))
        cv = curves(rows)
        sec.intro.append(f"Sweep {sweep}: {metrics.get('n_runs')} run(s); from {d}.")
        broke = [f"{label}: {'never' if (x := breaks(c)) is None else f'{x * 1e3:g} mm'}"
                 for label, c in cv.items()]
        sec.intro.append("Lowest noise at which a series fails a run: " + "; ".join(broke))
        sec.blocks += [
            _table(sweep, rows, target),
            Figure(f"fig-robustness-success-{sweep}", f"Robustness {sweep}: success rate "
                   "against the pose noise, with 95 % Wilson intervals.", "image/png",
                   plots.success_png(cv, target), alt=f"robustness {sweep} success"),
            Figure(f"fig-robustness-violation-{sweep}", f"Robustness {sweep}: the worst max "
                   "c(y) and the fraction of runs above +5 mm against the pose noise.",
                   "image/png", plots.violation_png(cv, target, violation),
                   alt=f"robustness {sweep} violations")]
    return sec


__all__ = ["find_sweeps", "robustness_section"]
