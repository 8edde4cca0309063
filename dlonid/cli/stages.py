"""The stage commands: each parses, builds the stage's options, calls its one library
function (:mod:`dlonid.stages`: ``run_<stage>(study, workdir, options)``) and prints the
result's summary."""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

import click

from dlonid.cli.app import (
    FiniteFloatRange,
    _load_study,
    _workdir,
    blame_command_line,
    cli,
    executor_options,
    jobs_option,
    seed_option,
    study_options,
)
from dlonid.models import registry

log = logging.getLogger("dlonid")


def _common(ctx: click.Context, study_name: str, workdir: Path | None) -> dict[str, Any]:
    """The options every stage takes (:class:`dlonid.stages.StageOptions`)."""
    return {"quiet": ctx.obj["quiet"], "study_arg": study_name, "workdir_arg": workdir}


def _print(result: Any) -> None:
    """The stage's one-line summary (a log line: ``-q`` silences it)."""
    log.info("%s", result.summary())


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
    box U (piecewise constant with collect.u_segment_s; from a per-trajectory start pose with
    collect.initial_pose_spread), filters, differentiates and downsamples (paper SIII-A),
    then runs the stiff-DLO check on the DLON for the report. The result does not depend
    on --jobs. Finished trajectories are kept in WORKDIR/.collect-partial/, so an interrupted
    run continues when the same command is run again; the dataset appears only when complete.
    With --executor dask the same per-trajectory function runs on a Dask cluster (every
    worker needs dlonid installed); the dataset is the same, byte for byte.
    """
    from dlonid.collect import CollectOptions, run_collect

    study = _load_study(study_name, {"seed": seed, "collect.jobs": jobs,
                                    "collect.n_trajectories": n_trajectories})
    _print(run_collect(study, _workdir(study.config.name, workdir), CollectOptions(
        **_common(ctx, study_name, workdir), executor=executor, scheduler=scheduler)))


# ----------------------------------------------------------------------------- fit-maps
@cli.command("fit-maps")
@study_options
@seed_option
@jobs_option
@click.option("--trials", type=click.IntRange(1), help="Override maps.n_trials (Optuna trials "
              "per network, at most 10000).")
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
    from dlonid.maps.stage import FitMapsOptions, run_fit_maps

    study = _load_study(study_name, {"seed": seed, "maps.jobs": jobs, "maps.n_trials": trials,
                                    "maps.timeout_s": timeout})
    _print(run_fit_maps(study, _workdir(study.config.name, workdir), FitMapsOptions(
        **_common(ctx, study_name, workdir), executor=executor, scheduler=scheduler)))


# ----------------------------------------------------------------------------- fit-sindy
@cli.command("fit-sindy")
@study_options
@seed_option
@click.option("--degree", type=click.IntRange(1, 4), help="Override sindy.degree (polynomial "
              "library degree on y and u).")
@click.option("--optimizer", type=click.Choice(["stlasso", "stlsq"]),
              help="Override sindy.optimizer: stlasso (the paper's least squares + lambda*L1 "
              "with minimum magnitude T) or stlsq (pysindy's STLSQ, ridge + T).")
@click.option("--trials", type=click.IntRange(1), help="Override sindy.n_trials (Optuna, at "
              "most 10000).")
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
    from dlonid.sindy.stage import FitSindyOptions, run_fit_sindy

    study = _load_study(study_name, {"seed": seed, "sindy.degree": degree,
                                    "sindy.optimizer": optimizer, "sindy.n_trials": trials})
    _print(run_fit_sindy(study, _workdir(study.config.name, workdir),
                         FitSindyOptions(**_common(ctx, study_name, workdir))))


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
    from dlonid.evaluate.stage import EvalCompositeOptions, run_eval_composite

    study = _load_study(study_name, {} if gamma is None else {
        "composite.gamma": gamma, "composite.gamma_rule": "fixed"})
    _print(run_eval_composite(study, _workdir(study.config.name, workdir),
                              EvalCompositeOptions(**_common(ctx, study_name, workdir))))


# ----------------------------------------------------------------------------- run-install
@cli.command("run-install")
@study_options
@seed_option
@jobs_option
@click.option("--problem", "problems", multiple=True, help="Run only this problem (NAME or a "
              "path; repeatable; not another file named like one of the study's own, whose "
              "runs it would replace) [default: the study's install.problems].")
@click.option("--model", "models", multiple=True,
              type=click.Choice(registry.installable()),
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
    from dlonid.control.stage import RunInstallOptions
    from dlonid.control.stage import run_install as run

    study = _load_study(study_name, {"seed": seed, "install.jobs": jobs})
    _print(run(study, _workdir(study.config.name, workdir), RunInstallOptions(
        **_common(ctx, study_name, workdir), problems=problems, models=models, force=force,
        executor=executor, scheduler=scheduler)))


# ----------------------------------------------------------------------------- calibrate
@cli.command()
@study_options
@click.option("--dlon", "dlon_name", help="Base DLON: a shipped NAME (dlonid/configs/dlon/) or a "
              "path [default: the study's].")
@click.option("--targets", "targets_file", metavar="FILE", help="Calibration settings: NAME "
              "(dlonid/configs/calibrate/) or a path: targets, search ranges, protocol.")
@click.option("--r2-trans", type=FiniteFloatRange(), help="Target translational rigid-body "
              "R² in [0, 1] (overrides the file).")
@click.option("--r2-rot", type=FiniteFloatRange(),
              help="Target rotational rigid-body R² in [0, 1].")
@click.option("--excursion", type=FiniteFloatRange(), help="Target median joint peak-to-peak, rad.")
@click.option("--trials", type=click.IntRange(1), help="Trials in total, at most 10000 (a re-run "
              "with more continues the same study).")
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
    friction and joint limits, and, if the settings give their ranges, the connector levers
    (soft leads, swivels, terminal drag and mass), rejects candidates that are not stiff DLOs
    (perturbations of ±0.15 rad settle within 2 mm in 10 s; headings are reported, and bounded
    by stdlo.tol_rad if given) or diverge, collects a short seeded dataset of the
    study's protocol and scores the rigid-body R² of ẏ (as fit-sindy reports it) against the
    targets. Writes the best DLON (a DLON config with a header: targets, values reached, seed,
    command), metrics.json and trials.csv.
    """
    import shlex

    from dlonid.calibrate import load_config
    from dlonid.calibrate_io import CalibrateOptions, run_calibrate
    from dlonid.config import load_dlon

    overrides = {"targets.r2_trans": r2_trans, "targets.r2_rot": r2_rot,
                 "targets.joint_excursion_rad": excursion, "n_trials": trials, "seed": seed,
                 "protocol.jobs": jobs, "protocol.n_trajectories": n_trajectories}
    with blame_command_line(overrides):
        settings = load_config(targets_file, overrides)
    study = _load_study(study_name)
    base = load_dlon(dlon_name)[0] if dlon_name else None
    command = (shlex.join(["dlonid", *sys.argv[1:]]) if Path(sys.argv[0]).name == "dlonid"
               else f"dlonid calibrate (called from {Path(sys.argv[0]).name})")
    # the work directory is checked by run_calibrate, after the protocol (as before)
    _print(run_calibrate(study, _workdir(study.config.name, workdir, check=False),
                         CalibrateOptions(**_common(ctx, study_name, workdir), settings=settings,
                                          dlon=base, out=out, command=command)))


# ----------------------------------------------------------------------------- report
@cli.command()
@study_options
@click.option("-o", "--out", type=click.Path(dir_okay=False, path_type=Path),
              help="The page to write [default: reports/<study>/index.html]; every table is "
              "also written as <table id>.csv beside it.")
@click.option("--no-gifs", is_flag=True, help="Skip the installation animations (faster).")
@click.option("--bench", "bench_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("bench/results"), show_default=True,
              help="Benchmark results (`make bench`, docs/formats.md#bench) to add as a "
              "section when the folder holds any.")
@click.pass_context
def report(ctx: click.Context, study_name: str, workdir: Path | None, out: Path | None,
           no_gifs: bool, bench_dir: Path) -> None:
    """Build one self-contained HTML page of the study's results from WORKDIR's artifacts.

    Tables I-III with the paper's value beside ours in every cell, the trajectory figure, the
    SINDy coefficients (rigid-body terms highlighted) and C estimates, the gamma sweep and
    error-vs-horizon figures, the regime (rigid-body R², excursion, the stiff-DLO check),
    each install problem from above with an animation of each run, a section per benchmark
    suite and robustness sweep run with this study (data/benchmark/*/ and data/robustness/*/
    beside WORKDIR), the benchmark ratios when --bench holds results, and provenance. Reads
    only what the
    stages wrote (it never re-fits); a stage that has not run gets a "not run yet" section.
    Same artifacts, same bytes.
    """
    from dlonid.report.stage import ReportOptions, run_report

    study = _load_study(study_name)
    _print(run_report(study, _workdir(study.config.name, workdir, check=False), ReportOptions(
        **_common(ctx, study_name, workdir), out=out, gifs=not no_gifs, bench=bench_dir)))
