"""Atomic file writes, and the one JSON and CSV writer of every stage and the report.

Every artifact is written to a temporary name beside it and renamed, so a reader sees either
the previous complete file or the new complete file, never half of one
(docs/architecture.md#atomic-writes). The temporary name is ``.<name>.tmp-<pid>``; it is removed
if writing fails.

The non-finite rule, stated once here: a NaN or ±inf is written as JSON ``null``
(:func:`json_safe`) and as an empty CSV cell (:func:`frame_csv`), as is a missing value
(``None``). Everything else is written exactly: floats as their shortest round-trip text
(``repr``) unless a table asks for a ``float_format``.
"""

from __future__ import annotations

import errno
import json
import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from dlonid.errors import InputError
from dlonid.interrupts import raise_if_interrupted
from dlonid.paths import make_dir

if TYPE_CHECKING:
    import pandas as pd


#: errno values of a folder that cannot take the file (os.access passes on /proc and /sys)
_NOT_HERE = {errno.ENOENT, errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOTDIR,
             errno.EISDIR}


@contextmanager
def atomic_path(path: Path | str) -> Iterator[Path]:
    """Yield a temporary path to write ``path``'s new contents to (by any library: h5py, torch,
    ...); on success it replaces ``path``, on an error it is deleted. Creates the folder.

    Raises
    ------
    InputError : the folder cannot be made or written, or ``path`` is a folder (the message
        names the path; nothing is written).
    """
    path = Path(path)
    make_dir(path.parent)
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise InputError(f"{path}: cannot write into {path.parent} (permission denied); give "
                         "a writable folder")
    if path.is_dir():
        raise InputError(f"{path}: is a folder where a file is to be written; remove it or "
                         "give another path")
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    if tmp.is_symlink():  # a left-over or planted link: a writer would write through it
        tmp.unlink()
    try:
        try:
            yield tmp
        except OSError as exc:  # the folder takes no new files (/proc, /sys, read-only)
            if exc.errno not in _NOT_HERE or exc.filename is None or Path(exc.filename) != tmp:
                raise
            raise InputError(f"{path}: cannot write it there ({exc.strerror}); give a path "
                             "in a writable folder") from exc
        # Python drops an exception raised in a finaliser or a weakref callback ("Exception
        # ignored in ..."), so a Ctrl-C whose handler ran there is lost but recorded: the
        # rename is where a stage commits, so an interrupt received so far stops it here.
        raise_if_interrupted()
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def write_text(path: Path | str, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_bytes(path: Path | str, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def json_safe(obj: Any) -> Any:
    """``obj`` with numpy scalars as Python numbers and non-finite floats (NaN, ±inf) as None,
    recursively (keys as strings), so that it is strict JSON."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if hasattr(obj, "item") and not isinstance(obj, (str, bytes)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json(path: Path | str, obj: Any, *, indent: int = 2, sort_keys: bool = True) -> None:
    """Write ``obj`` atomically as pretty, strict JSON (see :func:`json_safe`), keys sorted
    unless ``sort_keys`` is false: the one JSON writer of every stage's files."""
    write_text(path, json.dumps(json_safe(obj), indent=indent, sort_keys=sort_keys,
                                allow_nan=False) + "\n")


def frame_csv(frame: pd.DataFrame, float_format: str | None = None) -> str:
    """``frame`` as CSV text: a header row of its columns, no index, ``\\n`` line ends, minimal
    quoting; missing and non-finite values as empty cells. Float columns are written by
    ``float_format`` (``"%.9g"`` …) or, by default, as their shortest round-trip text; cells of an
    object column as ``str`` of the value (so an int stays an int next to a missing value)."""
    import numpy as np
    import pandas as pd

    frame = frame.copy()
    for col in frame.columns:
        s = frame[col]
        if s.dtype.kind == "f":
            frame[col] = s.where(np.isfinite(s))
        elif s.dtype == object:  # element-wise: Series.map would infer a float dtype
            frame[col] = pd.Series([json_safe(v) for v in s], index=s.index,
                                   dtype=object)
    return frame.to_csv(index=False, lineterminator="\n", na_rep="", float_format=float_format)


def write_csv(path: Path | str, frame: pd.DataFrame, float_format: str | None = None) -> None:
    """Write ``frame`` to ``path`` atomically as CSV (:func:`frame_csv`)."""
    write_text(path, frame_csv(frame, float_format))


def records_frame(rows: list[dict[str, Any]]) -> pd.DataFrame:
    """Rows (dicts) as a DataFrame of Python values (object columns), the columns being the
    union of the rows' keys in first-seen order; a key a row lacks is a missing value."""
    import pandas as pd

    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    return pd.DataFrame([[r.get(k) for k in cols] for r in rows], columns=cols, dtype=object)
