"""``dlonid robustness``: Install-DLON under a grid of sensing conditions. Parses, loads the
sweep (with the command line's overrides) and its study, calls the stage and prints its
summary."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import click

from dlonid.cli.app import cli, executor_options, jobs_option
from dlonid.models import estimators as estimator_registry
from dlonid.models import registry

log = logging.getLogger("dlonid")


def load_sweep(ref: str, overrides: dict[str, Any]) -> tuple[Any, Any]:
    """The sweep config with ``overrides`` (lists replacing the file's; empty ones left
    alone) validated as if in the file, and its study (``study:`` resolved against the
    sweep's folder)."""
    from dlonid.config import load_model, load_study, resolve_config_path
    from dlonid.config.loading import read_yaml
    from dlonid.config.robustness import RobustnessConfig

    path = resolve_config_path(ref, "robustness")
    data = read_yaml(path)
    if isinstance(data, dict):
        data = {**data, **{k: list(v) for k, v in overrides.items() if v}}
    sweep = load_model(path, RobustnessConfig, data)
    study = load_study(resolve_config_path(sweep.study, "study", base=path.parent))
    return sweep, study


def _noise_levels(ctx: click.Context, param: click.Parameter, values: tuple[str, ...]
                  ) -> tuple[dict[str, float], ...]:
    out = []
    for v in values:
        parts = v.split(",")
        try:
            pos, rot = (float(p) for p in parts)
        except ValueError:
            raise click.BadParameter(f"{v!r}: give POS_M,ROT_RAD, two numbers (e.g. "
                                     "0.0005,0.005)") from None
        out.append({"pos_std_m": pos, "rot_std_rad": rot})  # bounds: the sweep's validation
    return tuple(out)


@cli.command()
@click.option("--sweep", "sweep_name", required=True, help="Sweep config: a shipped NAME "
              "(dlonid/configs/robustness/: paper, kalman, margin, tiny) or a path.")
@click.option("--workdir", type=click.Path(file_okay=False, path_type=Path),
              help="Where the runs and tables go [default: data/robustness/<sweep name>].")
@click.option("--problem", "problems", multiple=True, help="Run only this problem "
              "(repeatable; a name or path; not another file named like one of the study's "
              "own, whose runs it would replace) [default: the sweep's].")
@click.option("--model", "models", multiple=True, type=click.Choice(registry.installable()),
              help="Run only this model (repeatable; not one that reads a fitted artifact, "
              "sindy) [default: the sweep's].")
@click.option("--estimator", "estimators", multiple=True,
              help="Run the adaptive models with only this estimator (repeatable: "
              f"{', '.join(estimator_registry.names())}) [default: the sweep's].")
@click.option("--seed", "seeds", multiple=True, type=click.IntRange(0, 2**32 - 1),
              help="Run only this seed (repeatable) [default: the sweep's].")
@click.option("--noise", "noise", multiple=True, callback=_noise_levels,
              metavar="POS_M,ROT_RAD", help="Run only this pose-noise level (repeatable), "
              "e.g. 0.0005,0.005 [default: the sweep's].")
@jobs_option
@executor_options
@click.pass_context
def robustness(ctx: click.Context, sweep_name: str, workdir: Path | None,
               problems: tuple[str, ...], models: tuple[str, ...],
               estimators: tuple[str, ...], seeds: tuple[int, ...],
               noise: tuple[dict[str, float], ...], jobs: int | None, executor: str,
               scheduler: str | None) -> None:
    """Install-DLON under realistic sensing: every problem x model x estimator x pose-noise
    level x latency x dropout rate x seed of a sweep; write WORKDIR/results.csv.

    Each grid point is one run-install run of the sweep's study (physics, planner, MPC,
    limits, release) with install.noise, install.sensing (latency in control periods,
    marker dropout rate and burst), install.estimator and the seed set by the grid; the
    estimators apply to the adaptive models only. Each run is written to WORKDIR/runs/ as it
    ends: a killed sweep continues, re-run, without redoing finished runs, and gives the same
    tables. Writes runs.csv (one row per run, its outcome class), results.csv (per model x
    estimator x condition over the problems and seeds: success rate, success meaning
    installed with max c(y) at most the sweep's target_max_c_m, with a 95 % Wilson interval;
    max c(y) over all steps and between TMs; violations; post-release violations),
    success_vs_noise.png, violation_vs_noise.png and metrics.json (where each series breaks).
    The tables are the same on any executor. `dlonid report --study <the sweep's study>`
    adds a robustness section. Format: docs/robustness.md.
    """
    from dlonid.cli.suite import suite_workdir
    from dlonid.robustness.stage import RobustnessOptions, run_robustness

    sweep, study = load_sweep(sweep_name, {"problems": problems, "models": models,
                                           "estimators": estimators, "seeds": seeds,
                                           "noise": noise})
    wd = suite_workdir(sweep.name, workdir, root="robustness")
    log.info("%s", run_robustness(study, wd, RobustnessOptions(
        quiet=ctx.obj["quiet"], workdir_arg=workdir, sweep=sweep,
        jobs=jobs or study.config.install.jobs, executor=executor,
        scheduler=scheduler)).summary())
