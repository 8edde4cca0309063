"""``dlonid import`` and ``dlonid export``: measured logs in and out (docs/log-format.md)."""

from __future__ import annotations

import logging
from pathlib import Path

import click

from dlonid.cli.app import _load_study, _workdir, cli, study_options

log = logging.getLogger("dlonid")


def _format(path: Path | None) -> object:
    """The --format file's LogFormat (defaults without one)."""
    from dlonid.config.loading import load_model
    from dlonid.logs import LogFormat

    return LogFormat() if path is None else load_model(path, LogFormat)


@cli.command("import")
@click.argument("log_path", metavar="LOG", type=click.Path(dir_okay=False, path_type=Path))
@study_options
@click.option("--format", "format_path", type=click.Path(dir_okay=False, path_type=Path),
              help="YAML file of the log's column names and limits (docs/log-format.md) "
              "[default: the documented names].")
@click.option("--force", is_flag=True, help="Replace a dataset.h5 in the work directory "
              "that dlonid import did not make (a simulated collection).")
def import_log(log_path: Path, study_name: str, workdir: Path | None,
               format_path: Path | None, force: bool) -> None:
    """Import a measured LOG (.csv or .parquet) as WORKDIR/dataset.h5 (schema v1, no state).

    The log has one row per sample: trajectory, t (s), the terminals' poses x<i>, y<i>,
    theta<i> (m, rad), optionally the commanded vx, vy, wz of the held terminal (else u is the
    held terminal's measured velocity), the held terminal and the static ones per row. The
    samples are resampled to the study's collect.sample_rate_hz (linear interpolation of the
    unwrapped poses), filtered and differentiated as collect does, split at gaps longer than
    max_gap_s (shorter ones are bridged), cut into trajectories of the study's stored length
    and split by trajectory. The counts are printed and stored with the dataset, as are the
    log's path and SHA-256. fit-sindy and eval-composite run on the result; fit-maps needs the
    simulated state and refuses it. A bad log is refused (exit 2) naming the row and column,
    and nothing is written.
    """
    from dlonid.logs import run_import

    study = _load_study(study_name)
    result = run_import(log_path, study, _workdir(study.config.name, workdir),
                        _format(format_path), force=force)  # type: ignore[arg-type]
    log.info("%s", result.summary())


@cli.command("export")
@click.argument("dataset", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("log_path", metavar="LOG", type=click.Path(dir_okay=False, path_type=Path))
def export_log(dataset: Path, log_path: Path) -> None:
    """Write DATASET (any schema-v1 file) as LOG in the import format; LOG's suffix, .csv or
    .parquet, picks the format. `dlonid import` of the result gives the dataset back within
    the tolerances of docs/log-format.md#round-trip."""
    from dlonid.dataset import read_dataset
    from dlonid.logs import log_frame, write_log

    ds = read_dataset(dataset)
    path = write_log(log_path, log_frame(ds))
    log.info("wrote %s: %d trajectories x %d samples", path, ds.n_trajectories, ds.n_steps)
