"""Result equality of two work directories: what "a rerun gives the same result" means here.

JSON files are compared as data without wall-time, provenance and trial-bookkeeping fields
(``IGNORED``); CSV and text files byte for byte (``trials.csv`` without its trial-number
column: a trial cut short is redone under a new number); HDF5 files dataset by dataset (arrays
bit for bit, NaN equal to NaN; ``solve_ms`` is wall time); ``.pt`` files by their tensors.
"""

from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path
from typing import Any

import numpy as np

#: JSON keys that record time, provenance (the dataset path, the jobs, the config hash, which
#: includes the jobs) or how many tries a resumed study needed.
IGNORED = re.compile(r"^(provenance|wall_time_s|wall_s|created_utc|trial_seconds_median|"
                     r"tuning_seconds|s_per_trial|validation_cache_s|new_trials|n_failed|"
                     r"best_trial|solve_ms\w*|dataset|jobs|config_sha256|"
                     r"dataset_config_sha256)$")
#: Files that are state, not results.
SKIP = re.compile(r"(^|/)(optuna\.db|\.lock|[^/]*\.lock|\.stamps/.*|trials/.*)$")


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()
                if not IGNORED.match(k) and not (k == "time_s" and isinstance(v, dict))}
    if isinstance(obj, list):
        return [_clean(v) for v in obj]
    return obj


def _first_diff(a: Any, b: Any, where: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{where}.{k} only in {'reference' if k in a else 'rerun'}"
            d = _first_diff(a[k], b[k], f"{where}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = _first_diff(x, y, f"{where}[{i}]")
            if d:
                return d
        return None
    return None if a == b else f"{where}: {str(a)[:40]} != {str(b)[:40]}"


def _json(a: Path, b: Path) -> str | None:
    try:
        x, y = json.loads(a.read_text()), json.loads(b.read_text())
    except (OSError, ValueError) as exc:
        return f"unreadable JSON ({exc})"
    return _first_diff(_clean(x), _clean(y))


def _csv_rows(p: Path) -> list[list[str]]:
    rows = list(csv.reader(io.StringIO(p.read_text())))
    if p.name == "trials.csv" and rows and rows[0] and rows[0][0] == "number":
        rows = [r[1:] for r in rows]
    return rows


def _h5(a: Path, b: Path) -> str | None:
    import h5py

    def arrays(p: Path) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        with h5py.File(p, "r") as f:
            f.visititems(lambda n, o: out.__setitem__(n, o[()]) if isinstance(
                o, h5py.Dataset) and not n.endswith("solve_ms") else None)
        return out
    try:
        x, y = arrays(a), arrays(b)
    except OSError as exc:
        return f"unreadable HDF5 ({exc})"
    if set(x) != set(y):
        return f"datasets differ: {sorted(set(x) ^ set(y))}"
    for k in sorted(x):
        u, v = x[k], y[k]
        same = (u.shape == v.shape and (np.array_equal(u, v, equal_nan=True)
                                        if u.dtype.kind in "fc" else np.array_equal(u, v)))
        if not same:
            return f"/{k} differs"
    return None


def _pt(a: Path, b: Path) -> str | None:
    import torch

    x = torch.load(a, weights_only=True)["state_dict"]
    y = torch.load(b, weights_only=True)["state_dict"]
    if set(x) != set(y):
        return "different layers"
    bad = [k for k in x if not torch.equal(x[k], y[k])]
    return f"weights {bad[0]} differ" if bad else None


def compare_file(a: Path, b: Path) -> str | None:
    """None if ``a`` (reference) and ``b`` hold the same result, else what differs."""
    if a.suffix == ".json":
        return _json(a, b)
    if a.suffix == ".h5":
        return _h5(a, b)
    if a.suffix == ".pt":
        return _pt(a, b)
    if a.suffix == ".csv":
        return None if _csv_rows(a) == _csv_rows(b) else "rows differ"
    return None if a.read_bytes() == b.read_bytes() else "bytes differ"


def result_files(root: Path, only: str = "") -> set[str]:
    """The result files under ``root/only``, relative to ``root`` (state and temporary files
    left out: :data:`SKIP`)."""
    base = root / only
    if not base.is_dir():
        return set()
    rel = (str(p.relative_to(root)) for p in base.rglob("*") if p.is_file())
    return {p for p in rel if not SKIP.search(p) and ".tmp-" not in p}


def compare_dirs(ref: Path, got: Path, only: str = "") -> str | None:
    """None if every result file under ``ref/only`` is in ``got/only`` with the same result
    (and ``got`` has no extra result files there); else the first difference."""
    base_r, base_g = ref / only, got / only
    if base_r.is_file():
        if not base_g.is_file():
            return f"{only}: missing"
        d = compare_file(base_r, base_g)
        return f"{only}: {d}" if d else None
    files_r, files_g = result_files(ref, only), result_files(got, only)
    if files_r != files_g:
        return f"files differ: missing {sorted(files_r - files_g)[:3]}, extra " \
               f"{sorted(files_g - files_r)[:3]}"
    for p in sorted(files_r):
        d = compare_file(ref / p, got / p)
        if d:
            return f"{p}: {d}"
    return None


def h5_max_diffs(a: Path, b: Path) -> dict[str, float | str]:
    """Per dataset of two HDF5 files: the largest absolute difference (NaN equal to NaN), or
    "differs" / "missing" for non-float or absent datasets; equal ones are left out."""
    import h5py

    out: dict[str, float | str] = {}
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        for k, d in fa.items():
            if not isinstance(d, h5py.Dataset) or k == "solve_ms":  # wall time
                continue
            if k not in fb:
                out[k] = "missing"
                continue
            x, y = d[()], fb[k][()]
            if np.shape(x) != np.shape(y):
                out[k] = "differs"
            elif np.asarray(x).dtype.kind == "f":
                x, y = np.asarray(x, float), np.asarray(y, float)
                same = (x == y) | (np.isnan(x) & np.isnan(y))  # equal infinities included
                finite = np.isfinite(x) & np.isfinite(y)
                if (~same & ~finite).any():
                    out[k] = "differs"  # a non-finite value where the other has another
                elif not same.all():
                    out[k] = float(np.abs(x[finite] - y[finite]).max())
            elif not np.array_equal(x, y):
                out[k] = "differs"
    return out


def main(argv: list[str] | None = None) -> int:
    """``python probes/compare.py REF GOT``: every result file of work directory REF against
    GOT (same rules as :func:`compare_dirs`); run files' arrays with their largest difference.
    Exit 0 when all equal, 1 otherwise."""
    import argparse

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("ref", type=Path)
    ap.add_argument("got", type=Path)
    ns = ap.parse_args(argv)
    mine, theirs = result_files(ns.ref), result_files(ns.got)
    files, extra = sorted(mine), sorted(theirs - mine)
    bad = 0
    for f in files:
        if not (ns.got / f).exists():
            print(f"{f}: missing", flush=True)
            bad += 1
            continue
        d = compare_file(ns.ref / f, ns.got / f)
        if d and f.endswith(".h5"):
            d = f"{d}; max |diff|: " + ", ".join(
                f"{k} {v:.2e}" if isinstance(v, float) else f"{k} {v}"
                for k, v in h5_max_diffs(ns.ref / f, ns.got / f).items())
        print(f"{f}: {d or 'equal'}")
        bad += bool(d)
    for f in extra:
        print(f"{f}: only in {ns.got}")
    return 1 if bad else 0


if __name__ == "__main__":
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    raise SystemExit(main())
