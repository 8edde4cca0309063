"""Atomic file writes: every artifact is written to a temporary name beside it and renamed, so
a reader sees either the previous complete file or the new complete file, never half of one
(docs/architecture.md#atomic-writes). The temporary name is ``.<name>.tmp-<pid>``; it is removed if
writing fails."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from dlonid.errors import InputError
from dlonid.paths import make_dir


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
    try:
        yield tmp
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


def write_json(path: Path | str, obj: Any) -> None:
    """Write ``obj`` atomically as pretty, key-sorted, strict JSON (see :func:`json_safe`):
    the one JSON writer of every stage's metrics."""
    write_text(path, json.dumps(json_safe(obj), indent=2, sort_keys=True, allow_nan=False)
               + "\n")
