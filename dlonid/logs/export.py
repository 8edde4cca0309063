"""``dlonid export``: any schema-v1 dataset -> a log in the import format (docs/log-format.md),
CSV or Parquet by the file's suffix; for other tools and for the import round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from dlonid.atomic import atomic_path, write_csv
from dlonid.dataset import SPLIT_NAMES, Dataset
from dlonid.errors import InputError
from dlonid.logs.format import SUFFIXES, LogFormat
from dlonid.paths import check_final_paths, check_output_dir


def log_frame(ds: Dataset, fmt: LogFormat | None = None) -> pd.DataFrame:
    """The dataset as a log table: one row per sample, trajectories one after another.

    Columns: trajectory (the dataset index), t (s, the dataset's own time axis), the poses
    (m, rad), the commanded u (m/s, rad/s), held, static (``"1;3"``, empty for none) and split.
    ydot is not exported: the import recomputes it from the poses as collect does.
    """
    fmt = fmt or LogFormat()
    n, k = ds.n_trajectories, ds.n_steps
    cols: dict[str, np.ndarray] = {fmt.trajectory: np.repeat(np.arange(n), k),
                                   fmt.t: np.tile(ds.t.astype(float), n)}
    flat_y = ds.y.reshape(n * k, -1)
    for i in range(ds.n_terminals):
        for j, tmpl in enumerate((fmt.x, fmt.y, fmt.theta)):
            cols[tmpl.format(i=i)] = flat_y[:, 3 * i + j]
    for j, name in enumerate(fmt.u):
        cols[name] = ds.u.reshape(n * k, 3)[:, j]
    cols[fmt.held] = np.full(n * k, ds.held_terminal)
    static = [";".join(str(t) for t in sorted(ds.static_terminals(i))) for i in range(n)]
    cols[fmt.static] = np.repeat(np.array(static, dtype=object), k)
    cols[fmt.split] = np.repeat(np.array([SPLIT_NAMES[s] for s in ds.split], dtype=object), k)
    return pd.DataFrame(cols)


def write_log(path: Path, frame: pd.DataFrame) -> Path:
    """Write a log table atomically; the suffix (.csv or .parquet) picks the format."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(f"{path}: a log must end in .csv or .parquet (the suffix picks the "
                         "format)")
    check_output_dir(path.parent, "folder of the log")
    check_final_paths([path])
    try:
        if suffix == ".csv":
            write_csv(path, frame)
        else:
            with atomic_path(path) as tmp:
                frame.to_parquet(tmp, index=False)
    except (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError) as exc:
        # a folder that takes no new files (/proc, /sys, a read-only mount) passes os.access
        raise InputError(f"{path}: cannot write the log there: {exc.strerror or exc}; give a "
                         "path in a writable folder") from exc
    return path
