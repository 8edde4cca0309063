"""The robustness stage (:mod:`dlonid.stages`, ``dlonid robustness``): Install-DLON on every
problem x model x estimator x sensing condition x seed of a sweep (docs/robustness.md).

Each grid point is one run-install run of the sweep's study with ``install.noise``,
``install.sensing`` (latency, dropout), ``install.estimator`` and the seed replaced, run and
resumed through the benchmark's machinery (:func:`dlonid.benchmark.runs.run_keyed`: the one
executor, each run's file written as it ends, a finished run kept on a re-run).

Layout of the work directory (default ``data/robustness/<sweep>/``): ``runs/<problem>.<model>.
<estimator>-<condition>-s<seed>.h5`` (schema ``dlonid.install``), ``runs.csv``,
``results.csv``, ``success_vs_noise.png``, ``violation_vs_noise.png`` and ``metrics.json``
(written last).
"""

from __future__ import annotations

import itertools
import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from dlonid.atomic import records_frame, write_bytes, write_csv, write_json
from dlonid.benchmark.runs import give_ups, run_keyed
from dlonid.config import InstallConfig, Study
from dlonid.config.loading import format_validation
from dlonid.config.robustness import RobustnessConfig, install_with
from dlonid.control.run import (
    InstallJob,
    check_not_shadowing,
    run_file,
    run_key,
    study_problem,
)
from dlonid.errors import ConfigError, InputError
from dlonid.models import registry
from dlonid.paths import check_final_paths, check_output_dir
from dlonid.provenance import provenance
from dlonid.robustness import plots
from dlonid.robustness.table import RUN_COLUMNS, breaks, curves, run_row, summarise
from dlonid.stages import PoolOptions

log = logging.getLogger(__name__)

OUTPUTS = ("runs.csv", "results.csv", "success_vs_noise.png", "violation_vs_noise.png",
           "metrics.json")
#: the estimator a model that does not adapt (no N_e in its spec) runs with; it ignores it
FIXED_ESTIMATOR = "raw"


@dataclass(frozen=True)
class RobustnessOptions(PoolOptions):
    """What ``dlonid robustness`` takes besides the study.

    Attributes
    ----------
    sweep : the sweep (None: refused; the command always gives one), with the command
        line's overrides applied.
    (jobs, executor, scheduler: :class:`~dlonid.stages.PoolOptions`.)
    """

    sweep: RobustnessConfig | None = None


@dataclass
class RobustnessResult:
    """Every run's row, the per-condition table and metrics.json's content."""

    sweep: str
    rows: list[dict[str, Any]]
    results: list[dict[str, Any]]
    metrics: dict[str, Any]
    figures: dict[str, bytes]
    n_run: int = 0
    n_kept: int = 0
    wall_s: float = 0.0
    path: Path | None = field(default=None)

    def write(self, workdir: Path) -> Path:
        """``runs.csv``, ``results.csv``, the two plots, then ``metrics.json``."""
        wd = Path(workdir)
        write_csv(wd / "runs.csv", records_frame(self.rows))
        write_csv(wd / "results.csv", records_frame(self.results))
        for name, data in self.figures.items():
            write_bytes(wd / name, data)
        self.path = wd / "metrics.json"
        write_json(self.path, self.metrics)
        return self.path

    def summary(self) -> str:
        best = self.metrics.get("best") or {}
        return (f"wrote {self.path}: {len(self.rows)} run(s) in {len(self.results)} model x "
                f"condition cell(s); best at the hardest condition: {best.get('series', '-')} "
                f"{best.get('n_success', 0)}/{best.get('n_runs', 0)} ({self.n_run} run(s) "
                f"now, {self.n_kept} kept, {self.wall_s:.0f} s)")


def condition_tag(pos: float, rot: float, latency: int, dropout: float) -> str:
    """``n<um>u<urad>-l<periods>-d<basis points>``: a condition in a file name (no dots)."""
    return (f"n{round(pos * 1e6)}u{round(rot * 1e6)}-l{latency}-d{round(dropout * 1e4)}")


def _checked_models(sweep: RobustnessConfig) -> list[str]:
    for m in sweep.models:
        spec = registry.get(registry.check_installable(m))
        if "artifact" in spec.needs:
            raise InputError(f"model {m!r} reads an artifact fitted in a study's work "
                             "directory; a robustness sweep runs models that need none: "
                             "choose another --model")
    return list(sweep.models)


def _install(sweep: RobustnessConfig, base: dict[str, Any], grid: dict[str, Any]
             ) -> InstallConfig:
    """The install section of one grid point: the study's with the sweep's ``install`` and
    the grid's values; ConfigError when the combination is invalid (the sweep's settings
    were checked against the defaults, not against this study's)."""
    try:
        return InstallConfig.model_validate({**base, **grid})
    except ValidationError as exc:
        raise ConfigError(format_validation(Path(
            f"sweep {sweep.name}: its install settings over the study's"), exc)) from exc


#: The most runs one sweep may plan (each is a closed-loop run of seconds to minutes): a
#: larger grid is refused before any run is planned or its job built.
MAX_RUNS = 100_000


def grid_size(sweep: RobustnessConfig, n_problems: int) -> int:
    """Runs the sweep plans on ``n_problems`` problems: a model that does not adapt runs
    once per condition, an adaptive one once per estimator."""
    per_condition = sum(len(sweep.estimators) if "N_e" in registry.get(m).needs else 1
                        for m in _checked_models(sweep))
    return (n_problems * per_condition * len(sweep.noise) * len(sweep.latency_periods)
            * len(sweep.dropout_rates) * len(sweep.seeds))


def check_grid_size(sweep: RobustnessConfig, n_problems: int) -> None:
    """Refuse (ConfigError naming the lists) a sweep of more than :data:`MAX_RUNS` runs."""
    n = grid_size(sweep, n_problems)
    if n > MAX_RUNS:
        raise ConfigError(
            f"sweep {sweep.name}: {n} runs ({n_problems} problem(s) x models x estimators "
            f"x {len(sweep.noise)} noise level(s) x {len(sweep.latency_periods)} latency(ies) "
            f"x {len(sweep.dropout_rates)} dropout rate(s) x {len(sweep.seeds)} seed(s)), "
            f"more than the {MAX_RUNS} one sweep may run; shorten its lists or split it")


def plan(study: Study, sweep: RobustnessConfig) -> list[tuple[str, InstallJob, dict[str, Any]]]:
    """(run key, job, grid values) of every grid point, problem-major. A model that does not
    adapt runs once per condition (estimator ``-``)."""
    cfg = study.config
    base = install_with(cfg.install.model_dump(mode="json"), sweep.install)
    out, seen = [], set()
    problems = sweep.problems or cfg.install.problems
    check_grid_size(sweep, len(problems))
    loaded = [study_problem(study, name) for name in problems]
    # problems the sweep names must not be named like another of the study's own
    check_not_shadowing(study, [(p, path) for p, _, path in loaded] if sweep.problems else [])
    for problem, dlon, _ in loaded:
        for m in _checked_models(sweep):
            adapts = "N_e" in registry.get(m).needs
            for est, noise, lat, drop, seed in itertools.product(
                    sweep.estimators if adapts else [FIXED_ESTIMATOR], sweep.noise,
                    sweep.latency_periods, sweep.dropout_rates, sweep.seeds):
                install = _install(sweep, base, {
                    "estimator": est, "noise": noise.model_dump(),
                    "sensing": {**base["sensing"], "latency_periods": lat,
                                "dropout_rate": drop, "dropout_burst": sweep.dropout_burst,
                                "latency_compensation": sweep.latency_compensation}})
                if cfg.sim.rate_hz % install.control_rate_hz:  # before any run is claimed
                    raise ConfigError(f"sweep {sweep.name}: install.control_rate_hz "
                                      f"({install.control_rate_hz}) must divide the study's "
                                      f"sim.rate_hz ({cfg.sim.rate_hz})")
                label = est if adapts else "-"
                tag = (f"{est if adapts else 'fixed'}-"
                       f"{condition_tag(noise.pos_std_m, noise.rot_std_rad, lat, drop)}-s{seed}")
                job = InstallJob(problem, dlon, cfg.sim, install, m, seed, tag=tag)
                if job.key in seen:
                    raise ConfigError(f"sweep {sweep.name}: two grid points share the run "
                                      f"{job.key} (two problems of one name, or noise levels "
                                      "equal to the micrometre); make them distinct")
                seen.add(job.key)
                grid = {"problem": problem.name, "model": m, "estimator": label,
                        "pos_std_m": noise.pos_std_m, "rot_std_rad": noise.rot_std_rad,
                        "latency_periods": lat, "dropout_rate": drop, "seed": seed}
                out.append((run_key(dlon, cfg.sim, install, seed), job, grid))
    return out


def run_robustness(study: Study, workdir: Path, options: RobustnessOptions
                   ) -> RobustnessResult:
    """Run every grid point not finished yet, write the tables and plots (module
    docstring)."""
    sweep = options.sweep
    if sweep is None:
        raise ValueError("run_robustness needs options.sweep")
    wd = check_output_dir(Path(workdir))
    check_final_paths([wd / name for name in OUTPUTS])
    grid = plan(study, sweep)
    out = wd / "runs"
    check_final_paths([run_file(out, j.key) for _, j, _ in grid])
    log.info("robustness: sweep %s, %d run(s) (study %s)", sweep.name, len(grid),
             study.config.name)
    prov = provenance(study.resolved(), study.config.seed, study=study.config.name,
                      sweep=sweep.model_dump(mode="json"))
    t0 = time.monotonic()
    kept, runs = run_keyed(out, [(k, j) for k, j, _ in grid], prov,
                           options.where(), "robustness")
    metrics_of = {**kept, **{k: r.metrics() for k, r in runs.items()}}
    rows = [{k: v for k, v in run_row(g, metrics_of[j.key], give_ups(run_file(out, j.key)))
             .items() if k in RUN_COLUMNS} for _, j, g in grid]
    result = tables(sweep, study.config.name, rows, prov)
    result.n_run, result.n_kept, result.wall_s = len(runs), len(kept), time.monotonic() - t0
    result.metrics["wall_time_s"] = round(result.wall_s, 2)
    result.write(wd)
    return result


def _hardest(results: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The best series (success rate, then lowest worst max c(y)) at the hardest condition
    (most noise, then latency, then dropout)."""
    if not results:
        return None
    cond = max((r["pos_std_m"], r["latency_periods"], r["dropout_rate"]) for r in results)
    at = [r for r in results if (r["pos_std_m"], r["latency_periods"], r["dropout_rate"])
          == cond]
    best = min(at, key=lambda r: (-r["success_rate"], r["max_c_all_max"]
                                  if r["max_c_all_max"] is not None else float("inf")))
    return {"series": f"{best['model']}/{best['estimator']}", **best}


def tables(sweep: RobustnessConfig, study: str, rows: list[dict[str, Any]],
           prov: dict[str, Any]) -> RobustnessResult:
    """The results table, the curves, the plots and metrics.json from every run's row."""
    results = summarise(rows, sweep.target_max_c_m, sweep.violation_m)
    cv = curves(results)
    metrics: dict[str, Any] = {
        "sweep": sweep.name, "study": study, "n_runs": len(rows),
        "target_max_c_m": sweep.target_max_c_m, "violation_m": sweep.violation_m,
        "results": results, "best": _hardest(results),
        "breaks_at_pos_std_m": {label: breaks(c) for label, c in cv.items()},
        "provenance": {k: v for k, v in prov.items() if k != "config"}}
    figures = {"success_vs_noise.png": plots.success_png(cv, sweep.target_max_c_m),
               "violation_vs_noise.png": plots.violation_png(cv, sweep.target_max_c_m,
                                                             sweep.violation_m)}
    return RobustnessResult(sweep.name, rows, results, json.loads(json.dumps(metrics)),
                            figures)


__all__ = ["MAX_RUNS", "RobustnessOptions", "RobustnessResult", "check_grid_size",
           "condition_tag", "grid_size", "plan", "run_robustness", "tables"]
