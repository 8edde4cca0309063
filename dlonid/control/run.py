"""The `run-install` stage: every (problem, model) of a study, in processes, and its artifacts.

Each run is written to ``install/<problem>.<model>.h5`` (temp name, then renamed) and summarised
in ``install/metrics.json`` under ``<problem>.<model>`` (docs/formats.md#install). A re-run with a
subset of
problems or models updates those entries and keeps the others if they were made with the same
install configuration; entries of another configuration are dropped.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Callable, Iterable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from dlonid import paper
from dlonid.atomic import atomic_path, write_json
from dlonid.config import (
    DlonConfig,
    InstallConfig,
    ProblemConfig,
    SimConfig,
    Study,
    config_sha256,
    load_model,
    load_problem_config,
    resolve_config_path,
)
from dlonid.control.install import InstallRun, install_dlon
from dlonid.errors import ConfigError, DataError, InputError
from dlonid.executor import open_executor
from dlonid.locks import exclusive
from dlonid.models import registry
from dlonid.models.registry import Artifact
from dlonid.paths import check_final_paths, safe_child
from dlonid.sim.model import sim_model
from dlonid.sim.scene import check_problem

log = logging.getLogger(__name__)

SCHEMA = "dlonid.install"
SCHEMA_VERSION = 1

# Table III of the paper (max / final c(y) between TMs; None: did not finish).
PAPER_TABLE3 = paper.TABLE3


@dataclass(frozen=True)
class InstallJob:
    """One run, picklable for a worker process."""

    problem: ProblemConfig
    dlon: DlonConfig
    sim: SimConfig
    install: InstallConfig
    model: str
    seed: int
    artifact: Artifact | None = None  # what the model's spec loaded from the work directory
    #: tells apart runs of one problem and model under other settings (``dlonid robustness``:
    #: the condition and seed); "" for run-install and the benchmark
    tag: str = ""

    @property
    def artifact_sha256(self) -> str:
        """SHA-256 of the model's artifact files ("" for a model that reads none)."""
        return "" if self.artifact is None else self.artifact.sha256

    @property
    def key(self) -> str:
        """``<problem>.<model>`` (``.<tag>`` when tagged): the run's file name and entry."""
        base = f"{self.problem.name}.{self.model}"
        return f"{base}.{self.tag}" if self.tag else base


def run_file(out: Path, key: str) -> Path:
    """``out/<problem>.<model>.h5``, refused (InputError) if it would leave ``out``."""
    return safe_child(out, f"{key}.h5")


def load_problem(name_or_path: str, base: Path | None = None
                 ) -> tuple[ProblemConfig, DlonConfig, Path]:
    """A problem and its DLON (:func:`dlonid.config.load_problem_config`: ``base`` is the
    study's folder), validated (the DLON must fit the receptacles and must not start inside an
    obstacle)."""
    problem, dlon, path = load_problem_config(name_or_path, base)
    check_problem(problem, sim_model(dlon), str(path))
    return problem, dlon, path


def study_problem(study: Study, name_or_path: str) -> tuple[ProblemConfig, DlonConfig, Path]:
    """A problem of ``study`` (:func:`load_problem` against the study's folder) with the DLON
    it is installed with: the problem's own, or the study's (``install.dlon_from: study``),
    checked against the problem like the problem's own."""
    if study.config.install.dlon_from == "problem":
        return load_problem(name_or_path, base=study.path.parent)
    problem, _, path = load_problem_config(name_or_path, study.path.parent)
    check_problem(problem, sim_model(study.dlon), f"{path} (with the study's DLON "
                  f"{study.dlon.name})")
    return problem, study.dlon, path


def install_key(study: Study) -> str:
    """Hash of what determines a run's result (the DLON, physics, install settings, seed; not
    the result-neutral settings such as jobs, nor which problems and models are run: each run
    file records its problem)."""
    return run_key(study.dlon, study.config.sim, study.config.install, study.config.seed)


def run_key(dlon: DlonConfig, sim: SimConfig, install: InstallConfig, seed: int) -> str:
    """:func:`install_key` of a DLON run with these settings (``dlonid benchmark`` keys each
    case's runs by its own DLON)."""
    inst = install.model_dump(mode="json")
    for k in install.result_neutral_fields() | {"problems", "models"}:
        inst.pop(k)
    return config_sha256({"dlon": dlon.model_dump(mode="json"),
                          "sim": sim.model_dump(mode="json"), "install": inst, "seed": seed})


def own_problem_files(study: Study) -> dict[str, tuple[str, Path]]:
    """(reference, file) of each problem of the study's ``install.problems``, by the
    problem's ``name``; each file is read and validated once (ConfigError naming a file that
    is not a valid problem: without its name no problem can be checked against it)."""
    own: dict[str, tuple[str, Path]] = {}
    for ref in study.config.install.problems:
        path = resolve_config_path(str(ref), "problems", study.path.parent)
        own.setdefault(load_model(path, ProblemConfig).name, (str(ref), path))
    return own


def check_not_shadowing(study: Study, given: Iterable[tuple[ProblemConfig, Path]]) -> None:
    """Refuse (ConfigError) a problem given to a study (run-install's ``--problem``, a
    robustness sweep's ``problems``) that has another problem *file* of the same ``name`` in
    the study's ``install.problems`` (the paper study's ``paper3_swivel_easy`` is named
    ``easy`` like the stiff study's ``easy.yaml``): the two would share the run file
    ``<name>.<model>[.<tag>].h5`` and the metrics entry, so the study's own result would be
    replaced by another problem's, and the report would draw the study's file for it.

    Parameters
    ----------
    given : (problem, its file) of each problem given, as loaded for the runs.
    """
    given = list(given)
    if not given:
        return
    own = own_problem_files(study)
    for problem, path in given:
        ref, mine = own.get(problem.name, ("", Path(path)))
        if mine.resolve() != Path(path).resolve():
            raise ConfigError(f"{path}: problem {problem.name!r} is named like the study's "
                              f"own {ref} ({mine}), whose runs it would replace "
                              f"({problem.name}.<model>.h5); give {ref} to run the study's, "
                              "or rename this one")


def plan_jobs(study: Study, problems: list[str] | None = None,
              models: list[str] | None = None, workdir: Path | None = None
              ) -> list[InstallJob]:
    """The runs of a study (optionally a subset), in problem-major order.

    Each model's artifact (its spec's ``needs``, e.g. the SINDy model of ``fit-sindy``) is read
    from ``workdir`` once, here: a missing one is a MissingArtifactError naming the command
    that makes it, before any run starts. Problems given explicitly must not be named like
    another file of the study's own (:func:`check_not_shadowing`).
    """
    cfg = study.config
    given = bool(problems)
    problems = problems or cfg.install.problems
    models = models or cfg.install.models
    # UnknownModelError / NotInstallableError list the models run-install runs
    specs = {m: registry.get(registry.check_installable(m)) for m in models}
    artifacts = {m: s.load_artifact(workdir) for m, s in specs.items()}
    jobs: dict[str, InstallJob] = {}
    planned: list[tuple[ProblemConfig, Path]] = []
    for name in problems:
        problem, dlon, path = study_problem(study, name)
        planned.append((problem, path))
        for m in dict.fromkeys(models):  # a model given twice runs once
            job = InstallJob(problem, dlon, cfg.sim, cfg.install, m, cfg.seed, artifacts[m])
            if job.key not in jobs:
                jobs[job.key] = job
            elif jobs[job.key].problem != problem:
                raise ConfigError(f"{path}: another problem of this run-install is also "
                                  f"named {problem.name!r} (its runs would share the file "
                                  f"{job.key}.h5); rename one")
            else:
                log.info("run-install: problem %s is given twice; running %s once", name,
                         job.key)
    check_not_shadowing(study, planned if given else [])
    return list(jobs.values())


@contextmanager
def claiming(out: Path, jobs: list[InstallJob]) -> Iterator[None]:
    """Hold ``out/.<problem>.<model>.lock`` of every job inside the block, taken at once
    before any run starts: a second run-install of one of these runs on the folder is refused
    (InputError, exit 2) before it alters anything; runs of other problems or models are
    not (their metrics are merged under the metrics lock)."""
    with ExitStack() as stack:
        for job in jobs:
            stack.enter_context(exclusive(safe_child(out, f".{job.key}.lock"),
                                          f"run-install of {job.key}"))
        yield


def _run_job(job: InstallJob) -> InstallRun:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    return install_dlon(job.problem, job.dlon, job.sim, job.install, job.model, job.seed,
                        artifact=None if job.artifact is None else job.artifact.value)


def _run_keyed(job: InstallJob) -> tuple[str, InstallRun]:
    return job.key, _run_job(job)


def run_jobs(jobs: list[InstallJob], n_jobs: int = 1,
             progress: Callable[[int, int], None] | None = None,
             on_result: Callable[[InstallJob, InstallRun], None] | None = None,
             executor: str = "local", scheduler: str | None = None
             ) -> dict[str, InstallRun]:
    """Run every job on ``n_jobs`` workers of ``executor`` (:func:`dlonid.executor.
    open_executor`: spawned processes, in this process for one job, or Dask); results by
    ``job.key``. ``on_result`` is called here, as each run ends (it writes the run's file)."""
    out: dict[str, InstallRun] = {}
    by_key = {job.key: job for job in jobs}
    total = len(jobs)
    if progress:
        progress(0, total)
    with open_executor(executor, n_jobs, scheduler, n_tasks=total) as ex:
        for i, (key, run) in enumerate(ex.imap_unordered(_run_keyed,
                                                         ((job,) for job in jobs))):
            out[key] = run
            if on_result:
                on_result(by_key[key], run)
            if progress:
                progress(i + 1, total)
    return {job.key: out[job.key] for job in jobs}


# ----------------------------------------------------------------------------- artifacts
RUN_ARRAYS = ("t", "y", "u", "held", "tm", "phase", "alpha", "c", "c_terminal", "ws_excess",
              "solve_ms", "solve_ok", "base_pose", "q", "between_k", "between_c")
#: the event columns a reader of a kept run needs (the benchmark's and sweep's outcome class)
RUN_EVENTS = ("events/kind", "events/terminal")


def write_run(path: Path, run: InstallRun, attrs: dict) -> None:
    """One run as HDF5 (schema ``dlonid.install`` v1), written to a temp name and renamed."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs["schema"] = SCHEMA
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["problem"] = run.problem
        f.attrs["model"] = run.model
        f.attrs["n_terminals"] = run.n_terminals
        f.attrs["finished"] = run.finished
        f.attrs["reason"] = run.reason
        f.attrs["metrics"] = json.dumps(run.metrics(), sort_keys=True)
        f.attrs["complete"] = True  # the run ended on its own (installed or stopped)
        f.attrs["goals"] = json.dumps({str(k): v for k, v in run.goals.items()})
        for k, v in attrs.items():
            f.attrs[k] = v if isinstance(v, (str, int, float, bool)) else json.dumps(v)
        for name in RUN_ARRAYS:
            f.create_dataset(name, data=np.asarray(getattr(run, name)), compression="gzip")
        ev = f.create_group("events")
        ev.create_dataset("k", data=np.array([e.k for e in run.events], np.int64))
        ev.create_dataset("t", data=np.array([e.t for e in run.events], float))
        ev.create_dataset("terminal", data=np.array([e.terminal for e in run.events], np.int64))
        str_t = h5py.string_dtype()
        ev.create_dataset("kind", data=np.array([e.kind for e in run.events], object),
                          dtype=str_t)
        ev.create_dataset("detail", data=np.array([e.detail for e in run.events], object),
                          dtype=str_t)


def finished_runs(out: Path, key: str, jobs: list[InstallJob]) -> dict[str, dict]:
    """Metrics of the jobs whose run file in ``out`` is complete (it records that the run
    ended on its own; an interrupted run never writes one) and was made with the same install
    configuration ``key``, problem and model artifact (e.g. the same fitted SINDy model):
    what an interrupted ``run-install`` need not redo.
    Unreadable, incomplete or other-configuration files are simply redone."""
    done: dict[str, dict] = {}
    for job in jobs:
        path = run_file(out, job.key)
        if not path.is_file():
            continue
        try:
            with h5py.File(path, "r") as f:
                prov = json.loads(f.attrs["provenance"])
                same = (f.attrs.get("schema") == SCHEMA and bool(f.attrs.get("complete"))
                        and all(name in f for name in (*RUN_ARRAYS, *RUN_EVENTS))
                        and f.attrs.get("schema_version") == SCHEMA_VERSION
                        and prov.get("install_config_sha256") == key
                        and str(f.attrs.get("artifact_sha256", "")) == job.artifact_sha256
                        and json.loads(f.attrs["problem_config"])
                        == json.loads(json.dumps(job.problem.model_dump(mode="json"))))
                if same:
                    done[job.key] = json.loads(f.attrs["metrics"])
        except (OSError, KeyError, ValueError, TypeError, AttributeError):
            continue
    return done


def read_metrics(path: Path) -> dict:
    """The previous ``metrics.json`` at ``path``: {} when missing or unparsable (it is then
    rewritten); a folder, or a JSON value that is not an object (not ours), is refused
    (InputError naming it) so that nothing is run and nothing overwritten."""
    check_final_paths([path])
    if not path.exists():
        return {}
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        return {}
    except OSError as exc:
        raise InputError(f"{path}: cannot read the install metrics ({exc.strerror or exc}); "
                         "fix its permissions or move it, and re-run") from exc
    if not isinstance(old, dict):
        raise DataError(f"{path}: not a run-install metrics file (a JSON "
                        f"{type(old).__name__}, expected an object); move or delete it and "
                        "re-run")
    return old


META_KEYS = ("install_config_sha256", "paper_table3", "provenance")


def _entries(metrics: dict, key: str) -> dict[str, dict]:
    """The ``<problem>.<model>`` entries of a metrics.json made with configuration ``key``."""
    if metrics.get("install_config_sha256") != key:
        return {}
    return {p: dict(v) for p, v in metrics.items() if p not in META_KEYS and isinstance(v, dict)}


def stale_entries(path: Path, key: str, listed: set[str]) -> set[str]:
    """The entries of ``metrics.json`` at ``path`` (same configuration ``key``) that a full run
    of the study, whose runs are ``listed``, no longer lists: what its merge drops. Taken
    when the run starts, so an entry another run-install adds meanwhile (``--model X`` beside
    a full run) is kept, not lost."""
    return {f"{p}.{m}" for p, d in _entries(read_metrics(path), key).items() for m in d} - listed


def merge_metrics(path: Path, key: str, runs: dict[str, InstallRun | dict],
                  drop: set[str] | None = None) -> dict:
    """metrics.json content: ``{problem: {model: metrics}}`` (docs/formats.md#install's
    ``<problem>.<model>``
    as nested objects) from the previous file when it was made with the same configuration
    ``key``, updated with ``runs`` (runs or their metrics); plus the paper's Table III.
    ``drop``: remove these ``<problem>.<model>`` entries (a full run of the study drops the
    problems and models it no longer lists: :func:`stale_entries`)."""
    out = _entries(read_metrics(path), key)
    for k, run in runs.items():
        prob, model = k.split(".", 1)
        out.setdefault(prob, {})[model] = run if isinstance(run, dict) else run.metrics()
    if drop:
        out = {p: {m: v for m, v in d.items() if f"{p}.{m}" not in drop} for p, d in out.items()}
        out = {p: d for p, d in out.items() if d}
    merged: dict[str, Any] = {p: dict(sorted(d.items())) for p, d in sorted(out.items())}
    merged["install_config_sha256"] = key
    merged["paper_table3"] = {
        p: {m: ({"finished": False} if v is None else
                {"finished": True, "max_c_between": v[0], "final_c": v[1]})
            for m, v in d.items()} for p, d in PAPER_TABLE3.items()}
    return merged


def update_metrics(path: Path, key: str, runs: dict[str, InstallRun | dict],
                   drop: set[str] | None, provenance: dict) -> dict:
    """Read, merge (:func:`merge_metrics`) and atomically rewrite ``metrics.json`` at ``path``
    under the lock ``.metrics.lock`` beside it, so two run-installs on one folder (say, of
    different problems) never lose each other's entries. Returns what was written."""
    with exclusive(path.with_name(".metrics.lock"), "run-install", wait=True):
        metrics = merge_metrics(path, key, runs, drop=drop)
        metrics["provenance"] = provenance
        write_json(path, metrics)
    return metrics
