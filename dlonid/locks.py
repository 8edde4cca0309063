"""Advisory file locks (``flock``): one stage at a time on an Optuna storage, one writer at a
time of a merged file. The lock goes with the process: a killed run holds none."""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from dlonid.errors import InputError
from dlonid.paths import make_dir


@contextmanager
def exclusive(path: Path | str, what: str, *, wait: bool = False) -> Iterator[None]:
    """Hold the lock file ``path`` (created, with its folder, if missing) inside the block.

    Parameters
    ----------
    path : the lock file, e.g. ``WORKDIR/sindy/.lock``.
    what : the command that takes it, for the refusal's message (``"fit-sindy"``).
    wait : block until the lock is free (for a short read-merge-write); otherwise another
        holder is refused at once with an :class:`~dlonid.errors.InputError` (exit 2) naming
        the lock file.
    """
    path = Path(path)
    make_dir(path.parent)
    try:  # never through a link: a lock file must not truncate or create anything elsewhere
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    except OSError as exc:
        raise InputError(f"{path}: cannot use it as a lock file ({exc.strerror}); remove it "
                         "if it is not a regular file, then re-run") from exc
    with os.fdopen(fd, "r+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as exc:
            raise InputError(f"{path.parent}: another {what} is running on this folder (it "
                             f"holds {path}); wait for it to end or give another "
                             "--workdir") from exc
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
