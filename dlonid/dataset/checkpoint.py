"""A folder of finished trajectories, so an interrupted ``collect`` resumes where it stopped.

Each trajectory is one ``.npz`` written to a temporary name and renamed, so a kill at any moment
leaves only complete files. The folder carries the key (hash of everything that determines the
arrays); a folder with another key belongs to another config and is discarded.
"""

from __future__ import annotations

import json
import logging
import shutil
import zipfile
from pathlib import Path

import numpy as np

from dlonid.atomic import atomic_path, write_text
from dlonid.errors import InputError
from dlonid.paths import make_dir

log = logging.getLogger(__name__)


class TrajectoryStore:
    """Finished trajectories of one collection, keyed by the config hash."""

    def __init__(self, folder: Path, key: str) -> None:
        self.folder = Path(folder)
        self.key = key

    def open(self) -> TrajectoryStore:
        """Create the folder, or reuse it when its key matches (else discard it)."""
        key_file = self.folder / "key.json"
        if self.folder.is_symlink() or (self.folder.exists() and not self.folder.is_dir()):
            raise InputError(f"{self.folder}: expected the folder of finished trajectories "
                             "(it is where an interrupted collect resumes), found a file or a "
                             "link; move or delete it and re-run")
        if self.folder.exists():
            try:
                old = json.loads(key_file.read_text())["key"]
            except (OSError, ValueError, KeyError):
                old = None
            if old != self.key:
                log.warning("discarding %s: it belongs to another config", self.folder)
                shutil.rmtree(self.folder)
        make_dir(self.folder)
        if not key_file.exists():
            write_text(key_file, json.dumps({"key": self.key}))
        return self

    def _path(self, index: int) -> Path:
        return self.folder / f"traj_{index:06d}.npz"

    def done(self) -> set[int]:
        """Indices of the trajectories already stored."""
        out = set()
        for p in self.folder.glob("traj_*.npz"):
            try:
                out.add(int(p.stem.split("_")[1]))
            except ValueError:
                continue
        return out

    def save(self, index: int, arrays: dict[str, np.ndarray]) -> None:
        with atomic_path(self._path(index)) as tmp, open(tmp, "wb") as fh:
            # a file object: np.savez would append .npz to a name. The ignore: numpy's stub
            # types **kwds against savez's own allow_pickle: bool, which no array key names.
            np.savez(fh, **arrays)  # type: ignore[arg-type]

    def load(self, index: int) -> dict[str, np.ndarray] | None:
        """The stored arrays, or None if the file is unreadable (it is then removed)."""
        p = self._path(index)
        try:
            with np.load(p) as z:
                return {k: z[k] for k in z.files}
        except (OSError, ValueError, zipfile.BadZipFile):
            log.warning("recomputing trajectory %d: %s is unreadable", index, p)
            p.unlink(missing_ok=True)
            return None

    def remove(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)
