"""The report's benchmark section (``dlonid benchmark``): for every suite run with the
report's study, its per-model table (success rate with the 95 % Wilson interval, max c(y),
TMs, outcome counts) and two plots (success rates with their intervals; the distribution of
max c(y) per model). It reads ``results.csv``, ``runs.csv`` and ``metrics.json`` of
``<the work directory's parent>/benchmark/<suite>/`` (the default benchmark work directories
beside ``data/<study>``); with no benchmark of the study there, the page has no section."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from dlonid.benchmark.table import OUTCOMES, VIOLATION_M
from dlonid.report import cells as C
from dlonid.report.figures import _finished, _labelled, plt, png_bytes
from dlonid.report.page import Figure, Section


def find_benchmarks(workdir: Path, study: str) -> list[Path]:
    """The benchmark work directories beside ``workdir`` whose metrics name ``study``."""
    root = Path(workdir).parent / "benchmark"
    found = []
    for m in sorted(root.glob("*/metrics.json")):
        try:
            data = json.loads(m.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue
        if isinstance(data, dict) and data.get("study") == study and \
                (m.parent / "results.csv").is_file() and (m.parent / "runs.csv").is_file():
            found.append(m.parent)
    return found


def _table(suite: str, results: pd.DataFrame) -> C.Table:
    cols = [C.Column("model", "model"), C.Column("cases", "n_cases"),
            C.Column("succeeded", "n_success"), C.Column("success rate", "success_rate"),
            C.Column("95 % Wilson interval", "wilson"),
            C.Column("max c(y) median, m", "max_c_all_p50"),
            C.Column("max c(y) p95, m", "max_c_all_p95"),
            C.Column("TMs (mean)", "tms_mean"),
            C.Column("time to install p50, s", "time_to_install_s_p50")]
    cols += [C.Column(o, f"n_{o.replace(' ', '_')}", group="failures") for o in OUTCOMES[1:]]
    rows = []
    for r in results.to_dict("records"):
        row = [C.text(str(r["model"]), "mono"), C.cell(r["n_cases"], C.integer),
               C.cell(r["n_success"], C.integer), C.cell(r["success_rate"], C.fixed),
               C.Cell(f"[{C.fixed(r['wilson_low'])}, {C.fixed(r['wilson_high'])}]"),
               C.cell(r["max_c_all_p50"], C.fixed), C.cell(r["max_c_all_p95"], C.fixed),
               C.cell(r["tms_mean"], lambda v: C.fixed(v, 1)),
               C.cell(r["time_to_install_s_p50"], lambda v: C.fixed(v, 1))]
        row += [C.cell(r.get(f"n_{o.replace(' ', '_')}"), C.integer) for o in OUTCOMES[1:]]
        rows.append(row)
    return C.Table(f"table-benchmark-{suite}", f"Benchmark {suite}: Install-DLON on every "
                   "case", cols, rows, [
                       f"Success: installed with c(y) never above +{VIOLATION_M * 1e3:g} mm. "
                       "Failures by class (dlonid/benchmark/table.py): violation (installed, "
                       "c(y) above that), divergence, no graspable terminal, stuck in a local "
                       "minimum (TM limit, the last TMs given up on one terminal), TM limit. "
                       "Time to install: simulated, of the successful runs."])


def _figure(suite: str, results: pd.DataFrame, runs: pd.DataFrame) -> Figure:
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4), dpi=100)
    x = np.arange(len(results))
    rate = results["success_rate"].to_numpy(float)
    err = np.vstack([rate - results["wilson_low"].to_numpy(float),
                     results["wilson_high"].to_numpy(float) - rate])
    a.bar(x, rate, color="0.7")
    a.errorbar(x, rate, yerr=err, fmt="none", ecolor="k", capsize=4)
    a.set_xticks(x, results["model"], fontsize=8)
    a.set_ylim(0, 1.05)
    _labelled(a, "model", "success rate (95 % Wilson)")
    for m in results["model"]:
        v = np.sort(runs.loc[runs["model"] == m, "max_c_all"].astype(float).dropna())
        if v.size:
            b.step(v * 1e3, np.arange(1, v.size + 1) / v.size, where="post", label=m)
    b.axvline(VIOLATION_M * 1e3, color="r", lw=0.8, ls="--")
    b.legend(fontsize=7)
    _labelled(b, "max c(y) over the run, mm", "fraction of runs ≤")
    data = png_bytes(_finished(fig, f"benchmark {suite}"))
    return Figure(f"fig-benchmark-{suite}", f"Benchmark {suite}: success rates with their 95 % "
                  "Wilson intervals, and the distribution of every run's max c(y) (dashed: "
                  "the +5 mm violation line).", "image/png", data,
                  alt=f"benchmark {suite} success rates and max c(y)")


def benchmark_section(dirs: list[Path]) -> Section | None:
    """The section for the benchmark work directories ``dirs`` (None when there are none)."""
    if not dirs:
        return None
    sec = Section("benchmark", "Benchmark: random harnesses and problems (dlonid benchmark)")
    for d in dirs:
        metrics: dict[str, Any] = json.loads((d / "metrics.json").read_text(encoding="utf-8"))
        results, runs = pd.read_csv(d / "results.csv"), pd.read_csv(d / "runs.csv")
        suite = str(metrics.get("suite", d.name))
        sec.intro.append(f"Suite {suite}: {metrics.get('n_cases')} case(s), models "
                         f"{', '.join(metrics.get('models', []))}; from {d}.")
        sec.blocks += [_table(suite, results), _figure(suite, results, runs)]
    return sec


__all__ = ["benchmark_section", "find_benchmarks"]
