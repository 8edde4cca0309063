"""Benchmark results: the one file format of bench/ scripts, and the page of their ratios.

A bench script writes ``<results dir>/<name>.json`` with :func:`write_result` (and the same
rows as ``<name>.csv``); the format is documented in docs/formats.md#bench.
:func:`load_results` reads every such file of a folder, whatever script wrote it, so a new
script needs no change here; :func:`bench_section` turns them into a report section (the
study report adds it when results exist) and :func:`dlonid.report.stage.write_bench_page`
into the stand-alone page ``reports/bench/index.html``.

Ratios are what the page shows first: times measured in the same run against a baseline of
the same run, so they can be compared across commits on a shared or different machine where
absolute times cannot.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dlonid.atomic import records_frame, write_csv, write_json
from dlonid.report import cells as C
from dlonid.report.page import Section

FORMAT = "dlonid-bench/1"


def ratio(name: str, value: float, target: float | None = None, note: str = "") -> dict:
    """One ratio entry: ``value`` (lower is better, e.g. new time / baseline time of the same
    run), met when ``value <= target`` (no target: reported only)."""
    return {"name": name, "value": float(value), "target": target, "note": note}


def write_result(out_dir: Path | str, name: str, title: str, command: str,
                 rows: list[dict[str, Any]], ratios: list[dict],
                 notes: Sequence[str] = ()) -> Path:
    """Write ``out_dir/<name>.json`` (the format of docs/formats.md#bench) and ``<name>.csv`` (the
    rows); returns the JSON's path. The commit is git's HEAD (``-dirty`` with changes)."""
    from dlonid.provenance import git_commit

    out = Path(out_dir)
    doc = {"format": FORMAT, "name": name, "title": title, "command": command,
           "commit": git_commit(), "created": _dt.datetime.now(_dt.UTC).isoformat(
               timespec="seconds"), "rows": rows, "ratios": ratios, "notes": list(notes)}
    write_csv(out / f"{name}.csv", records_frame(rows))
    write_json(out / f"{name}.json", doc)
    return out / f"{name}.json"


def load_results(results_dir: Path | str) -> list[dict]:
    """Every bench result of the folder (``*.json`` of :data:`FORMAT`), by name; files of
    another format or that do not parse are skipped (they are not bench results)."""
    out: list[dict] = []
    d = Path(results_dir)
    if not d.is_dir():
        return out
    for p in sorted(d.glob("*.json")):
        try:
            doc = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue
        if isinstance(doc, dict) and doc.get("format") == FORMAT and \
                isinstance(doc.get("ratios"), list):
            out.append(doc)
    return out


def _num(v: Any) -> C.Cell:
    if isinstance(v, bool) or v is None:
        return C.Cell(C.MISSING if v is None else str(v), v)
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            return C.Cell(C.MISSING, None)
        return C.Cell(f"{v:.4g}" if isinstance(v, float) else str(v), v)
    return C.Cell(str(v), v)


def _ratio_rows(results: list[dict]) -> list[list[C.Cell]]:
    rows = []
    for doc in results:
        for r in doc["ratios"]:
            if not isinstance(r, dict) or "name" not in r:
                continue
            v, t = r.get("value"), r.get("target")
            met = None if t is None or v is None else bool(v <= t)
            rows.append([C.Cell(str(doc.get("name", ""))), C.Cell(str(r["name"])), _num(v),
                         _num(t), C.Cell({None: "", True: "met", False: "MISSED"}[met], met,
                                         cls="" if met is not False else "viol"),
                         C.Cell(str(doc.get("commit", ""))[:12], doc.get("commit")),
                         C.Cell(str(doc.get("created", ""))), C.Cell(str(r.get("note", "")))])
    return rows


def _rows_table(doc: dict, i: int) -> C.Table | None:
    rows = [r for r in doc.get("rows", []) if isinstance(r, dict)]
    if not rows:
        return None
    keys = list(dict.fromkeys(k for r in rows for k in r))
    return C.Table(f"table-bench-{i}", f"{doc.get('title', doc.get('name'))} "
                   f"(command: {doc.get('command', '')})",
                   [C.Column(k, k) for k in keys], [[_num(r.get(k)) for k in keys] for r in rows],
                   notes=[str(n) for n in doc.get("notes", [])])


def bench_section(results: list[dict]) -> Section:
    """The benchmark section: one table of every ratio, then each benchmark's rows."""
    sec = Section("bench", "Benchmarks (bench/, `make bench`)")
    sec.intro.append("Ratios of times measured in the same run (new / baseline): lower is "
                     "better; a target is met when the ratio is at most the target. Absolute "
                     "times depend on the machine and its load; the ratios much less.")
    cols = [C.Column("benchmark", "benchmark"), C.Column("ratio", "ratio"),
            C.Column("value", "value"), C.Column("target", "target"),
            C.Column("status", "status"), C.Column("commit", "commit"),
            C.Column("measured", "created"), C.Column("note", "note")]
    sec.blocks.append(C.Table("table-bench-ratios", "Benchmark ratios", cols,
                              _ratio_rows(results)))
    for i, doc in enumerate(results):
        t = _rows_table(doc, i)
        if t is not None:
            sec.blocks.append(t)
    return sec
