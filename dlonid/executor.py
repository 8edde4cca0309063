"""The one executor of every parallel stage (collect, fit-maps, run-install): local processes
or a Dask cluster, behind one small interface (docs/architecture.md#executors).

:func:`open_executor` yields an :class:`Executor`: ``submit`` / ``imap_unordered`` with
``concurrent.futures`` semantics, and :meth:`Executor.imap_unordered`, which runs a function
over argument tuples with a bounded number of tasks in flight and yields the results in
completion order (the caller stores each as it arrives, so an interrupt loses little).

* ``local``: ``jobs`` spawned processes (:func:`dlonid.interrupts.process_pool`: fresh
  interpreters with no inherited physics client, BLAS or torch threads; workers ignore SIGINT,
  end with their parent, and are terminated when the stage is interrupted or fails). With one
  job, or one task, the work runs in this process instead (``inline``), as it always has.
* ``dask``: the Dask cluster at ``scheduler`` (``tcp://HOST:PORT``; its workers must have
  dlonid installed and, for fit-maps and run-install, see the work directory at the same
  path), or without one a local cluster of ``jobs`` single-threaded worker processes.

What runs must be picklable: a module-level function and arguments of plain data
(dataclasses, pydantic configs, numpy arrays, paths).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, wait
from concurrent.futures import Executor as _PoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from dlonid.errors import ConfigError, RunError
from dlonid.interrupts import process_pool

#: The executors a stage can run on.
EXECUTORS = ("local", "dask")
#: How long connecting to a Dask scheduler may take (s).
DASK_CONNECT_TIMEOUT_S = 20


@dataclass(frozen=True)
class Executor:
    """Where a stage's tasks run. ``pool`` is a ``concurrent.futures`` executor (None: inline,
    in this process); ``slots`` how many tasks run at once; ``kind`` ``local`` or ``dask``;
    ``where`` a phrase for the log ("2 process(es)", "the Dask cluster at …")."""

    kind: str
    slots: int
    where: str
    pool: _PoolExecutor | None = None

    @property
    def inline(self) -> bool:
        return self.pool is None

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        """Run ``fn(*args)``; inline, it runs now (an error is raised here) and the returned
        future is done."""
        if self.pool is not None:
            return self.pool.submit(fn, *args)
        fut: Future = Future()
        fut.set_result(fn(*args))
        return fut

    def imap_unordered(self, fn: Callable[..., Any], arg_tuples: Iterable[tuple],
                       in_flight: int | None = None) -> Iterator[Any]:
        """``fn(*args)`` for each tuple, results in completion order. At most ``in_flight``
        tasks (default twice the slots) are submitted at a time; inline, each runs when its
        result is asked for. Leaving the iteration early (an interrupt, an error) cancels
        what has not started."""
        if self.pool is None:
            for args in arg_tuples:
                yield fn(*args)
            return
        limit = max(1, in_flight if in_flight is not None else 2 * self.slots)
        todo = iter(arg_tuples)
        pending: set[Future] = set()
        try:
            for args in todo:
                pending.add(self.pool.submit(fn, *args))
                if len(pending) >= limit:
                    break
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield fut.result()
                    nxt = next(todo, None)
                    if nxt is not None:
                        pending.add(self.pool.submit(fn, *nxt))
        finally:
            for fut in pending:
                fut.cancel()


@contextmanager
def open_executor(kind: str = "local", jobs: int = 1, scheduler: str | None = None,
                  n_tasks: int | None = None) -> Iterator[Executor]:
    """The executor ``kind`` with ``jobs`` workers (see the module's docstring); ``n_tasks``,
    when known, caps the local pool's size (and one task runs inline).

    Raises
    ------
    ConfigError : an unknown ``kind``, a ``scheduler`` without ``dask``, or Dask not installed.
    RunError : the Dask scheduler cannot be reached.
    """
    if kind not in EXECUTORS:
        raise ConfigError(f"unknown executor {kind!r}; choose from {', '.join(EXECUTORS)}")
    if scheduler is not None and kind != "dask":
        raise ConfigError("a Dask scheduler needs the dask executor (--executor dask)")
    if kind == "local":
        n = max(1, min(jobs, n_tasks) if n_tasks is not None else jobs)
        if n <= 1:
            yield Executor("local", 1, "this process")
            return
        with process_pool(n) as pool:  # interrupted or failed: its workers are terminated
            yield Executor("local", n, f"{n} process(es)", pool)
        return
    with _dask_executor(jobs, scheduler) as ex:
        yield ex


@contextmanager
def _dask_executor(jobs: int, scheduler: str | None) -> Iterator[Executor]:
    try:
        from distributed import Client
    except ImportError as exc:
        raise ConfigError("--executor dask needs Dask distributed: pip install "
                          "'dlonid[dask]' (or dask[distributed])") from exc
    try:
        client = (Client(scheduler, timeout=f"{DASK_CONNECT_TIMEOUT_S}s") if scheduler else
                  Client(n_workers=jobs, threads_per_worker=1, processes=True,
                         dashboard_address=None))
    except (OSError, TimeoutError) as exc:
        raise RunError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from exc
    try:
        slots = max(1, sum(client.nthreads().values()))
        where = (f"the Dask cluster at {scheduler}" if scheduler else
                 f"a local Dask cluster of {jobs} worker(s)")
        with client.get_executor() as pool:
            yield Executor("dask", slots, where, pool)
    finally:
        client.close()


def describe(kind: str, jobs: int, scheduler: str | None = None) -> str:
    """Where :func:`open_executor` runs the tasks, for a stage's log line: ``"4 process(es)"``,
    ``"Dask at tcp://..."`` or ``"a local Dask cluster of 4 worker(s)"``."""
    if kind == "local":
        return f"{jobs} process(es)"
    return f"Dask at {scheduler}" if scheduler else f"a local Dask cluster of {jobs} worker(s)"


__all__ = ["DASK_CONNECT_TIMEOUT_S", "EXECUTORS", "Executor", "describe", "open_executor"]
