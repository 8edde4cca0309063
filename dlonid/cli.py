"""The ``dlonid`` command line: each command parses, calls one library function and writes.

Exit codes: 0 success, 1 a failure while running, 2 bad usage or bad input, 130 interrupted
(SIGINT, Ctrl-C), 143 terminated (SIGTERM); an interrupted stage resumes when re-run.
"""

from __future__ import annotations

import logging
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from dlonid import __version__
from dlonid.errors import DlonidError, InputError
from dlonid.models import registry

log = logging.getLogger("dlonid")


class _Handler(logging.StreamHandler):
    def __init__(self) -> None:
        super().__init__(sys.stderr)
        self.setFormatter(logging.Formatter("dlonid: %(message)s"))

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr  # follow redirection (click's CliRunner swaps it)
        super().emit(record)


def _configure_logging(verbose: int, quiet: bool) -> None:
    root = logging.getLogger("dlonid")
    root.handlers[:] = [_Handler()]
    root.propagate = False
    root.setLevel(logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO)


def _set_verbosity(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
    """Record a ``-v`` / ``-q`` in the root context's ``obj`` (where the commands and the error
    handler read it) and reconfigure logging; called for the group's and the command's own."""
    if value:
        obj = ctx.find_root().ensure_object(dict)
        if param.name == "verbose":
            obj["verbose"] = obj.get("verbose", 0) + value
        else:
            obj["quiet"] = True
        _configure_logging(obj.get("verbose", 0), obj.get("quiet", False))
    return value


def verbosity_options(f: Any) -> Any:
    """``-v/--verbose`` and ``-q/--quiet``, defined once: the group and every command take them,
    so ``dlonid -q collect`` and ``dlonid collect -q`` are the same (``-v`` counts add up)."""
    f = click.option("-q", "--quiet", is_flag=True, expose_value=False, callback=_set_verbosity,
                     help="Only warnings and errors.")(f)
    return click.option("-v", "--verbose", count=True, expose_value=False,
                        callback=_set_verbosity, help="More output; tracebacks on errors.")(f)


class DlonidGroup(click.Group):
    """Maps dlonid's errors to one clear message and an exit code (traceback with ``-v``), and
    SIGINT / SIGTERM to an interrupt (:mod:`dlonid.interrupts`): exit 130 / 143. Every command
    added gets the shared :func:`verbosity_options`."""

    def add_command(self, cmd: click.Command, name: str | None = None) -> None:
        verbosity_options(cmd)
        super().add_command(cmd, name)

    def invoke(self, ctx: click.Context) -> Any:
        from dlonid.interrupts import Terminated, handling_signals

        try:
            with handling_signals():
                return super().invoke(ctx)
        except DlonidError as exc:
            verbose = bool(ctx.obj and ctx.obj.get("verbose"))
            if verbose:
                traceback.print_exc(file=sys.stderr)
            kind = "error" if isinstance(exc, InputError) else "failed"
            click.echo(f"dlonid: {kind}: {exc}", err=True)
            ctx.exit(exc.exit_code)
        except KeyboardInterrupt as exc:
            term = isinstance(exc, Terminated)
            click.echo(f"dlonid: interrupted{' (SIGTERM)' if term else ''}; re-run the same "
                       "command to resume", err=True)
            ctx.exit(143 if term else 130)


@click.group(cls=DlonidGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="dlonid")
@verbosity_options
@click.pass_context
def cli(ctx: click.Context) -> None:
    """dlonid: system identification and adaptive MPC of deformable linear object networks.

    Reproduces Toner et al. as a pipeline of stages, each reading and writing a work
    directory (default data/<study>):

    \b
      collect         PyBullet simulation -> dataset.h5
      fit-maps        output map ĥ and inverse Ĥ (MLPs, Optuna) -> maps/
      fit-sindy       sparse polynomial output dynamics, rigid-body term -> sindy/
      eval-composite  rigid / least-squares / composite models, open loop -> composite/
      run-install     Install-DLON with the adaptive TM-MPC in simulation -> install/
      calibrate       search a DLON's material for target R² -> calibrate/
      report          one self-contained HTML page of the results -> reports/<study>/
      show            draw a DLON (and a problem) from above, to check a config

    A study is one YAML file: --study NAME means the shipped dlonid/configs/study/NAME.yaml
    ($DLONID_CONFIGS/study/NAME.yaml when that is set), anything else is a path; options given
    on the command line override it.
    """
    obj = ctx.ensure_object(dict)
    obj.setdefault("verbose", 0)
    obj.setdefault("quiet", False)
    _configure_logging(obj["verbose"], obj["quiet"])


# ----------------------------------------------------------------------------- shared options
def _parse_sets(ctx: click.Context, param: click.Parameter, values: tuple[str, ...]
                ) -> dict[str, Any]:
    """``KEY=VALUE`` pairs (VALUE read as YAML) -> {dotted key: value}, kept for _load_study."""
    import yaml

    sets: dict[str, Any] = {}
    for item in values:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise click.BadParameter(f"{item!r} is not KEY=VALUE (e.g. install.gamma=0.98)",
                                     ctx=ctx, param=param)
        try:
            sets[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise click.BadParameter(f"{item!r}: the value is not YAML ({exc})", ctx=ctx,
                                     param=param) from exc
        except RecursionError as exc:
            raise click.BadParameter(f"{key.strip()}: the value is nested too deeply",
                                     ctx=ctx, param=param) from exc
    ctx.meta["dlonid.sets"] = sets
    return sets


def study_options(f: Callable) -> Callable:
    """``--study``/``--config``, ``--set`` and ``--workdir``, shared by every stage command."""
    f = click.option("--workdir", type=click.Path(file_okay=False, path_type=Path),
                     help="Where the stage reads inputs and writes outputs "
                     "[default: data/<study name>].")(f)
    f = click.option("--set", "sets", multiple=True, metavar="KEY=VALUE", expose_value=False,
                     callback=_parse_sets, help="Override one study setting, validated like "
                     "the file (repeatable), e.g. --set install.gamma=0.98 or --set "
                     "'install.models=[rigid]'; give a --workdir so the default one keeps "
                     "the study's own results.")(f)
    f = click.option("--study", "--config", "study_name", default="paper", show_default=True,
                     help="Study config: a shipped NAME (dlonid/configs/study/) or a "
                     "path.")(f)
    return f


def _load_study(study_name: str, overrides: dict[str, Any] | None = None) -> Any:
    """load_study with the command's --set overrides, then its own options (which win)."""
    from dlonid.config import load_study
    from dlonid.errors import ConfigError

    sets = click.get_current_context().meta.get("dlonid.sets", {})
    try:
        return load_study(study_name, overrides, sets=sets)
    except ConfigError as exc:
        culprits = [k for k in sets if k in str(exc)]
        if not culprits:
            raise
        raise ConfigError(f"{exc}\n  (set on the command line: "
                          + ", ".join(f"--set {k}=..." for k in culprits) + ")") from exc


class FiniteFloatRange(click.FloatRange):
    """click's FloatRange without ``nan`` and ``inf`` (which its bounds let through)."""

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None
                ) -> Any:
        """The float, refused (naming the option) when it is not finite."""
        import math

        rv = super().convert(value, param, ctx)
        if not math.isfinite(rv):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return rv


seed_option = click.option("--seed", type=click.IntRange(0, 2**32 - 1),
                           help="Root seed [default: the study's].")
jobs_option = click.option("--jobs", "-j", type=click.IntRange(1, 256),
                           help="Worker processes [default: the study's].")


def _check_scheduler(ctx: click.Context, param: click.Parameter, value: str | None
                     ) -> str | None:
    if value is not None and ctx.params.get("executor", "local") != "dask":
        raise click.UsageError("--scheduler needs --executor dask")
    return value


def executor_options(f: Callable) -> Callable:
    """``--executor`` and ``--scheduler`` (dlonid.executor), shared by the parallel stages."""
    f = click.option("--scheduler", metavar="ADDRESS", callback=_check_scheduler,
                     help="With --executor dask: the scheduler, tcp://HOST:PORT [default: a "
                     "local cluster of --jobs workers].")(f)
    return click.option("--executor", type=click.Choice(["local", "dask"]), default="local",
                        show_default=True, is_eager=True, help="Where the work runs: local "
                        "processes, or Dask distributed (needs the dask extra).")(f)


def _workdir(study_name: str, workdir: Path | None, check: bool = True) -> Path:
    """The work directory: ``--workdir``, else ``data/<study name>``; with ``check``, refused
    (InputError naming it) when it cannot hold outputs (a file, under a file, unwritable)."""
    from dlonid.paths import check_output_dir, safe_child

    wd = workdir if workdir is not None else safe_child(Path("data"), study_name)
    return check_output_dir(wd) if check else wd


def _dataset_stage(study_name: str, workdir: Path | None, overrides: dict[str, Any]
                   ) -> tuple[Any, Path, Path, Any]:
    """What fit-maps, fit-sindy and eval-composite start from: the study (with the command
    line's overrides), the work directory, and its dataset (path and contents)."""
    from dlonid.dataset import read_dataset
    from dlonid.errors import command_hint

    study = _load_study(study_name, overrides)
    out = _workdir(study.config.name, workdir)
    path = out / "dataset.h5"
    return study, out, path, read_dataset(path, made_by=command_hint("collect", study_name,
                                                                       workdir))


def _check_storage(db: Path, stage: str, study_name: str, workdir: Path | None) -> None:
    """Refuse a corrupt Optuna database of ``stage`` before it is opened (exit 2, saying to
    delete it and re-run the stage's command)."""
    from dlonid.errors import command_hint
    from dlonid.paths import check_sqlite

    check_sqlite(db, command_hint(stage, study_name, workdir))


def _dataset_provenance(study: Any, path: Path, ds: Any, **extra: Any) -> dict:
    """Provenance of a stage that read the dataset at ``path``."""
    from dlonid.provenance import provenance

    return provenance(study.resolved(), study.config.seed, study=study.config.name,
                      dataset=str(path), dataset_config_sha256=ds.attrs.get("config_sha256", ""),
                      **extra)


# ----------------------------------------------------------------------------- collect
@cli.command()
@study_options
@seed_option
@jobs_option
@click.option("--n-trajectories", type=click.IntRange(3), help="Override collect.n_trajectories.")
@executor_options
@click.pass_context
def collect(ctx: click.Context, study_name: str, workdir: Path | None, seed: int | None,
            jobs: int | None, n_trajectories: int | None, executor: str,
            scheduler: str | None) -> None:
    """Simulate the study's DLON and write WORKDIR/dataset.h5 (schema dlonid.dataset v1).

    Each trajectory holds one terminal and drives it with a constant velocity drawn from the
    box U, filters, differentiates and downsamples (paper SIII-A). The result does not depend
    on --jobs. Finished trajectories are kept in WORKDIR/.collect-partial/, so an interrupted
    run continues when the same command is run again; the dataset appears only when complete.
    With --executor dask the same per-trajectory function runs on a Dask cluster (every
    worker needs dlonid installed); the dataset is the same, byte for byte.
    """
    from dlonid.collect import CollectJob, check_size, decimation
    from dlonid.locks import exclusive
    from dlonid.paths import check_final_paths

    study = _load_study(study_name, {"seed": seed, "collect.jobs": jobs,
                                    "collect.n_trajectories": n_trajectories})
    cfg = study.config
    out = _workdir(cfg.name, workdir)
    job = CollectJob(study.dlon, cfg.sim, cfg.collect, cfg.seed)
    decimation(cfg.sim.rate_hz, cfg.collect.sample_rate_hz)
    check_size(job, cfg.collect.jobs, str(study.path))
    check_final_paths([out / "dataset.h5", out / "collect.json"])
    with exclusive(out / ".collect.lock", "collect"):  # one collect per work directory
        _collect_locked(ctx, study, out, job, executor, scheduler)


def _collect_locked(ctx: click.Context, study: Any, out: Path, job: Any, executor: str,
                    scheduler: str | None) -> None:
    """collect's work, under the work directory's collect lock: simulate (resuming from
    ``.collect-partial``), write the dataset and collect.json."""
    from dlonid.atomic import write_json
    from dlonid.collect import collect as run_collect
    from dlonid.dataset import TrajectoryStore, write_dataset
    from dlonid.progress import progress
    from dlonid.provenance import provenance

    cfg = study.config
    store = TrajectoryStore(out / ".collect-partial", job.key()).open()
    where = (f"{cfg.collect.jobs} process(es)" if executor == "local" else
             f"Dask at {scheduler}" if scheduler else
             f"a local Dask cluster of {cfg.collect.jobs} worker(s)")
    log.info("collecting %d trajectories of %s (%s) on %s into %s",
             cfg.collect.n_trajectories, study.dlon.name, study.path, where, out)
    t0 = time.monotonic()
    with progress("collect", quiet=ctx.obj["quiet"]) as update:
        ds = run_collect(study, store, jobs=cfg.collect.jobs, progress=update,
                         attrs=provenance(study.resolved(), cfg.seed, study=cfg.name),
                         executor=executor, scheduler=scheduler)
    wall = time.monotonic() - t0
    path = out / "dataset.h5"
    write_dataset(path, ds)
    store.remove()
    write_json(out / "collect.json", {
        "dataset": str(path), "n_trajectories": ds.n_trajectories, "n_steps": ds.n_steps,
        "n_terminals": ds.n_terminals, "split_counts": [int((ds.split == s).sum())
                                                         for s in range(3)],
        "wall_time_s": round(wall, 2), "jobs": cfg.collect.jobs,
        "config_sha256": ds.attrs["config_sha256"], "seed": cfg.seed,
    })
    log.info("wrote %s: %d trajectories x %d samples at %g Hz (%.1f s)", path,
             ds.n_trajectories, ds.n_steps, ds.sample_rate_hz, wall)


# ----------------------------------------------------------------------------- fit-maps
@cli.command("fit-maps")
@study_options
@seed_option
@jobs_option
@click.option("--trials", type=click.IntRange(1), help="Override maps.n_trials (Optuna trials "
              "per network).")
@click.option("--timeout", type=FiniteFloatRange(0, min_open=True),
              help="Override maps.timeout_s (wall-time budget of the stage, s).")
@executor_options
@click.pass_context
def fit_maps(ctx: click.Context, study_name: str, workdir: Path | None, seed: int | None,
             jobs: int | None, trials: int | None, timeout: float | None, executor: str,
             scheduler: str | None) -> None:
    """Learn the output map ĥ (joint angles -> y_rel) and its inverse Ĥ; write WORKDIR/maps/.

    Reads WORKDIR/dataset.h5 (it needs the state /x). Each network is an MLP tuned by an
    Optuna study (seeded TPE, median pruning) stored in WORKDIR/maps/optuna.db: an interrupted
    run continues when re-run, and `optuna-dashboard sqlite:///WORKDIR/maps/optuna.db` shows
    it. Writes h.pt, H.pt, trajectory.csv and metrics.json (Table I rows 1-3, test split).
    With --executor dask the trials run on a Dask cluster whose workers see WORKDIR at the
    same path (a local cluster always does).
    """
    from dlonid.maps.fit import MAPS_FILES, write_maps
    from dlonid.maps.fit import fit_maps as run_fit_maps
    from dlonid.paths import check_final_paths
    from dlonid.progress import progress

    study, out, path, ds = _dataset_stage(study_name, workdir, {
        "seed": seed, "maps.jobs": jobs, "maps.n_trials": trials, "maps.timeout_s": timeout})
    cfg = study.config
    _check_storage(out / "maps" / "optuna.db", "fit-maps", study_name, workdir)
    check_final_paths(out / "maps" / name for name in MAPS_FILES)
    with progress("fit-maps trials", quiet=ctx.obj["quiet"]) as update:
        result = run_fit_maps(ds, cfg.maps, cfg.seed, out / "maps", progress=update,
                              where=str(path), executor=executor, scheduler=scheduler)
    write_maps(result, out / "maps", _dataset_provenance(study, path, ds))
    m = result.metrics
    log.info("wrote %s: ĥ %d params, %.3g m / %.3g rad; Ĥ %d params, %.3g rad; ĥ(Ĥ(y)) "
             "%.3g m / %.3g rad (test split; %d trials, %.0f s)", out / "maps" / "metrics.json",
             m["h"]["params"], m["h"]["trans_err_m"], m["h"]["rot_err_rad"], m["H"]["params"],
             m["H"]["rot_err_rad"], m["hH"]["trans_err_m"], m["hH"]["rot_err_rad"],
             m["n_trials"], m["wall_time_s"])


# ----------------------------------------------------------------------------- fit-sindy
@cli.command("fit-sindy")
@study_options
@seed_option
@click.option("--degree", type=click.IntRange(1, 4), help="Override sindy.degree (polynomial "
              "library degree on y and u).")
@click.option("--optimizer", type=click.Choice(["stlasso", "stlsq"]),
              help="Override sindy.optimizer: stlasso (the paper's least squares + lambda*L1 "
              "with minimum magnitude T) or stlsq (pysindy's STLSQ, ridge + T).")
@click.option("--trials", type=click.IntRange(1), help="Override sindy.n_trials (Optuna).")
@click.pass_context
def fit_sindy(ctx: click.Context, study_name: str, workdir: Path | None, seed: int | None,
              degree: int | None, optimizer: str | None, trials: int | None) -> None:
    """Sparse polynomial output dynamics and their rigid-body term; write WORKDIR/sindy/.

    Fits ydot = Theta(y, u) Xi with PySINDy on the training split of WORKDIR/dataset.h5;
    Optuna (TPE seeded per trial, stored in WORKDIR/sindy/optuna.db, resumed when re-run to
    the result of an uninterrupted run; one run per folder) chooses lambda and T on the
    validation one-step error of y_k+1 = y_k + dt f(y_k, u_k). Writes
    metrics.json (test-split one-step errors, rigid-body C and R^2), model.json,
    coefficients.csv, residual_coefficients.csv, rigid_body.csv, equations.txt, rollout.csv
    (one test trajectory, 11 s or the trajectory's length if shorter) and trials.csv.
    """
    from dlonid.paths import check_final_paths, make_dir, sqlite_url
    from dlonid.progress import progress
    from dlonid.sindy.fit import check_dataset
    from dlonid.sindy.fit import fit_sindy as run_fit_sindy
    from dlonid.sindy.io import SINDY_FILES, write_artifacts

    study, out, path, ds = _dataset_stage(study_name, workdir, {
        "seed": seed, "sindy.degree": degree, "sindy.optimizer": optimizer,
        "sindy.n_trials": trials})
    cfg = study.config
    sdir = out / "sindy"
    _check_storage(sdir / "optuna.db", "fit-sindy", study_name, workdir)
    check_final_paths(sdir / name for name in SINDY_FILES)
    check_dataset(ds, str(path))  # before sindy/ is made
    make_dir(sdir)
    with progress("fit-sindy trials", quiet=ctx.obj["quiet"]) as update:
        result = run_fit_sindy(ds, cfg.sindy, cfg.seed, sqlite_url(sdir / "optuna.db"),
                               progress=update, where=str(path), lock=sdir / ".lock")
    write_artifacts(result, sdir, {"provenance": _dataset_provenance(study, path, ds)})
    m = result.metrics
    log.info("wrote %s: %s degree %d, lambda %.3g, T %.3g, %d terms; one-step (test) %.3g m / "
             "%.3g rad; f_rb R^2 %.3f (trans) / %.3f (rot); %d trials", sdir / "metrics.json",
             m["optimizer"], m["degree"], m["lambda"], m["threshold"], m["n_terms"],
             m["one_step"]["trans_err_m"], m["one_step"]["rot_err_rad"],
             m["rigid_body"]["r2_trans"], m["rigid_body"]["r2_rot"], m["tuning"]["n_trials"])


# ----------------------------------------------------------------------------- eval-composite
@cli.command("eval-composite")
@study_options
@click.option("--gamma", type=FiniteFloatRange(0, 1, min_open=True),
              help="Use this gamma (sets composite.gamma_rule=fixed) instead of choosing it on "
              "the validation split.")
@click.pass_context
def eval_composite(ctx: click.Context, study_name: str, workdir: Path | None,
                   gamma: float | None) -> None:
    """Compare the output-dynamics models open loop (Table II); write WORKDIR/composite/.

    For each test trajectory: fit least squares on the first N_e samples (alpha = gamma^N_e),
    predict the next 5 s with the recorded u from the recorded y, and record each model's
    maximum translational and rotational error. Models: rigid body, least squares, the
    composite (paper form; also with alpha decaying over the window, and our residual form),
    and the fitted SINDy model when WORKDIR/sindy/ exists. gamma is chosen on the validation
    split (composite.gamma_rule). Writes metrics.json, windows.csv, error_vs_time.csv and
    gamma_sweep.csv.
    """
    from dlonid.errors import command_hint
    from dlonid.evaluate.composite import evaluate_composite
    from dlonid.evaluate.io import COMPOSITE_FILES, load_sindy, write_composite
    from dlonid.paths import check_final_paths
    from dlonid.progress import progress

    overrides = {} if gamma is None else {"composite.gamma": gamma,
                                          "composite.gamma_rule": "fixed"}
    study, out, path, ds = _dataset_stage(study_name, workdir, overrides)
    cfg = study.config
    check_final_paths(out / "composite" / name for name in COMPOSITE_FILES)
    sindy = (load_sindy(out / "sindy", ds, made_by=command_hint("fit-sindy", study_name,
                                                                workdir))
             if cfg.composite.include_sindy else None)
    t0 = time.monotonic()
    with progress("eval-composite", quiet=ctx.obj["quiet"]) as update:
        result = evaluate_composite(ds, cfg.composite, sindy=sindy, progress=update)
    mpath = write_composite(result, out / "composite", _dataset_provenance(
        study, path, ds, wall_time_s=round(time.monotonic() - t0, 3)))
    m = result.metrics()
    for name in result.models:
        log.info("  %-20s trans %.4f ± %.4f m   rot %.4f ± %.4f rad", name,
                 m[name]["trans_mean_m"], m[name]["trans_std_m"], m[name]["rot_mean_rad"],
                 m[name]["rot_std_rad"])
    log.info("wrote %s: %d test windows, N_e %d, %d steps, gamma %g (%s); composite %s both "
             "constituents in both means", mpath, m["n_windows"], m["n_e"], m["horizon_steps"],
             m["gamma"], m["gamma_rule"], "beats" if m["composite_beats_both"]
             else "does not beat")


# ----------------------------------------------------------------------------- run-install
@cli.command("run-install")
@study_options
@seed_option
@jobs_option
@click.option("--problem", "problems", multiple=True, help="Run only this problem (NAME or a "
              "path; repeatable) [default: the study's install.problems].")
@click.option("--model", "models", multiple=True,
              type=click.Choice(registry.names()),
              help="Run only this model (repeatable) [default: the study's install.models].")
@click.option("--force", is_flag=True, help="Redo runs whose file was already made with the "
              "same configuration [default: keep them; an interrupted run-install resumes].")
@executor_options
@click.pass_context
def run_install(ctx: click.Context, study_name: str, workdir: Path | None,
                seed: int | None, jobs: int | None, problems: tuple[str, ...],
                models: tuple[str, ...], force: bool, executor: str,
                scheduler: str | None) -> None:
    """Install every terminal with Install-DLON and the TM-MPC (Table III); write
    WORKDIR/install/.

    For each problem and model (rigid: alpha = 1; composite: the paper's adaptive model)
    Algorithm 1 runs in closed loop with the simulator: SELECT a terminal, grasp it, control
    it to its receptacle at F_c, mate, release, repeat. Writes one HDF5 file per run
    (<problem>.<model>.h5: y, u, held terminal, alpha, c(y), solve times, events) and
    metrics.json (finished, max and final c(y) between TMs, max over all steps, TMs, time,
    solve time median and p95, solver failures). A run that cannot finish is reported as
    not finished, not as an error.

    Each run's file is written as soon as it ends, so an interrupted run-install resumes:
    runs whose file was made with the same install configuration and problem are kept
    (--force redoes them). With --executor dask the runs go to a Dask cluster (each run is
    one task; its file is written here as it ends).
    """
    from dlonid.control.run import claiming, plan_jobs, read_metrics, run_file
    from dlonid.paths import check_final_paths

    study = _load_study(study_name, {"seed": seed, "install.jobs": jobs})
    wd = _workdir(study.config.name, workdir)
    out = wd / "install"
    job_list = plan_jobs(study, list(problems) or None, list(models) or None, workdir=wd)
    listed = None if problems or models else {j.key for j in job_list}
    read_metrics(out / "metrics.json")  # refused now if it is not ours, before any run
    check_final_paths([*(run_file(out, j.key) for j in job_list), out / "metrics.json"])
    with claiming(out, job_list):
        _install_claimed(ctx, study, out, job_list, listed, force, (executor, scheduler))


def _install_claimed(ctx: click.Context, study: Any, out: Path, job_list: list, listed: Any,
                     force: bool, where_run: tuple[str, str | None] = ("local", None)
                     ) -> None:
    """run-install's work once its runs are claimed: keep the finished ones (unless
    ``force``), run the others (each file written as it ends), merge metrics.json."""
    from dlonid.control.run import (
        finished_runs,
        install_key,
        run_file,
        run_jobs,
        update_metrics,
        write_run,
    )
    from dlonid.progress import progress
    from dlonid.provenance import provenance

    cfg = study.config
    key = install_key(study)
    kept = {} if force else finished_runs(out, key, job_list)
    if kept:
        log.info("run-install: keeping %d finished run(s) of the same configuration (%s); "
                 "--force redoes them", len(kept), ", ".join(kept))
        job_list = [j for j in job_list if j.key not in kept]
    prov = provenance(study.resolved(), cfg.seed, study=cfg.name, install_config_sha256=key)
    log.info("run-install: %d run(s) (%s) on %d process(es) into %s", len(job_list),
             ", ".join(j.key for j in job_list), cfg.install.jobs, out)

    def done(job, run) -> None:  # noqa: ANN001
        write_run(run_file(out, job.key), run, {"provenance": prov,
                                                "problem_config": job.problem.model_dump(),
                                                "artifact_sha256": job.artifact_sha256})
        m = run.metrics()
        log.info("  %-28s %s in %.1f s sim (%d TMs, %d failures): max c between %s, final "
                 "%s, max all %s; solve %s / %s ms (%.0f s wall)", job.key,
                 "installed" if run.finished else f"did not finish ({run.reason})",
                 m["time_s"] or 0.0, m["n_tms"], m["solver_failures"], m["max_c_between"],
                 m["final_c"], m["max_c_all"], m["solve_ms_median"], m["solve_ms_p95"],
                 run.wall_s)

    t0 = time.monotonic()
    with progress("run-install", quiet=ctx.obj["quiet"]) as update:
        runs = run_jobs(job_list, cfg.install.jobs, progress=update, on_result=done,
                        executor=where_run[0], scheduler=where_run[1])
    update_metrics(out / "metrics.json", key, {**kept, **runs}, listed,
                   {**prov, "wall_time_s": round(time.monotonic() - t0, 2)})
    log.info("wrote %s (%.0f s)", out / "metrics.json", time.monotonic() - t0)


# ----------------------------------------------------------------------------- calibrate
@cli.command()
@study_options
@click.option("--dlon", "dlon_name", help="Base DLON: a shipped NAME (dlonid/configs/dlon/) or a "
              "path [default: the study's].")
@click.option("--targets", "targets_file", metavar="FILE", help="Calibration settings: NAME "
              "(dlonid/configs/calibrate/) or a path: targets, search ranges, protocol.")
@click.option("--r2-trans", type=FiniteFloatRange(), help="Target translational rigid-body "
              "R² (overrides the file).")
@click.option("--r2-rot", type=FiniteFloatRange(), help="Target rotational rigid-body R².")
@click.option("--excursion", type=FiniteFloatRange(), help="Target median joint peak-to-peak, rad.")
@click.option("--trials", type=click.IntRange(1), help="Trials in total (a re-run with more "
              "continues the same study).")
@click.option("--n-trajectories", type=click.IntRange(3), help="Trajectories per trial.")
@click.option("--seed", type=click.IntRange(0, 2**32 - 1), help="Root seed of the trials' "
              "samplers and of every trial's collection [default: the file's, 0].")
@click.option("--jobs", "-j", type=click.IntRange(1, 256), help="Worker processes of each "
              "trial's collection [default: the file's, 1].")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path),
              help="Also write the calibrated DLON here (e.g. my_dlon.yaml).")
@click.pass_context
def calibrate(ctx: click.Context, study_name: str, workdir: Path | None, dlon_name: str | None,
              targets_file: str | None, r2_trans: float | None, r2_rot: float | None,
              excursion: float | None, trials: int | None, n_trajectories: int | None,
              seed: int | None, jobs: int | None, out: Path | None) -> None:
    """Search a DLON's material for target behaviour; write WORKDIR/calibrate/<name>.yaml.

    Each trial (Optuna TPE, seeded, WORKDIR/calibrate/optuna.db: re-run to resume or to add
    trials) scales the bending stiffness (and per-branch ratios), damping, drag, joint
    friction and joint limits, rejects candidates that are not stiff DLOs (perturbations of
    ±0.15 rad settle within 2 mm in 10 s) or diverge, collects a short seeded dataset of the
    study's protocol and scores the rigid-body R² of ẏ (as fit-sindy reports it) against the
    targets. Writes the best DLON (a DLON config with a header: targets, values reached, seed,
    command), metrics.json and trials.csv.
    """
    import shlex

    from dlonid.calibrate import CalibrateProblem, load_config, protocol_collect
    from dlonid.calibrate import calibrate as run_calibrate
    from dlonid.calibrate_io import calibrate_files, write_outputs
    from dlonid.config import load_dlon
    from dlonid.paths import check_final_paths
    from dlonid.progress import progress

    cfg = load_config(targets_file, {"targets.r2_trans": r2_trans, "targets.r2_rot": r2_rot,
                                     "targets.joint_excursion_rad": excursion,
                                     "n_trials": trials, "seed": seed, "protocol.jobs": jobs,
                                     "protocol.n_trajectories": n_trajectories})
    study = _load_study(study_name)
    base = load_dlon(dlon_name)[0] if dlon_name else study.dlon
    problem = CalibrateProblem(base=base, sim=study.config.sim,
                               collect=protocol_collect(study.config.collect, cfg), cfg=cfg)
    folder = _workdir(study.config.name, workdir) / "calibrate"
    # before the first trial, not after an hour of them
    check_final_paths(calibrate_files(folder, cfg.name or f"{base.name}_cal", out))
    command = (shlex.join(["dlonid", *sys.argv[1:]]) if Path(sys.argv[0]).name == "dlonid"
               else f"dlonid calibrate (called from {Path(sys.argv[0]).name})")
    log.info("calibrating %s for R² %g / %g on %d trajectories x %g s per trial, %d trials, "
             "in %s", base.name, cfg.targets.r2_trans, cfg.targets.r2_rot,
             problem.collect.n_trajectories, problem.collect.duration_s, cfg.n_trials, folder)
    with progress("calibrate trials", quiet=ctx.obj["quiet"]) as update:
        result = run_calibrate(problem, folder, progress=update)
    path = write_outputs(result, folder, command, out)
    b = result.best
    log.info("wrote %s%s: trial %d, R² %.4f / %.4f (targets %g / %g), joint excursion %.4f "
             "rad, StDLO worst %.2f mm", path, f" and {out}" if out else "", b["number"],
             b["r2_trans"], b["r2_rot"], cfg.targets.r2_trans, cfg.targets.r2_rot,
             b["joint_excursion_rad"], 1e3 * b["stdlo_worst_m"])


# ----------------------------------------------------------------------------- report
@cli.command()
@study_options
@click.option("-o", "--out", type=click.Path(dir_okay=False, path_type=Path),
              help="The page to write [default: reports/<study>/index.html]; every table is "
              "also written as <table id>.csv beside it.")
@click.option("--no-gifs", is_flag=True, help="Skip the installation animations (faster).")
def report(study_name: str, workdir: Path | None, out: Path | None, no_gifs: bool) -> None:
    """Build one self-contained HTML page of the study's results from WORKDIR's artifacts.

    Tables I-III with the paper's value beside ours in every cell, the trajectory figure, the
    SINDy coefficients (rigid-body terms highlighted) and C estimates, the gamma sweep and
    error-vs-horizon figures, each install problem from above with an animation of each run,
    and provenance. Reads only what the stages wrote (it never re-fits); a stage that has not
    run gets a "not run yet" section. Same artifacts, same bytes.
    """
    from dlonid.paths import check_final_paths, check_output_dir, safe_child
    from dlonid.report.build import build_report, write_report

    study = _load_study(study_name)
    cfg = study.config
    wd = _workdir(cfg.name, workdir, check=False)
    out = out or safe_child(Path("reports") / cfg.name, "index.html")
    check_output_dir(out.parent, "folder of --out")
    check_final_paths([out])
    log.debug("report: building the page from %s", wd)
    rep = build_report(wd, study_name, cfg.description, study.resolved(), study.path.parent,
                       workdir_option=str(workdir) if workdir else None, gifs=not no_gifs,
                       title=cfg.name)
    written = write_report(rep, out)
    log.info("wrote %s and %d CSV file(s) beside it", out, len(written) - 1)


# ----------------------------------------------------------------------------- config-hash
@cli.command("config-hash")
@study_options
@click.option("--stage", "stages", multiple=True, type=click.Choice(
    ["collect", "fit-maps", "fit-sindy", "eval-composite", "run-install"]),
    help="Only this stage (repeatable) [default: all].")
@click.option("--write-stamps", is_flag=True, help="Write WORKDIR/.stamps/<stage>.sha256, "
              "each only when its hash changed (the Makefile's stage stamps).")
def config_hash(study_name: str, workdir: Path | None, stages: tuple[str, ...],
                write_stamps: bool) -> None:
    """SHA-256 of the config part each stage reads (the Make pipeline's stamps).

    A stage re-runs under `make` exactly when its part changes: collect reads the seed, the
    DLON (its contents), sim and collect (not collect.jobs); fit-maps the seed and maps;
    fit-sindy the seed and sindy; eval-composite composite; run-install the seed, sim, install
    and the problem files (with their DLONs).
    """
    from dlonid.stamps import STAGE_NAMES, part_sha256
    from dlonid.stamps import write_stamps as run_write_stamps

    study = _load_study(study_name)
    wd = _workdir(study.config.name, workdir, check=write_stamps)
    if write_stamps:
        for name, status in run_write_stamps(study, wd).items():
            log.debug("stamp %s: %s", name, status)
            if status != "unchanged":
                log.info("stamp %s: %s", name, status)
        return
    for name in stages or STAGE_NAMES:
        click.echo(f"{name} {part_sha256(study, name)}")


# ----------------------------------------------------------------------------- config-reference
@cli.command("config-reference")
@click.option("-o", "--out", type=click.Path(dir_okay=False, path_type=Path),
              help="Write the page here (e.g. docs/configuration.md) [default: print it].")
def config_reference(out: Path | None) -> None:
    """Print (or write) the configuration reference: every key of the study, DLON, problem
    and calibration files with its type, bounds, default and description."""
    from dlonid.atomic import write_text
    from dlonid.config.reference import render
    from dlonid.paths import check_output_dir

    text = render()
    if out is None:
        click.echo(text, nl=False)
        return
    check_output_dir(out.parent, "folder of --out")
    write_text(out, text)
    log.info("wrote %s", out)


# ----------------------------------------------------------------------------- show
@cli.command()
@click.option("--study", "study_name", help="Draw this study's DLON at its collect start pose.")
@click.option("--dlon", "dlon_name", help="Draw this DLON: a shipped NAME (dlonid/configs/dlon/) "
              "or a path.")
@click.option("--problem", "problem_name", help="Draw this problem (its DLON at the start, "
              "workspace, obstacles, receptacles, goals): NAME or a path.")
@click.option("-o", "--out", type=click.Path(dir_okay=False, path_type=Path),
              help="PNG to write [default: reports/show/<name>.png].")
def show(study_name: str | None, dlon_name: str | None, problem_name: str | None,
         out: Path | None) -> None:
    """Draw a DLON (and, with --problem, its scene) from above to a PNG, to check a config."""
    import numpy as np

    from dlonid.config import load_dlon
    from dlonid.control.run import load_problem
    from dlonid.paths import check_output_dir, safe_child
    from dlonid.report.draw import save_png, top_view
    from dlonid.sim.model import sim_model
    from dlonid.sim.scene import problem_scene

    given = [n for n in (study_name, dlon_name, problem_name) if n]
    if len(given) != 1:
        raise click.UsageError("give exactly one of --study, --dlon, --problem")
    scene, r_clear = None, None
    if problem_name:
        problem, dlon, _ = load_problem(problem_name)
        model = sim_model(dlon)
        scene, r_clear = problem_scene(problem), problem.r_t + problem.r_eps
        pose, name = np.array(problem.initial_pose), problem.name
        title = f"problem {problem.name} ({dlon.name})"
    elif study_name:
        study = _load_study(study_name)
        dlon, pose = study.dlon, np.array(study.config.collect.initial_pose)
        name = study.config.name
        model = sim_model(dlon, study.config.sim)
        title = f"study {study.config.name}: DLON {dlon.name}"
    elif dlon_name:  # (exactly one of the three is given)
        dlon, _ = load_dlon(dlon_name)
        model, pose, name = sim_model(dlon), np.zeros(3), dlon.name
        title = f"DLON {dlon.name}"
    out = out or safe_child(Path("reports") / "show", f"{name}.png")
    check_output_dir(out.parent, "folder of --out")
    fig = top_view(model, pose, scene=scene, title=f"{title}: {model.n_terminals} terminals, "
                   f"{model.n_joints} joints", r_clear=r_clear)
    save_png(fig, out)
    log.info("wrote %s", out)


# ----------------------------------------------------------------------------- inspect
@cli.command()
@click.argument("path", type=click.Path(dir_okay=False, path_type=Path))
def inspect(path: Path) -> None:
    """Summarise a dataset file (any schema-v1 file, whoever wrote it)."""
    from dlonid.dataset import SPLIT_NAMES, read_dataset

    ds = read_dataset(path)
    counts = ", ".join(f"{n} {int((ds.split == i).sum())}" for i, n in enumerate(SPLIT_NAMES))
    click.echo(f"{path}: {ds.n_trajectories} trajectories x {ds.n_steps} samples at "
               f"{ds.sample_rate_hz:g} Hz ({ds.n_steps / ds.sample_rate_hz:.1f} s each)")
    click.echo(f"  terminals: {ds.n_terminals}, held: {ds.held_terminal}; splits: {counts}")
    click.echo(f"  outputs: {', '.join(ds.output_names)}")
    click.echo(f"  inputs: {', '.join(ds.input_names)}")
    click.echo("  state: " + (f"{len(ds.state_names)} columns" if ds.state_names else "none"))
    for key in ("dlonid_version", "git_commit", "created_utc", "seed", "config_sha256"):
        if key in ds.attrs:
            click.echo(f"  {key}: {ds.attrs[key]}")


def main() -> None:
    """Console entry point."""
    cli(prog_name="dlonid")


if __name__ == "__main__":
    main()
