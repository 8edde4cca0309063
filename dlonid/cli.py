"""The ``dlonid`` command line: each command parses, calls one library function and writes.

Exit codes: 0 success, 1 a failure while running, 2 bad usage or bad input, 130 interrupted.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from dlonid import __version__
from dlonid.errors import DlonidError, InputError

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


class DlonidGroup(click.Group):
    """Maps dlonid's errors to one clear message and an exit code (traceback with ``-v``)."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except DlonidError as exc:
            verbose = bool(ctx.obj and ctx.obj.get("verbose"))
            if verbose:
                traceback.print_exc(file=sys.stderr)
            kind = "error" if isinstance(exc, InputError) else "failed"
            click.echo(f"dlonid: {kind}: {exc}", err=True)
            ctx.exit(exc.exit_code)
        except KeyboardInterrupt:
            click.echo("dlonid: interrupted; re-run the same command to resume", err=True)
            ctx.exit(130)


@click.group(cls=DlonidGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="dlonid")
@click.option("-v", "--verbose", count=True, help="More output; tracebacks on errors.")
@click.option("-q", "--quiet", is_flag=True, help="Only warnings and errors.")
@click.pass_context
def cli(ctx: click.Context, verbose: int, quiet: bool) -> None:
    """dlonid: system identification and adaptive MPC of deformable linear object networks.

    Reproduces Toner et al. as a pipeline of stages, each reading and writing a work
    directory (default data/<study>):

    \b
      collect         PyBullet simulation -> dataset.h5
      show            draw a DLON (and a problem) from above, to check a config

    A study is one YAML file: --study NAME means configs/study/NAME.yaml; options given on
    the command line override it.
    """
    ctx.ensure_object(dict)
    ctx.obj.update(verbose=verbose, quiet=quiet)
    _configure_logging(verbose, quiet)


# ----------------------------------------------------------------------------- shared options
def study_options(f: Callable) -> Callable:
    """``--study`` and ``--workdir``, shared by every stage command."""
    f = click.option("--workdir", type=click.Path(file_okay=False, path_type=Path),
                     help="Where the stage reads inputs and writes outputs "
                     "[default: data/<study name>].")(f)
    f = click.option("--study", "study_name", default="paper", show_default=True,
                     help="Study config: NAME (configs/study/NAME.yaml) or a path.")(f)
    return f


seed_option = click.option("--seed", type=click.IntRange(0, 2**32 - 1),
                           help="Root seed [default: the study's].")
jobs_option = click.option("--jobs", "-j", type=click.IntRange(1, 256),
                           help="Worker processes [default: the study's].")


def _workdir(study_name: str, workdir: Path | None) -> Path:
    return workdir if workdir is not None else Path("data") / study_name


def _write_json(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")
    os.replace(tmp, path)


# ----------------------------------------------------------------------------- collect
@cli.command()
@study_options
@seed_option
@jobs_option
@click.option("--n-trajectories", type=click.IntRange(3), help="Override collect.n_trajectories.")
@click.pass_context
def collect(ctx: click.Context, study_name: str, workdir: Path | None, seed: int | None,
            jobs: int | None, n_trajectories: int | None) -> None:
    """Simulate the study's DLON and write WORKDIR/dataset.h5 (schema dlonid.dataset v1).

    Each trajectory holds one terminal and drives it with a constant velocity drawn from the
    box U, filters, differentiates and downsamples (paper SIII-A). The result does not depend
    on --jobs. Finished trajectories are kept in WORKDIR/.collect-partial/, so an interrupted
    run continues when the same command is run again; the dataset appears only when complete.
    """
    from dlonid.collect import CollectJob
    from dlonid.collect import collect as run_collect
    from dlonid.config import load_study
    from dlonid.dataset import TrajectoryStore, write_dataset
    from dlonid.progress import progress
    from dlonid.provenance import provenance

    study = load_study(study_name, {"seed": seed, "collect.jobs": jobs,
                                    "collect.n_trajectories": n_trajectories})
    cfg = study.config
    out = _workdir(cfg.name, workdir)
    job = CollectJob(study.dlon, cfg.sim, cfg.collect, cfg.seed)
    store = TrajectoryStore(out / ".collect-partial", job.key()).open()
    log.info("collecting %d trajectories of %s (%s) on %d process(es) into %s",
             cfg.collect.n_trajectories, study.dlon.name, study.path, cfg.collect.jobs, out)
    t0 = time.monotonic()
    with progress("collect", quiet=ctx.obj["quiet"]) as update:
        ds = run_collect(study, store, jobs=cfg.collect.jobs, progress=update,
                         attrs=provenance(study.resolved(), cfg.seed, study=cfg.name))
    wall = time.monotonic() - t0
    path = out / "dataset.h5"
    write_dataset(path, ds)
    store.remove()
    _write_json(out / "collect.json", {
        "dataset": str(path), "n_trajectories": ds.n_trajectories, "n_steps": ds.n_steps,
        "n_terminals": ds.n_terminals, "split_counts": [int((ds.split == s).sum())
                                                         for s in range(3)],
        "wall_time_s": round(wall, 2), "jobs": cfg.collect.jobs,
        "config_sha256": ds.attrs["config_sha256"], "seed": cfg.seed,
    })
    log.info("wrote %s: %d trajectories x %d samples at %g Hz (%.1f s)", path,
             ds.n_trajectories, ds.n_steps, ds.sample_rate_hz, wall)


# ----------------------------------------------------------------------------- show
@cli.command()
@click.option("--study", "study_name", help="Draw this study's DLON at its collect start pose.")
@click.option("--dlon", "dlon_name", help="Draw this DLON: NAME (configs/dlon/NAME.yaml) or "
              "a path.")
@click.option("--problem", "problem_name", help="Draw this problem (its DLON at the start, "
              "workspace, obstacles, receptacles, goals): NAME or a path.")
@click.option("-o", "--out", type=click.Path(dir_okay=False, path_type=Path),
              help="PNG to write [default: reports/show/<name>.png].")
def show(study_name: str | None, dlon_name: str | None, problem_name: str | None,
         out: Path | None) -> None:
    """Draw a DLON (and, with --problem, its scene) from above to a PNG, to check a config."""
    import numpy as np

    from dlonid.config import (
        ProblemConfig,
        load_dlon,
        load_model,
        load_study,
        resolve_config_path,
    )
    from dlonid.report.draw import save_png, top_view
    from dlonid.sim.model import build_model
    from dlonid.sim.scene import check_problem, problem_scene

    given = [n for n in (study_name, dlon_name, problem_name) if n]
    if len(given) != 1:
        raise click.UsageError("give exactly one of --study, --dlon, --problem")
    scene, r_clear = None, None
    if problem_name:
        ppath = resolve_config_path(problem_name, "problems")
        problem = load_model(ppath, ProblemConfig)
        dlon, _ = load_dlon(problem.dlon, base=ppath.parent)
        model = build_model(dlon, 1 / 240)
        check_problem(problem, model, str(ppath))
        scene, r_clear = problem_scene(problem), problem.r_t + problem.r_eps
        pose, name = np.array(problem.initial_pose), problem.name
        title = f"problem {problem.name} ({dlon.name})"
    elif study_name:
        study = load_study(study_name)
        dlon, pose, name = study.dlon, np.array(study.config.collect.initial_pose), study_name
        model = build_model(dlon, 1 / study.config.sim.rate_hz)
        title = f"study {study.config.name}: DLON {dlon.name}"
    else:
        dlon, _ = load_dlon(dlon_name)
        model, pose, name = build_model(dlon, 1 / 240), np.zeros(3), dlon.name
        title = f"DLON {dlon.name}"
    out = out or Path("reports") / "show" / f"{name}.png"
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
