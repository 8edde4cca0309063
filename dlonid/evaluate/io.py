"""Writing evaluation artifacts: CSV and JSON through :mod:`dlonid.atomic` (each to a temporary
name and renamed)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from dlonid.atomic import records_frame, write_csv, write_json
from dlonid.paths import check_final_paths

#: The files eval-composite writes into ``WORKDIR/composite`` (metrics.json last).
COMPOSITE_FILES = ("windows.csv", "error_vs_time.csv", "gamma_sweep.csv", "metrics.json")


def write_composite(result: Any, out_dir: Path, provenance: dict[str, Any]) -> Path:
    """Write an eval-composite result into ``out_dir``: windows.csv (per-window errors),
    error_vs_time.csv, gamma_sweep.csv, then metrics.json (last, so its presence means the
    stage is complete). Returns the metrics path."""
    out_dir = Path(out_dir)
    check_final_paths(out_dir / name for name in COMPOSITE_FILES)
    write_csv(out_dir / "windows.csv", records_frame(result.window_rows()))
    write_csv(out_dir / "error_vs_time.csv", records_frame(result.time_rows()))
    write_csv(out_dir / "gamma_sweep.csv", records_frame(result.sweep))
    metrics = {**result.metrics(), "provenance": provenance}
    path = out_dir / "metrics.json"
    write_json(path, metrics)
    return path


def load_sindy(sindy_dir: Path, ds: Any = None, made_by: str = "dlonid fit-sindy"
               ) -> Any | None:
    """The fitted SINDy model of ``fit-sindy`` (an object with ``predict_ydot(y, u)``), or None
    with a log line when ``sindy_dir`` has no finished fit (``metrics.json`` is written last).

    Raises
    ------
    DataError : the model was fitted on outputs or a held terminal other than ``ds``'s (a stale
        artifact: re-run ``dlonid fit-sindy``), or its file is unreadable.
    """
    import logging

    from dlonid.errors import DataError

    log = logging.getLogger("dlonid")
    sindy_dir = Path(sindy_dir)
    if not (sindy_dir / "metrics.json").is_file():
        log.info("no finished fit in %s: the SINDy row is skipped (make it with "
                 "`dlonid fit-sindy`)", sindy_dir)
        return None
    from dlonid.sindy import load_model

    model = load_model(sindy_dir, made_by=made_by)
    if ds is not None and (tuple(model.output_names) != tuple(ds.output_names)
                           or int(model.held_terminal) != int(ds.held_terminal)):
        raise DataError(f"{sindy_dir}: the SINDy model was fitted on outputs "
                        f"{list(model.output_names)} with terminal {model.held_terminal} held, "
                        f"the dataset has {list(ds.output_names)} with {ds.held_terminal} held; "
                        f"re-fit it with `{made_by}`")
    return model
