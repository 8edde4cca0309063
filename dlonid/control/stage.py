"""The run-install stage (:mod:`dlonid.stages`): plan the study's (problem, model) runs, keep
the finished ones, run the others on the executor, merge ``install/metrics.json``.

Each run's file is written by this process as the run ends (:func:`dlonid.control.run.
write_run`), so an interrupted run-install resumes: a re-run keeps every run whose file was
made with the same install configuration, problem and model artifact
(:func:`dlonid.control.run.finished_runs`) unless ``force``. Every run to do is claimed
(``install/.<problem>.<model>.lock``) before any starts; ``metrics.json`` is merged under its
own lock (:func:`dlonid.control.run.update_metrics`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dlonid.config import Study
from dlonid.control.install import InstallRun
from dlonid.control.run import (
    InstallJob,
    claiming,
    finished_runs,
    install_key,
    plan_jobs,
    read_metrics,
    run_file,
    run_jobs,
    stale_entries,
    update_metrics,
    write_run,
)
from dlonid.executor import describe
from dlonid.paths import check_final_paths, check_output_dir
from dlonid.progress import progress
from dlonid.provenance import provenance
from dlonid.stages import ExecutorOptions

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RunInstallOptions(ExecutorOptions):
    """What ``dlonid run-install`` takes besides the study.

    Attributes
    ----------
    problems, models : run only these (names or paths; registered model names) [default:
        the study's ``install.problems`` / ``install.models``; a subset keeps the other
        entries of metrics.json].
    force : redo runs whose file was made with the same configuration.
    (executor, scheduler: :class:`~dlonid.stages.ExecutorOptions`.)
    """

    problems: tuple[str, ...] = ()
    models: tuple[str, ...] = ()
    force: bool = False


@dataclass
class RunInstallResult:
    """The runs done now and the ones kept, and what metrics.json records."""

    key: str  # the install configuration's hash (install_key)
    runs: dict[str, InstallRun]
    kept: dict[str, dict]
    drop: set[str]  # a full run of the study: the entries it no longer lists (stale_entries)
    provenance: dict[str, Any]
    wall_s: float
    metrics: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    def write(self, workdir: Path) -> Path:
        """Merge ``WORKDIR/install/metrics.json`` (under its lock; the run files are written
        as each run ends)."""
        self.path = Path(workdir) / "install" / "metrics.json"
        self.metrics = update_metrics(self.path, self.key, {**self.kept, **self.runs},
                                      self.drop, {**self.provenance,
                                                    "wall_time_s": round(self.wall_s, 2)})
        return self.path

    def summary(self) -> str:
        return f"wrote {self.path} ({self.wall_s:.0f} s)"


def _log_run(job: InstallJob, run: InstallRun) -> None:
    m = run.metrics()
    log.info("  %-28s %s in %.1f s sim (%d TMs, %d failures): max c between %s, final "
             "%s, max all %s; solve %s / %s ms (%.0f s wall)", job.key,
             "installed" if run.finished else f"did not finish ({run.reason})",
             m["time_s"] or 0.0, m["n_tms"], m["solver_failures"], m["max_c_between"],
             m["final_c"], m["max_c_all"], m["solve_ms_median"], m["solve_ms_p95"],
             run.wall_s)


def run_install(study: Study, workdir: Path, options: RunInstallOptions) -> RunInstallResult:
    """Plan the runs (each model's artifact read from ``workdir`` once), claim them, keep the
    finished ones (unless ``options.force``), run the others (each file written as it ends)
    and merge ``WORKDIR/install/metrics.json``."""
    wd = check_output_dir(Path(workdir))
    out = wd / "install"
    jobs = plan_jobs(study, list(options.problems) or None, list(options.models) or None,
                     workdir=wd)
    listed = None if options.problems or options.models else {j.key for j in jobs}
    read_metrics(out / "metrics.json")  # refused now if it is not ours, before any run
    check_final_paths([*(run_file(out, j.key) for j in jobs), out / "metrics.json"])
    with claiming(out, jobs):
        return _run_claimed(study, out, jobs, listed, options)


def _run_claimed(study: Study, out: Path, jobs: list[InstallJob], listed: set[str] | None,
                 options: RunInstallOptions) -> RunInstallResult:
    cfg = study.config
    key = install_key(study)
    # taken now, under the claims: what a full run drops is what was there before it started
    drop = set() if listed is None else stale_entries(out / "metrics.json", key, listed)
    kept = {} if options.force else finished_runs(out, key, jobs)
    if kept:
        log.info("run-install: keeping %d finished run(s) of the same configuration (%s); "
                 "--force redoes them", len(kept), ", ".join(kept))
        jobs = [j for j in jobs if j.key not in kept]
    prov = provenance(study.resolved(), cfg.seed, study=cfg.name, install_config_sha256=key)
    log.info("run-install: %d run(s) (%s) on %s into %s", len(jobs),
             ", ".join(j.key for j in jobs),
             describe(options.executor, cfg.install.jobs, options.scheduler), out)

    def done(job: InstallJob, run: InstallRun) -> None:
        write_run(run_file(out, job.key), run, {"provenance": prov,
                                                "problem_config": job.problem.model_dump(),
                                                "artifact_sha256": job.artifact_sha256})
        _log_run(job, run)

    t0 = time.monotonic()
    with progress("run-install", quiet=options.quiet) as update:
        runs = run_jobs(jobs, cfg.install.jobs, progress=update, on_result=done,
                        executor=options.executor, scheduler=options.scheduler)
    result = RunInstallResult(key, runs, kept, drop, prov, time.monotonic() - t0)
    result.write(out.parent)
    return result


__all__ = ["RunInstallOptions", "RunInstallResult", "run_install"]
