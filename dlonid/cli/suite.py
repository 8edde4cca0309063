"""The suite commands: ``dlonid generate`` (a suite's random cases as config files) and
``dlonid benchmark`` (Install-DLON on every case and model). Each parses, loads the suite and
its study, calls one stage function and prints its summary."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import click

from dlonid.cli.app import cli, executor_options, jobs_option
from dlonid.models import registry

log = logging.getLogger("dlonid")


def suite_options(f: Any) -> Any:
    """``--suite`` and ``--workdir`` of the suite commands."""
    f = click.option("--workdir", type=click.Path(file_okay=False, path_type=Path),
                     help="The suite's work directory: cases/ and the runs "
                     "[default: data/benchmark/<suite name>].")(f)
    return click.option("--suite", "suite_name", required=True, help="Suite config: a "
                        "shipped NAME (dlonid/configs/suite/: random50, tiny) or a path.")(f)


def load_suite(ref: str) -> tuple[Any, Any]:
    """The suite config and its study (``study:`` resolved against the suite's folder)."""
    from dlonid.config import load_study, resolve_config_path
    from dlonid.config.suite import load_suite_file

    path = resolve_config_path(ref, "suite")
    suite = load_suite_file(path)
    study = load_study(resolve_config_path(suite.study, "study", base=path.parent))
    return suite, study


def suite_workdir(name: str, workdir: Path | None, root: str = "benchmark") -> Path:
    """``--workdir``, else ``data/<root>/<name>`` (``data/benchmark/<suite>``), checked to
    hold outputs."""
    from dlonid.paths import check_output_dir, safe_child

    wd = workdir if workdir is not None else safe_child(Path("data") / root, name)
    return check_output_dir(wd)


def _common(ctx: click.Context, suite_name: str, workdir: Path | None) -> dict[str, Any]:
    return {"quiet": ctx.obj["quiet"], "study_arg": None, "workdir_arg": workdir}


@cli.command()
@suite_options
@jobs_option
@executor_options
@click.pass_context
def generate(ctx: click.Context, suite_name: str, workdir: Path | None, jobs: int | None,
             executor: str, scheduler: str | None) -> None:
    """Draw a suite's random DLONs and problems into WORKDIR/cases/ as config files.

    Case i comes from the seed [suite seed, i] alone, so the same suite config gives the
    same files byte for byte, whatever --jobs or --executor. Each DLON (3-6 terminals,
    branches from the junction and part-way along others, material scaled from the base
    DLON) must keep its branches apart at rest and pass the stiff-DLO check; each problem
    (the rest shape moved, turned and bent; receptacles beside the goals; optional
    narrowings and walls) must pass run-install's problem checks. Writes <case>.dlon.yaml,
    <case>.problem.yaml (view one with `dlonid show --problem FILE`) and the manifest
    suite.yaml. An interrupted generate continues from WORKDIR/cases/.partial/.
    """
    from dlonid.generate.stage import GenerateOptions, run_generate

    suite, study = load_suite(suite_name)
    log.info("%s", run_generate(study, suite_workdir(suite.name, workdir), GenerateOptions(
        **_common(ctx, suite_name, workdir), suite=suite, jobs=jobs or 1, executor=executor,
        scheduler=scheduler)).summary())
@cli.command()
@suite_options
@jobs_option
@click.option("--model", "models", multiple=True, type=click.Choice(registry.installable()),
              help="Run only this model (repeatable; not one that reads a fitted artifact, "
              "sindy: it is fitted to one DLON) [default: the suite's models].")
@click.option("--cases", "n_cases", type=click.IntRange(1), help="Only the suite's first N "
              "cases (a partial benchmark; the tables count them) [default: all].")
@executor_options
@click.pass_context
def benchmark(ctx: click.Context, suite_name: str, workdir: Path | None, jobs: int | None,
              models: tuple[str, ...], n_cases: int | None, executor: str,
              scheduler: str | None) -> None:
    """Run Install-DLON on every case x model of a suite; write WORKDIR/results.csv.

    Generates the cases first when WORKDIR/cases/ does not hold them (as `dlonid generate`).
    Each run uses the suite's study (physics, install, planner and MPC settings, seed) with
    the case's DLON and problem, exactly as run-install runs a problem, and is written to
    WORKDIR/runs/<case>.<model>.h5 as it ends: a killed benchmark continues, re-run, without
    redoing finished runs. Writes runs.csv (one row per run, its outcome class), results.csv
    (per model: success rate with a 95 % Wilson interval, max c(y) quantiles, TMs, time to
    install; the same on any executor), timing.csv (wall and solve times, measured) and
    metrics.json. `dlonid report --study <the suite's study>` adds a benchmark section.
    """
    from dlonid.benchmark.stage import BenchmarkOptions, run_benchmark

    suite, study = load_suite(suite_name)
    log.info("%s", run_benchmark(study, suite_workdir(suite.name, workdir), BenchmarkOptions(
        **_common(ctx, suite_name, workdir), suite=suite, models=models,
        jobs=jobs or study.config.install.jobs, n_cases=n_cases,
        executor=executor, scheduler=scheduler)).summary())
