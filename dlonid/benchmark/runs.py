"""Many keyed run-install runs into one folder, resumable: what ``dlonid benchmark`` (a suite's
cases x models) and ``dlonid robustness`` (problems x models x sensing conditions x seeds)
share.

Each job comes with its run key (:func:`dlonid.control.run.run_key` of the settings it runs
with); a job whose file ``out/<job.key>.h5`` is complete and was made with the same key and
problem is kept (:func:`dlonid.control.run.finished_runs`), the others run on the executor
and each is written as it ends, so a killed sweep continues without redoing a finished run.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py

from dlonid.control.install import InstallRun
from dlonid.control.run import (
    InstallJob,
    claiming,
    finished_runs,
    run_file,
    run_jobs,
    write_run,
)
from dlonid.errors import DataError
from dlonid.executor import describe
from dlonid.progress import progress

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Where:
    """Where the runs go: ``jobs`` workers of ``executor`` (at ``scheduler``); ``quiet``: no
    progress lines."""

    jobs: int = 1
    executor: str = "local"
    scheduler: str | None = None
    quiet: bool = False


def give_ups(path: Path) -> list[int]:
    """Terminals of the run's given-up TMs, in order (its events); a run file whose events
    cannot be read (altered by hand) is a DataError naming it."""
    try:
        with h5py.File(path, "r") as f:
            kinds = [k.decode() if isinstance(k, bytes) else str(k)
                     for k in f["events/kind"][()]]
            terms = [int(t) for t in f["events/terminal"][()]]
        return [t for k, t in zip(kinds, terms, strict=True) if k == "give_up"]
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise DataError(f"{path}: not a readable run file (its events: {exc}); delete it "
                        "and re-run (the run is redone)") from exc


def kept_runs(out: Path, jobs: list[tuple[str, InstallJob]]) -> dict[str, dict]:
    """Metrics of the jobs whose run file in ``out`` is finished with their run key."""
    kept: dict[str, dict] = {}
    for key in dict.fromkeys(k for k, _ in jobs):
        kept.update(finished_runs(out, key, [j for k, j in jobs if k == key]))
    return kept


def run_keyed(out: Path, jobs: list[tuple[str, InstallJob]], prov: dict[str, Any],
              where: Where, stage: str) -> tuple[dict[str, dict], dict[str, InstallRun]]:
    """Keep the finished runs of ``jobs`` ((run key, job) pairs), run the others and write
    each to ``out/<job.key>.h5`` as it ends (its provenance ``prov`` plus its run key).

    Returns
    -------
    kept : metrics of the runs kept, by job key.
    runs : the runs made now, by job key.
    """
    kept = kept_runs(out, jobs)
    todo = [(k, j) for k, j in jobs if j.key not in kept]
    keys = {j.key: k for k, j in jobs}
    log.info("%s: keeping %d finished run(s), running %d on %s", stage, len(kept), len(todo),
             describe(where.executor, where.jobs, where.scheduler))

    def done(job: InstallJob, run: InstallRun) -> None:
        write_run(run_file(out, job.key), run, {
            "provenance": {**prov, "install_config_sha256": keys[job.key]},
            "problem_config": job.problem.model_dump(), "artifact_sha256": ""})
        m = run.metrics()
        log.info("  %-24s %s (%d TMs, max c %s, %.0f s wall)", job.key,
                 "installed" if run.finished else f"not installed: {run.reason}",
                 m["n_tms"], m["max_c_all"], run.wall_s)

    with claiming(out, [j for _, j in todo]), progress(stage, quiet=where.quiet) as up:
        runs = run_jobs([j for _, j in todo], where.jobs, progress=up, on_result=done,
                        executor=where.executor, scheduler=where.scheduler)
    return kept, runs


__all__ = ["Where", "give_ups", "kept_runs", "run_keyed"]
