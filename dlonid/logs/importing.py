"""``dlonid import``: a measured log (docs/log-format.md) -> ``WORKDIR/dataset.h5`` (schema v1,
no state ``/x``), with the source file's path and SHA-256 and the counts of what the import did
to the samples (:class:`~dlonid.logs.resample.Counts`) in its attributes.

:func:`import_log` is pure (checked log trajectories and the study in, a Dataset out);
:func:`run_import` reads the file, hashes it and writes the dataset atomically under the work
directory's collect lock: a bad log raises before anything is written.
"""

from __future__ import annotations

import hashlib
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dlonid.atomic import write_json
from dlonid.collect import n_stored_steps
from dlonid.config import Study
from dlonid.dataset import INPUT_NAMES, Dataset, assign_splits, output_names, write_dataset
from dlonid.errors import DataError
from dlonid.locks import exclusive
from dlonid.logs.format import LogFormat, LogTrajectory, read_log
from dlonid.logs.resample import Counts, Piece, median_step, oversampling, process_trajectory
from dlonid.paths import check_final_paths, check_output_dir
from dlonid.provenance import provenance

log = logging.getLogger(__name__)

METHOD = ("NaN poses dropped; gaps longer than max_gap_s split a trajectory, shorter ones "
          "bridged; headings unwrapped; linear interpolation of poses (zero-order hold of u) "
          "onto a uniform grid at m F_c; collect's zero-phase Butterworth and central "
          "differences at m F_c; every m-th sample kept; edge_s left out at both ends of a "
          "segment; segments cut into pieces of n_steps")


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes (read in 1 MiB blocks)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(2**20), b""):
            h.update(block)
    return h.hexdigest()


def n_piece_steps(study: Study, fmt: LogFormat) -> int:
    """Samples per dataset trajectory: ``length_s`` at F_c, else collect's stored length."""
    c = study.config.collect
    if fmt.length_s is None:
        return n_stored_steps(c)
    return int(math.floor(fmt.length_s * c.sample_rate_hz + 1e-9))


def _splits(pieces: list[Piece], fractions: tuple[float, float, float], seed: int
            ) -> tuple[np.ndarray, str]:
    """Split by source trajectory (its pieces stay together) when the log has 3 or more;
    else by piece. Returns the split and a note saying which."""
    sources = list(dict.fromkeys(p.source for p in pieces))
    if all(p.split is not None for p in pieces):
        return (np.array([p.split for p in pieces], dtype=np.int8),
                "split from the log's split column")
    if len(sources) >= 3:
        by_source = assign_splits(len(sources), fractions, seed)
        code = dict(zip(sources, by_source, strict=True))
        return (np.array([code[p.source] for p in pieces], dtype=np.int8),
                f"split by the log's {len(sources)} trajectories (their pieces together)")
    if len(pieces) < 3:
        raise DataError(f"the log gives {len(pieces)} piece(s) of the dataset's length: too "
                        "few to split into train/validation/test (need 3); import a longer "
                        "log or set a shorter length_s in --format")
    return (assign_splits(len(pieces), fractions, seed),
            f"the log has {len(sources)} trajectories: split by piece")


def import_log(trajs: list[LogTrajectory], study: Study, fmt: LogFormat,
               attrs: dict[str, Any] | None = None) -> tuple[Dataset, Counts]:
    """The dataset of a checked log: resampled to the study's F_c, filtered and
    differentiated as collect does, cut into trajectories of the dataset's length, split.

    Raises
    ------
    DataError : no piece of the dataset's length survives, or too few to split.
    """
    c = study.config.collect
    rate = float(c.sample_rate_hz)
    n_steps = n_piece_steps(study, fmt)
    if n_steps < 3:
        raise DataError(f"length_s {fmt.length_s} s gives {n_steps} samples at {rate:g} Hz; "
                        "a trajectory needs at least 3")
    step = median_step(trajs)
    m = oversampling(step, rate, c.filter)
    counts = Counts()
    pieces: list[Piece] = []
    edge = int(math.ceil(fmt.edge_s * rate - 1e-9))
    for tr in trajs:
        pieces += process_trajectory(tr, rate_hz=rate, m=m, step_s=step, n_steps=n_steps,
                                     filt=c.filter, max_gap_s=fmt.max_gap_s, counts=counts,
                                     edge=edge)
    if not pieces:
        raise DataError(f"no segment of the log is {n_steps / rate:g} s long (the dataset's "
                        f"trajectory length; {counts.segments} segments after splitting at "
                        f"{counts.gaps_split} gaps longer than {fmt.max_gap_s:g} s); set a "
                        "shorter length_s or a longer max_gap_s in --format")
    split, note = _splits(pieces, c.splits, study.config.seed)
    n_t = pieces[0].y.shape[1] // 3
    static = np.array([[t in p.static for t in range(n_t)] for p in pieces])
    ds = Dataset(
        y=np.stack([p.y for p in pieces]), ydot=np.stack([p.ydot for p in pieces]),
        u=np.stack([p.u for p in pieces]), t=np.arange(n_steps) / rate, split=split,
        n_terminals=n_t, held_terminal=pieces[0].held, sample_rate_hz=rate,
        output_names=output_names(n_t), input_names=INPUT_NAMES,
        static=static if static.any() else None,
        attrs={**(attrs or {}), "imported": True, "import_counts": counts.as_dict(),
               "import_method": METHOD, "import_oversampling": m,
               "import_log_rate_hz": round(1.0 / step, 6), "split_note": note,
               "u_source": "commanded" if trajs[0].u is not None else
               "derived: the held terminal's filtered velocity",
               "source_trajectory": [p.source for p in pieces],
               "source_t0_s": [round(p.t0, 9) for p in pieces],
               "log_format": fmt.model_dump(mode="json")},
    )
    return ds, counts


@dataclass
class ImportResult:
    """The imported dataset, its counts and where it was written."""

    dataset: Dataset
    counts: Counts
    source: Path
    wall_s: float
    path: Path | None = None

    def summary(self) -> str:
        ds, c = self.dataset, self.counts
        return (f"wrote {self.path}: {ds.n_trajectories} trajectories x {ds.n_steps} samples "
                f"at {ds.sample_rate_hz:g} Hz from {self.source} ({c.rows} rows: {c.nan_rows} "
                f"with missing poses, {c.gaps_bridged} gaps bridged, {c.gaps_split} split, "
                f"{c.segments_too_short} segments too short, {c.samples_dropped} samples "
                f"dropped; {self.wall_s:.1f} s)")


def _was_imported(path: Path) -> bool:
    """Whether the dataset file at ``path`` was written by ``dlonid import`` (False when it
    is simulated or not a readable HDF5 file)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return bool(f.attrs.get("imported", False))
    except (OSError, ValueError, TypeError):
        return False


def run_import(source: Path, study: Study, workdir: Path, fmt: LogFormat,
               force: bool = False) -> ImportResult:
    """Read, check and import the log ``source`` into ``WORKDIR/dataset.h5`` (and
    ``WORKDIR/import.json``, the counts), under the work directory's collect lock; a
    ``collect.json`` there (the record of a simulated dataset it replaces) is removed.

    Raises
    ------
    DataError : a bad log (nothing is written), or a simulated (or unreadable) dataset already
        at ``WORKDIR/dataset.h5`` and ``force`` not given: an import never silently replaces a
        collection.
    """
    t0 = time.monotonic()
    source = Path(source)
    out = check_output_dir(Path(workdir))
    check_final_paths([out / "dataset.h5", out / "import.json"])
    if (out / "dataset.h5").is_file() and not force and not _was_imported(out / "dataset.h5"):
        raise DataError(f"{out / 'dataset.h5'}: holds a dataset not made by dlonid import (a "
                        "simulated collection?); import into another --workdir, or give "
                        "--force to replace it")
    trajs = read_log(source, fmt)
    sha = file_sha256(source)
    attrs = provenance(study.resolved(), study.config.seed, study=study.config.name,
                       source=str(source.resolve()), source_sha256=sha)
    ds, counts = import_log(trajs, study, fmt, attrs)
    result = ImportResult(ds, counts, source, time.monotonic() - t0)
    with exclusive(out / ".collect.lock", "import"):
        result.path = out / "dataset.h5"
        if result.path.exists():
            log.info("replacing %s", result.path)
        write_dataset(result.path, ds)
        write_json(out / "import.json", {
            "dataset": str(result.path), "source": str(source.resolve()),
            "source_sha256": sha, "n_trajectories": ds.n_trajectories,
            "n_steps": ds.n_steps, "n_terminals": ds.n_terminals,
            "held_terminal": ds.held_terminal, "counts": counts.as_dict(),
            "split_counts": [int((ds.split == s).sum()) for s in range(3)],
            "split_note": ds.attrs["split_note"], "method": METHOD})
        stale = out / "collect.json"  # described the simulated dataset just replaced
        if stale.is_file():
            stale.unlink()
    result.wall_s = time.monotonic() - t0
    return result
