"""The tabular log format of ``dlonid import`` / ``dlonid export`` (docs/log-format.md): its
column names and checks (:class:`LogFormat`), and reading a CSV or Parquet file into checked
per-trajectory arrays (:func:`read_log`).

One row per sample: ``trajectory``, ``t`` (s), each terminal's pose ``x<i>, y<i>, theta<i>``
(m, rad), optionally the held terminal's commanded velocity ``vx, vy, wz`` (m/s, rad/s, world
frame), and per row the ``held`` terminal and the ``static`` ones (``"2"``, ``"1;3"`` or empty),
both constant within a trajectory. Every problem is a :class:`~dlonid.errors.DataError` naming
the data row (1-based, the header not counted) and the column.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import Field

from dlonid.config.base import Strict
from dlonid.errors import DataError

SUFFIXES = (".csv", ".parquet")


class LogFormat(Strict):
    """Column names and plausibility limits of a log (a YAML file given to ``--format``)."""

    trajectory: str = Field("trajectory", description="column of the trajectory id (any "
                            "text or number; rows of one trajectory share it)")
    t: str = Field("t", description="column of the time stamp, s (strictly increasing within "
                   "a trajectory; irregular spacing is resampled)")
    x: str = Field("x{i}", description="column of terminal i's x position, m ({i} is the "
                   "terminal index 0, 1, ...)")
    y: str = Field("y{i}", description="column of terminal i's y position, m")
    theta: str = Field("theta{i}", description="column of terminal i's heading, rad")
    u: tuple[str, str, str] = Field(("vx", "vy", "wz"), description="columns of the held "
                                    "terminal's commanded velocity (m/s, m/s, rad/s, world "
                                    "frame); when none of them is present u is the derivative "
                                    "of the held terminal's measured pose")
    held: str = Field("held", description="column of the held terminal's index (constant "
                      "within a trajectory)")
    static: str = Field("static", description="column of the static (mated, fixed to the "
                        "world) terminals' indices, separated by ';' (empty: none; constant "
                        "within a trajectory); the column may be absent")
    split: str = Field("split", description="optional column of the trajectory's split "
                       "(train, validation, test; constant within a trajectory; absent: a "
                       "seeded split by trajectory as collect makes)")
    max_gap_s: float = Field(0.1, gt=0, description="a gap between valid samples (dropped "
                             "frames, NaN poses) longer than this splits the trajectory; "
                             "shorter gaps are bridged by linear interpolation, s")
    max_abs_position_m: float = Field(10.0, gt=0, description="positions (and speeds, in "
                                      "m/s) beyond this are taken for millimetres and "
                                      "refused, m")
    max_abs_angle_rad: float = Field(4 * math.pi, gt=0, description="headings (and turn "
                                     "rates, in rad/s) beyond this are taken for degrees and "
                                     "refused, rad")
    edge_s: float = Field(0.0, ge=0, description="left out at both ends of every segment "
                          "(the zero-phase filter's end transients last about a few periods of "
                          "its cut-off), s; 0 keeps every sample (the round trip of export)")
    length_s: float | None = Field(None, gt=0, description="length of the dataset's "
                                   "trajectories: each segment is cut into pieces this long "
                                   "(null: the study's stored collect duration), s")


@dataclass(frozen=True)
class LogTrajectory:
    """One trajectory of a log, checked (rows in file order, NaN poses kept: they are gaps).

    Attributes
    ----------
    name : its id in the log, as text.
    rows : (n,) the data rows (1-based) it came from.
    t : (n,) time stamps, s, strictly increasing.
    y : (n, 3 n_t) poses, m and rad (NaN where missing).
    u : (n, 3) commanded velocity, or None (derive it from the held terminal).
    held : the held terminal; static : the static terminals.
    split : 0/1/2 (train/validation/test) from the log's split column, or None.
    """

    name: str
    rows: np.ndarray
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray | None
    held: int
    static: frozenset[int]
    split: int | None = None


def read_table(path: Path) -> pd.DataFrame:
    """The log at ``path`` as a DataFrame (CSV or Parquet by suffix); DataError if unreadable."""
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise DataError(f"{path}: a log must end in .csv or .parquet (it picks the format)")
    if not path.is_file():
        raise DataError(f"{path}: no such log file" if not path.exists() else
                        f"{path}: not a regular file (a folder, FIFO or device); give a log file")
    try:
        if path.suffix.lower() == ".csv":
            # numbers parsed by pandas' C reader; a column with text stays text (checked by
            # _numeric); empty cells and NaN are missing values
            return pd.read_csv(path, low_memory=False)
        return pd.read_parquet(path)
    except pd.errors.EmptyDataError as exc:
        raise DataError(f"{path}: the log is empty (no header, no rows)") from exc
    except (OSError, ValueError, pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: not a readable {path.suffix[1:]} log: {exc}") from exc


def _numeric(df: pd.DataFrame, col: str, where: str, allow_nan: bool) -> np.ndarray:
    """Column ``col`` as float64; text that is no number (or a missing value where none is
    allowed) refused, naming the first such row."""
    raw = df[col]
    if raw.dtype.kind in "fiub":  # parsed as numbers already: missing cells are NaN
        vals = raw.to_numpy(dtype=np.float64, na_value=np.nan)
        bad = np.isinf(vals) | (~np.isfinite(vals) if not allow_nan else False)
    else:
        vals = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=np.float64,
                                                            na_value=np.nan)
        nan = np.isnan(vals)
        blank = np.zeros(vals.size, bool)
        if nan.any():  # which of them are empty or NaN cells (gaps), not text
            cells = raw[nan].astype(str).str.strip().str.lower()
            blank[nan] = cells.isin(["", "nan", "na", "null", "none", "<na>"]).to_numpy()
        bad = np.isinf(vals) | (nan & ~blank) | (nan if not allow_nan else False)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        shown = cell_text(raw.iloc[i])
        raise DataError(f"{where}: row {i + 1}, column {col!r}: {shown} is not a finite "
                        f"number{MISSING_HINT if shown == 'a missing value' else ''}")
    return vals


#: what a refusal of a missing cell adds: where such cells come from
MISSING_HINT = (" (it may not be missing; a row cut short, as in a truncated file, has its "
                "last cells missing)")


def cell_text(cell: object) -> str:
    """A log cell as a message shows it: ``a missing value`` for an empty or NaN cell, else
    the value's repr as Python writes it (``inf``, ``'abc'``; not ``np.float64(inf)``)."""
    if cell is None or isinstance(cell, float | np.floating) and math.isnan(cell):
        return "a missing value"
    return repr(cell.item() if isinstance(cell, np.generic) else cell)


def _terminals(text: object, n_t: int, col: str, row: int, where: str) -> list[int]:
    """Terminal indices in a held/static cell ('2', '1;3', 2.0, '' -> [])."""
    s = "" if text is None or (isinstance(text, float) and math.isnan(text)) else str(text)
    out = []
    for part in s.replace(",", ";").split(";"):
        part = part.strip()
        if not part:
            continue
        try:
            v = float(part)
        except ValueError:
            v = math.nan
        if not (v == int(v) if math.isfinite(v) else False) or not 0 <= v < n_t:
            raise DataError(f"{where}: row {row}, column {col!r}: {part!r} is not a terminal "
                            f"(an index 0..{n_t - 1})")
        out.append(int(v))
    return out


def pose_columns(fmt: LogFormat, columns: list[str], where: str) -> list[str]:
    """The pose columns [x0, y0, theta0, x1, ...] present in the log (terminals counted from
    0 while ``x<i>`` exists); a missing y/theta of a terminal or no terminal 0 is refused."""
    cols: list[str] = []
    i = 0
    while fmt.x.format(i=i) in columns:
        names = [fmt.x.format(i=i), fmt.y.format(i=i), fmt.theta.format(i=i)]
        missing = [c for c in names if c not in columns]
        if missing:
            raise DataError(f"{where}: missing column {missing[0]!r} (terminal {i} has "
                            f"{names[0]!r})")
        cols += names
        i += 1
    if i < 2:
        raise DataError(f"{where}: missing column {fmt.x.format(i=i)!r}: a log needs the poses "
                        f"of at least 2 terminals ({fmt.x}, {fmt.y}, {fmt.theta} for i = 0, 1, "
                        "...)")
    return cols


def _check_units(name: str, vals: np.ndarray, limit: float, unit: str, guess: str,
                 where: str) -> None:
    if vals.size and np.nanmax(np.abs(vals), initial=0.0) > limit:
        i = int(np.nanargmax(np.abs(vals)))
        raise DataError(f"{where}: column {name!r} reaches {vals[i]:g} (row {i + 1}), beyond "
                        f"{limit:g} {unit}: the log looks like it is in {guess}; convert it to "
                        "metres and radians (or raise max_abs_position_m / max_abs_angle_rad "
                        "in --format if the values are real)")


def _roles(df: pd.DataFrame, fmt: LogFormat, idx: np.ndarray, n_t: int, where: str
           ) -> tuple[int, frozenset[int]]:
    """(held, static) of one trajectory's rows, refused when not constant or impossible."""
    held_col = df[fmt.held].to_numpy()[idx]
    static_col = (df[fmt.static].to_numpy()[idx] if fmt.static in df.columns
                  else np.full(idx.size, ""))
    roles: list[tuple[int, frozenset[int]]] = []
    for k in ([0] if (held_col == held_col[0]).all() and (static_col == static_col[0]).all()
              else range(idx.size)):  # parse each distinct row only when the cells differ
        r = int(idx[k]) + 1
        h = _terminals(held_col[k], n_t, fmt.held, r, where)
        if len(h) != 1:
            raise DataError(f"{where}: row {r}, column {fmt.held!r}: {cell_text(held_col[k])} "
                            f"is not one terminal index (0..{n_t - 1})"
                            f"{MISSING_HINT if not h else ''}")
        s = frozenset(_terminals(static_col[k], n_t, fmt.static, r, where))
        if h[0] in s:
            raise DataError(f"{where}: row {r}: terminal {h[0]} is both held and static")
        if roles and (h[0], s) != roles[0]:
            raise DataError(f"{where}: row {r}: the held/static terminals change within "
                            f"trajectory {df[fmt.trajectory].iloc[r - 1]!r} (they must be "
                            "constant in one; start a new trajectory id instead)")
        roles.append((h[0], s))
    return roles[0]


_SPLITS = {"train": 0, "validation": 1, "test": 2, "0": 0, "1": 1, "2": 2}


def _split(df: pd.DataFrame, fmt: LogFormat, rows: np.ndarray, where: str) -> int | None:
    """A trajectory's split from the optional split column (constant within it), or None."""
    if fmt.split not in df.columns:
        return None
    cells = df[fmt.split].to_numpy()[rows].astype(str)
    bad = ~np.isin(cells, list(_SPLITS)) | (cells != cells[0])
    if bad.any():
        r = int(rows[np.flatnonzero(bad)[0]]) + 1
        raise DataError(f"{where}: row {r}, column {fmt.split!r}: {cells[bad][0]!r} is not "
                        "train, validation or test, or differs within the trajectory")
    return _SPLITS[cells[0]]


def read_log(path: Path, fmt: LogFormat) -> list[LogTrajectory]:
    """Read and check a log: its columns, numbers, times, units and terminal roles.

    Raises
    ------
    DataError : empty, unreadable, a missing column, text that is no number, non-monotonic
        time, values that look like millimetres or degrees, an unknown held terminal.
    """
    where = str(path)
    df = read_table(path)
    if len(df) == 0:
        raise DataError(f"{where}: the log is empty (a header but no data rows)")
    df.columns = [str(c) for c in df.columns]
    for col in (fmt.trajectory, fmt.t, fmt.held):
        if col not in df.columns:
            raise DataError(f"{where}: missing column {col!r}")
    pcols = pose_columns(fmt, list(df.columns), where)
    n_t = len(pcols) // 3
    have_u = [c for c in fmt.u if c in df.columns]
    if have_u and len(have_u) < 3:
        raise DataError(f"{where}: missing column {next(c for c in fmt.u if c not in have_u)!r}"
                        f" (give all of {', '.join(fmt.u)} or none)")
    t = _numeric(df, fmt.t, where, allow_nan=False)
    y = np.stack([_numeric(df, c, where, allow_nan=True) for c in pcols], axis=1)
    u = (np.stack([_numeric(df, c, where, allow_nan=False) for c in fmt.u], axis=1)
         if have_u else None)
    for j, c in enumerate(pcols):
        angle = j % 3 == 2
        _check_units(c, y[:, j], fmt.max_abs_angle_rad if angle else fmt.max_abs_position_m,
                     "rad" if angle else "m", "degrees" if angle else "millimetres", where)
    for j, c in enumerate(fmt.u if u is not None else ()):
        _check_units(c, u[:, j], fmt.max_abs_angle_rad if j == 2  # type: ignore[index]
                     else fmt.max_abs_position_m, "rad/s" if j == 2 else "m/s",
                     "degrees" if j == 2 else "millimetres", where)
    ids = df[fmt.trajectory].astype(str).to_numpy()
    out = []
    for name, idx in pd.Series(np.arange(len(df))).groupby(ids, sort=False):
        rows = idx.to_numpy()
        dt = np.diff(t[rows])
        if (dt <= 0).any():
            k = int(np.flatnonzero(dt <= 0)[0])
            raise DataError(f"{where}: row {rows[k + 1] + 1}, column {fmt.t!r}: time "
                            f"{t[rows[k + 1]]:g} s is not after the previous sample's "
                            f"{t[rows[k]]:g} s (row {rows[k] + 1}) of trajectory {name!r}; "
                            "sort the log by trajectory and time, without duplicates")
        held, static = _roles(df, fmt, rows, n_t, where)
        out.append(LogTrajectory(str(name), rows + 1, t[rows], y[rows],
                                 None if u is None else u[rows], held, static,
                                 _split(df, fmt, rows, where)))
    helds = sorted({tr.held for tr in out})
    if len(helds) > 1:
        first = next(tr for tr in out if tr.held != out[0].held)
        raise DataError(f"{where}: trajectory {first.name!r} (row {first.rows[0]}) holds "
                        f"terminal {first.held}, trajectory {out[0].name!r} holds "
                        f"{out[0].held}: a dataset has one held terminal; import the "
                        "trajectories of each held terminal from a log of their own")
    return out
