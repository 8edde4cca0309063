"""Progress on long work: a rich bar on a terminal, plain log lines otherwise."""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

log = logging.getLogger("dlonid")


@contextmanager
def progress(description: str, *, quiet: bool = False) -> Iterator[Callable[[int, int], None]]:
    """Yield ``update(done, total)``; draws a bar on a TTY, else logs every 10 %."""
    if not quiet and sys.stderr.isatty():
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        with Progress("[progress.description]{task.description}", BarColumn(),
                      MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
                      transient=False) as bar:
            task = bar.add_task(description, total=None)

            def draw(done: int, total: int) -> None:
                bar.update(task, completed=done, total=total)

            yield draw
        return
    state = {"next": 0.0, "t0": time.monotonic()}

    def update(done: int, total: int) -> None:
        frac = done / total if total else 1.0
        if frac >= state["next"] or done == total:
            el = time.monotonic() - state["t0"]
            log.info("%s: %d/%d (%.0f%%, %.0f s)", description, done, total, 100 * frac, el)
            state["next"] = frac + 0.1

    yield update
