"""The pipeline's stages, one list, and the shape every stage's entry point has.

Every stage is one library function of one shape::

    run_<stage>(study: Study, workdir: Path, options: <Stage>Options) -> <Stage>Result

* ``study`` is the loaded study (:func:`dlonid.config.load_study`), with the command line's
  config overrides (``--seed``, ``--jobs``, ``--trials``, ``--set`` ...) already applied: they
  are settings of the study and are validated, and recorded in provenance, like the file.
* ``workdir`` is the work directory the stage reads its inputs from and writes its artifacts
  into (``data/<study>`` on the command line).
* ``options`` is a small frozen dataclass of what is not a study setting: where the work runs
  (``executor``, ``scheduler``), what to run (``problems``, ``models``), ``force``, ``quiet``
  (no progress lines), and how the command line named the study and the work directory
  (``study_arg``, ``workdir_arg``: the commands that error messages and the report suggest).
* The result holds what was computed; ``result.write(workdir)`` writes the stage's artifacts
  atomically (:mod:`dlonid.atomic`, the finished-marker ``artifact`` last) and
  ``result.summary()`` is the one line the CLI prints. The entry point checks every output
  path before it starts, takes the stage's locks, computes (resume state such as
  ``.collect-partial/`` and ``optuna.db`` is written as it goes), and calls ``write`` itself,
  inside the locks: calling it is running the stage, exactly as the command does.

The pure computations (:func:`dlonid.collect.collect`, :func:`dlonid.maps.fit.fit_maps`, ...)
take configs and arrays and write nothing; the entry points are the stages' edges.

To add a stage: write its module with ``<Stage>Options``, ``<Stage>Result`` (``write``,
``summary``) and ``run_<stage>``, add one :class:`Stage` line to :data:`STAGES`, and one click
command in :mod:`dlonid.cli` that builds the options and calls it. ``tests/test_stages.py``
checks every listed stage's shape.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class StageResult(Protocol):
    """What every stage's entry point returns."""

    def write(self, workdir: Path) -> Any:
        """Write the stage's artifacts into ``workdir`` (atomically, the artifact last)."""

    def summary(self) -> str:
        """One line for the command line: what was written and the headline numbers."""


@dataclass(frozen=True)
class Stage:
    """One pipeline stage: its command, its finished-marker file, its entry point.

    Attributes
    ----------
    name : the stage's name (Make stamps, the report's provenance table).
    command : its ``dlonid`` command.
    artifact : the file it writes last, relative to the work directory (the report's is
        relative to the folder of ``--out``, default ``reports/<study>/``).
    entry : ``"module:function"`` of its ``run_<stage>``, imported on first use (so this list
        imports no stage).
    options : ``"module:class"`` of its options.
    stamped : whether ``make`` re-runs it by a config stamp (``dlonid config-hash``);
        calibrate (run by hand) and the report (a Make target of its own) are not.
    """

    name: str
    command: str
    artifact: str
    entry: str
    options: str
    stamped: bool = True

    def run_function(self) -> Any:
        """The entry point ``run_<stage>``."""
        return _load(self.entry)

    def options_type(self) -> type:
        """The options dataclass."""
        return _load(self.options)


def _load(ref: str) -> Any:
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


#: Every stage, in pipeline order.
STAGES: tuple[Stage, ...] = (
    Stage("collect", "collect", "dataset.h5",
          "dlonid.collect:run_collect", "dlonid.collect:CollectOptions"),
    Stage("fit-maps", "fit-maps", "maps/metrics.json",
          "dlonid.maps.stage:run_fit_maps", "dlonid.maps.stage:FitMapsOptions"),
    Stage("fit-sindy", "fit-sindy", "sindy/metrics.json",
          "dlonid.sindy.stage:run_fit_sindy", "dlonid.sindy.stage:FitSindyOptions"),
    Stage("eval-composite", "eval-composite", "composite/metrics.json",
          "dlonid.evaluate.stage:run_eval_composite",
          "dlonid.evaluate.stage:EvalCompositeOptions"),
    Stage("run-install", "run-install", "install/metrics.json",
          "dlonid.control.stage:run_install", "dlonid.control.stage:RunInstallOptions"),
    Stage("calibrate", "calibrate", "calibrate/metrics.json",
          "dlonid.calibrate_io:run_calibrate", "dlonid.calibrate_io:CalibrateOptions",
          stamped=False),
    Stage("report", "report", "index.html",
          "dlonid.report.stage:run_report", "dlonid.report.stage:ReportOptions",
          stamped=False),
    # the suite commands: their work directory is data/benchmark/<suite>, the study the
    # suite's (docs/benchmark.md)
    Stage("generate", "generate", "cases/suite.yaml",
          "dlonid.generate.stage:run_generate", "dlonid.generate.stage:GenerateOptions",
          stamped=False),
    Stage("benchmark", "benchmark", "metrics.json",
          "dlonid.benchmark.stage:run_benchmark", "dlonid.benchmark.stage:BenchmarkOptions",
          stamped=False),
    # a sweep of run-install runs under sensing conditions: data/robustness/<sweep>
    Stage("robustness", "robustness", "metrics.json",
          "dlonid.robustness.stage:run_robustness",
          "dlonid.robustness.stage:RobustnessOptions", stamped=False),
)


def get(name: str) -> Stage:
    """The stage called ``name`` (KeyError listing them)."""
    for s in STAGES:
        if s.name == name:
            return s
    raise KeyError(f"unknown stage {name!r}; stages: {', '.join(s.name for s in STAGES)}")


@dataclass(frozen=True)
class StageOptions:
    """What every stage's options hold.

    Attributes
    ----------
    quiet : no progress lines (``-q``).
    study_arg : the study as the command line named it (``--study``), for the commands that
        messages suggest [default: the study's name].
    workdir_arg : the ``--workdir`` given, repeated in those commands (None: not given).
    """

    quiet: bool = False
    study_arg: str | None = None
    workdir_arg: Path | None = None

    def hint(self, stage: str, study: Any) -> str:
        """The command that (re)makes ``stage``'s outputs (:func:`dlonid.errors.command_hint`)."""
        from dlonid.errors import command_hint

        return command_hint(stage, self.study_arg or study.config.name, self.workdir_arg)


@dataclass(frozen=True)
class ExecutorOptions(StageOptions):
    """The options of a stage whose work goes through the executor
    (:func:`dlonid.executor.open_executor`).

    Attributes
    ----------
    executor, scheduler : where the work goes: ``local`` processes, or ``dask`` (a local
        cluster, or the one at ``scheduler``).
    """

    executor: str = "local"
    scheduler: str | None = None


@dataclass(frozen=True)
class PoolOptions(ExecutorOptions):
    """:class:`ExecutorOptions` of a suite command that sets its own worker count (the study
    stages take theirs from the study).

    Attributes
    ----------
    jobs : work items at once (results do not depend on it).
    """

    jobs: int = 1

    def where(self) -> Any:
        """The :class:`dlonid.benchmark.runs.Where` of these options."""
        from dlonid.benchmark.runs import Where

        return Where(self.jobs, self.executor, self.scheduler, self.quiet)


__all__ = ["STAGES", "ExecutorOptions", "PoolOptions", "Stage", "StageOptions",
           "StageResult", "get"]
