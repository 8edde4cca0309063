"""The ``dlonid`` command line's group, error handling and shared options, and the commands
that are not stages (config-hash, config-reference, show, inspect); the stage commands are in
:mod:`dlonid.cli.stages`. Each command parses, calls one library function and prints.

Exit codes: 0 success, 1 a failure while running, 2 bad usage or bad input, 130 interrupted
(SIGINT, Ctrl-C), 143 terminated (SIGTERM); an interrupted stage resumes when re-run.
"""

from __future__ import annotations

import logging
import signal
import sys
import traceback
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import click

from dlonid import __version__
from dlonid.errors import DlonidError, InputError
from dlonid.stages import STAGES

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
        from dlonid.interrupts import Terminated, handling_signals, is_interrupt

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
            _interrupted(ctx, isinstance(exc, Terminated))
        except Exception as exc:
            # A signal whose handler ran inside a C extension's import (matplotlib's, on a
            # first plot) comes out as that library's error, caused by the KeyboardInterrupt
            # ("ImportError: initialization failed"): still an interrupt, not a failure.
            if not is_interrupt(exc):
                raise
            cause = exc.__cause__ if isinstance(exc.__cause__, KeyboardInterrupt) \
                else exc.__context__
            _interrupted(ctx, isinstance(cause, Terminated))


def _interrupted(ctx: click.Context, term: bool) -> None:
    """Say how to resume and exit 130 (SIGINT) or 143 (SIGTERM)."""
    from dlonid.interrupts import EXIT_CODES

    click.echo(f"dlonid: interrupted{' (SIGTERM)' if term else ''}; re-run the same "
               "command to resume", err=True)
    ctx.exit(EXIT_CODES[signal.SIGTERM if term else signal.SIGINT])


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
      import          a measured log (CSV/Parquet) -> dataset.h5 (no state)
      export          any dataset -> a log in the import format
      inspect         summarise any dataset file

    and three on a suite or sweep file, whose work directory defaults to
    data/benchmark/<suite>/ or data/robustness/<sweep>/:

    \b
      generate        a suite's random DLONs and problems -> cases/
      benchmark       Install-DLON on every case x model of a suite -> results.csv
      robustness      Install-DLON under noise, latency, dropout x seeds -> results.csv

    A study is one YAML file: --study NAME means the shipped dlonid/configs/study/NAME.yaml
    ($DLONID_CONFIGS/study/NAME.yaml when that is set), anything else is a path; options given
    on the command line override it. Exit codes: 0 success, 1 a failure while running, 2 bad
    usage or input, 130 interrupted (SIGINT), 143 terminated (SIGTERM).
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
                     help="Where the stage reads inputs and writes outputs; nothing "
                     "is written outside it (a folder in it linked elsewhere is refused) "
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

    sets = click.get_current_context().meta.get("dlonid.sets", {})
    with blame_command_line(overrides, sets):
        return load_study(study_name, overrides, sets=sets)


@contextmanager
def blame_command_line(overrides: dict[str, Any] | None = None,
                       sets: dict[str, Any] | None = None) -> Iterator[None]:
    """Re-raise a ConfigError about a field the command line set (an option's ``overrides``,
    dotted key -> value, None for an option not given; ``--set`` keys) with a line saying so:
    the file it names is then not the one to fix."""
    from dlonid.errors import ConfigError

    try:
        yield
    except ConfigError as exc:
        given = [f"{k}={v}" for k, v in (overrides or {}).items()
                 if v is not None and k in str(exc)]
        given += [f"--set {k}=..." for k in (sets or {}) if k in str(exc)]
        if not given:
            raise
        raise ConfigError(f"{exc}\n  (set on the command line: " + ", ".join(given) + ")"
                          ) from exc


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

    def _describe_range(self) -> str:
        # click would print "x<=None" for a range without bounds
        if self.min is None and self.max is None:
            return "finite"
        return super()._describe_range()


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


# ----------------------------------------------------------------------------- config-hash
@cli.command("config-hash")
@study_options
@click.option("--stage", "stages", multiple=True, type=click.Choice(
    [s.name for s in STAGES if s.stamped]),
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
    """Print (or write) the configuration reference: every key of the study, DLON, problem,
    calibration, suite and robustness files with its type, bounds, default and
    description."""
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
def _file_name(path: Path, name: str) -> str:
    """The config file's stem when it is a safe name (dlonid.paths.NAME_PATTERN), else
    ``name`` (the config's own, always safe)."""
    from dlonid.paths import check_name

    try:
        return check_name(path.stem)
    except ValueError:
        return name


@cli.command()
@click.option("--study", "study_name", help="Draw this study's DLON at its collect start pose.")
@click.option("--dlon", "dlon_name", help="Draw this DLON: a shipped NAME (dlonid/configs/dlon/) "
              "or a path.")
@click.option("--problem", "problem_name", help="Draw this problem (its DLON at the start, "
              "workspace, obstacles, receptacles, goals): NAME or a path.")
@click.option("-o", "--out", type=click.Path(dir_okay=False, path_type=Path),
              help="PNG to write [default: reports/show/<name>.png; a problem's <name> is its "
    "file's].")
def show(study_name: str | None, dlon_name: str | None, problem_name: str | None,
         out: Path | None) -> None:
    """Draw a DLON (and, with --problem, its scene) from above to a PNG, to check a config.

    Soft leads (a branch's `tip`) are drawn thinner and lighter; they and any terminal drag
    (`terminal.drag`) are also listed on the terminal."""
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
        problem, dlon, path = load_problem(problem_name)
        model = sim_model(dlon)
        scene, r_clear = problem_scene(problem), problem.r_t + problem.r_eps
        # named by its file: paper3_swivel_easy and easy are both named easy inside
        pose, name = np.array(problem.initial_pose), _file_name(path, problem.name)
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
    for line in dlon.lead_summary():
        log.info("%s", line)
    save_png(fig, out)
    log.info("wrote %s", out)


# ----------------------------------------------------------------------------- inspect
@cli.command()
@click.argument("path", type=click.Path(dir_okay=False, path_type=Path))
def inspect(path: Path) -> None:
    """Summarise a dataset file (any schema-v1 file, whoever wrote it)."""
    import numpy as np

    from dlonid.dataset import SPLIT_NAMES, read_dataset

    ds = read_dataset(path)
    counts = ", ".join(f"{n} {int((ds.split == i).sum())}" for i, n in enumerate(SPLIT_NAMES))
    click.echo(f"{path}: {ds.n_trajectories} trajectories x {ds.n_steps} samples at "
               f"{ds.sample_rate_hz:g} Hz ({ds.n_steps / ds.sample_rate_hz:.1f} s each)")
    click.echo(f"  terminals: {ds.n_terminals}, held: {ds.held_terminal}; splits: {counts}")
    click.echo(f"  outputs: {', '.join(ds.output_names)}")
    click.echo(f"  inputs: {', '.join(ds.input_names)}")
    click.echo("  state: " + (f"{len(ds.state_names)} columns" if ds.state_names else "none"))
    if ds.static is not None:
        click.echo(f"  static terminals: in {int(ds.static.any(axis=1).sum())} trajectories "
                   f"(terminals {np.flatnonzero(ds.static.any(axis=0)).tolist()})")
    if ds.attrs.get("imported"):
        click.echo(f"  imported from: {ds.attrs.get('source', '?')} (SHA-256 "
                   f"{ds.attrs.get('source_sha256', '?')})")
    for key in ("dlonid_version", "git_commit", "created_utc", "seed", "config_sha256"):
        if key in ds.attrs:
            click.echo(f"  {key}: {ds.attrs[key]}")


def main() -> None:
    """Console entry point."""
    cli(prog_name="dlonid")
