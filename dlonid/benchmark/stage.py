"""The benchmark stage (:mod:`dlonid.stages`): Install-DLON on every case x model of a suite,
with the suite's study, through run-install's machinery (:mod:`dlonid.control.run`: the
jobs, the executor, the run files, the resume rule); then the tables of
:mod:`dlonid.benchmark.table`.

Layout of the work directory (default ``data/benchmark/<suite>/``): ``cases/`` (``dlonid
generate``; generated here first when missing or of another suite hash), ``runs/<case>.
<model>.h5`` (schema ``dlonid.install``, as run-install writes them, each as its run ends),
``runs.csv``, ``results.csv``, ``timing.csv`` and ``metrics.json`` (written last).

Resume: a run whose file is complete and was made with the same case key (the case's DLON,
the study's sim, install settings and seed: :func:`dlonid.control.run.run_key`) and the same
problem is kept (:func:`dlonid.control.run.finished_runs`), so a killed benchmark continues
without redoing a finished run.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dlonid.atomic import records_frame, write_csv, write_json
from dlonid.benchmark.runs import give_ups, run_keyed
from dlonid.benchmark.table import RUN_COLUMNS, project, run_row, summarise, timing_rows
from dlonid.config import Study
from dlonid.config.suite import SuiteConfig
from dlonid.control.run import InstallJob, load_problem, run_file, run_key
from dlonid.errors import InputError
from dlonid.generate.stage import GenerateOptions, base_dlon, run_generate
from dlonid.generate.suite import read_manifest, suite_sha256
from dlonid.models import registry
from dlonid.paths import check_final_paths, check_output_dir, safe_child
from dlonid.provenance import provenance
from dlonid.stages import PoolOptions

log = logging.getLogger(__name__)

OUTPUTS = ("runs.csv", "results.csv", "timing.csv", "metrics.json")


@dataclass(frozen=True)
class BenchmarkOptions(PoolOptions):
    """What ``dlonid benchmark`` takes besides the suite's study.

    Attributes
    ----------
    suite : the suite (None: refused; the command always gives one).
    models : run only these [default: the suite's ``models``].
    n_cases : only the suite's first this many cases (None: all); the tables say how many.
    (jobs, executor, scheduler: :class:`~dlonid.stages.PoolOptions`; solve times are
    measured under that load.)
    """

    suite: SuiteConfig | None = None
    models: tuple[str, ...] = ()
    n_cases: int | None = None


@dataclass
class BenchmarkResult:
    """Every run's row, the per-model tables and metrics.json's content."""

    suite: str
    rows: list[dict[str, Any]]
    results: list[dict[str, Any]]
    timing: list[dict[str, Any]]
    metrics: dict[str, Any]
    n_run: int
    n_kept: int
    wall_s: float
    path: Path | None = field(default=None)

    def write(self, workdir: Path) -> Path:
        """``runs.csv``, ``results.csv``, ``timing.csv``, then ``metrics.json``."""
        wd = Path(workdir)
        write_csv(wd / "runs.csv", records_frame(self.rows))
        write_csv(wd / "results.csv", records_frame(self.results))
        write_csv(wd / "timing.csv", records_frame(self.timing))
        self.path = wd / "metrics.json"
        write_json(self.path, self.metrics)
        return self.path

    def summary(self) -> str:
        rates = ", ".join(f"{r['model']} {r['n_success']}/{r['n_cases']}"
                          for r in self.results)
        return (f"wrote {self.path}: {rates} succeeded ({self.n_run} run(s) now, "
                f"{self.n_kept} kept, {self.wall_s:.0f} s)")


def _models(suite: SuiteConfig, given: tuple[str, ...]) -> list[str]:
    models = list(dict.fromkeys(given or suite.models))
    for m in models:
        spec = registry.get(registry.check_installable(m))
        if "artifact" in spec.needs:
            raise InputError(f"model {m!r} reads an artifact fitted to one DLON "
                             f"({', '.join(spec.files) or 'a file'}); a suite's DLONs are "
                             "new, so it cannot be benchmarked: choose another --model")
    return models


def _cases(study: Study, wd: Path, suite: SuiteConfig, options: BenchmarkOptions
           ) -> list[dict[str, Any]]:
    """The manifest's cases, generating them first when missing or stale."""
    cases_dir = wd / "cases"
    sha = suite_sha256(suite, base_dlon(suite), study.config.sim)
    manifest = read_manifest(cases_dir)
    if manifest is None or manifest.get("suite_sha256") != sha:
        log.info("benchmark: generating the cases of suite %s first", suite.name)
        run_generate(study, wd, GenerateOptions(quiet=options.quiet, suite=suite,
                                                jobs=options.jobs, executor=options.executor,
                                                scheduler=options.scheduler))
        manifest = read_manifest(cases_dir)
    if manifest is None:  # run_generate wrote it; unreadable means the folder is not ours
        raise InputError(f"{cases_dir}: cannot read the suite manifest suite.yaml")
    return list(manifest["cases"])


def plan(study: Study, wd: Path, cases: list[dict[str, Any]], models: list[str]
         ) -> list[tuple[str, InstallJob]]:
    """(case key, job) of every case x model, case-major; each problem passes run-install's
    problem checks (:func:`dlonid.control.run.load_problem`)."""
    cfg = study.config
    out = []
    for c in cases:
        problem, dlon, _ = load_problem(str(safe_child(wd / "cases", c["problem"]).resolve()))
        key = run_key(dlon, cfg.sim, cfg.install, cfg.seed)
        out += [(key, InstallJob(problem, dlon, cfg.sim, cfg.install, m, cfg.seed))
                for m in models]
    return out


def run_benchmark(study: Study, workdir: Path, options: BenchmarkOptions) -> BenchmarkResult:
    """Generate the cases if needed, run every case x model not finished yet, write the
    tables (module docstring)."""
    suite = options.suite
    if suite is None:
        raise ValueError("run_benchmark needs options.suite")
    wd = check_output_dir(Path(workdir))
    models = _models(suite, options.models)
    check_final_paths([wd / name for name in OUTPUTS])
    cases = _cases(study, wd, suite, options)[:options.n_cases]
    jobs = plan(study, wd, cases, models)
    out = wd / "runs"
    check_final_paths([run_file(out, j.key) for _, j in jobs])
    log.info("benchmark: suite %s, %d case(s) x %d model(s)", suite.name, len(cases),
             len(models))
    prov = provenance(study.resolved(), study.config.seed, study=study.config.name,
                      suite=suite.model_dump(mode="json"))
    t0 = time.monotonic()
    kept, runs = run_keyed(out, jobs, prov, options.where(), "benchmark")
    metrics_of = {**kept, **{k: r.metrics() for k, r in runs.items()}}
    result = _tables(suite, study, cases, models, metrics_of, out, prov)
    result.n_run, result.n_kept, result.wall_s = len(runs), len(kept), time.monotonic() - t0
    result.metrics["wall_time_s"] = round(result.wall_s, 2)
    result.write(wd)
    return result


def _tables(suite: SuiteConfig, study: Study, cases: list[dict[str, Any]], models: list[str],
            metrics_of: dict[str, dict], out: Path, prov: dict[str, Any]) -> BenchmarkResult:
    rows, timed = [], []
    for c in cases:
        for m in models:
            key = f"{c['name']}.{m}"
            met = metrics_of[key]
            rows.append({k: v for k, v in run_row(c, m, met, give_ups(run_file(out, key)))
                         .items() if k in RUN_COLUMNS})
            timed.append((c["name"], m, met))
    results = summarise(rows, models)
    timing = timing_rows(timed, models)
    walls = [float(x.get("wall_s") or 0.0) for _, _, x in timed]
    metrics: dict[str, Any] = {r["model"]: {k: v for k, v in r.items() if k != "model"}
                               for r in results}
    for t in timing:
        metrics[t["model"]].update({k: v for k, v in t.items() if k not in ("model",
                                                                             "n_runs")})
    metrics.update({
        "suite": suite.name, "study": study.config.name, "n_cases": len(cases),
        "models": models, "violation_m": 0.005,
        "projected_wall_s": {str(w): project(walls, w) for w in (1, 2, 4, 8, 16)},
        "provenance": {k: v for k, v in prov.items() if k != "config"}})
    return BenchmarkResult(suite.name, rows, results, timing, json.loads(json.dumps(metrics)),
                           0, 0, 0.0)


__all__ = ["BenchmarkOptions", "BenchmarkResult", "run_benchmark"]
