"""Interrupts: SIGINT (Ctrl-C) and SIGTERM end a stage cleanly, never as a failure.

The CLI runs every command inside :func:`handling_signals`: SIGINT raises
``KeyboardInterrupt`` and SIGTERM raises :class:`Terminated` (a ``KeyboardInterrupt``, so every
clean-up path that handles one handles both); the CLI maps them to exit codes 130 and 143.

Native code that polls for signals itself (CasADi calls ``PyErr_CheckSignals`` inside a solve
and turns the interrupt into a ``RuntimeError`` or a ``SystemError``) runs inside
:func:`deferred`: a signal arriving there is only recorded, the native call ends as usual, and
the interrupt is raised when the block is left. :func:`is_interrupt` tells whether a caught
exception is an interrupt, :func:`raise_if_interrupted` raises one at a safe point.

Worker processes (:func:`process_pool`) ignore SIGINT, so a Ctrl-C on a terminal (sent to the
whole process group) reaches the parent alone: the parent decides, and terminates its workers.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from types import FrameType
from typing import Any

#: Exit code of an interrupted command: 128 + the signal's number.
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: handled like Ctrl-C, with exit code 143."""


_state: dict = {"signum": None, "defer": 0}


def _interrupt(signum: int) -> KeyboardInterrupt:
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def raise_if_interrupted() -> None:
    """Raise the interrupt of a signal received (KeyboardInterrupt or Terminated), if any."""
    if _state["signum"] is not None:
        raise _interrupt(_state["signum"])


def _handler(signum: int, frame: FrameType | None) -> None:
    if _state["signum"] is None:
        _state["signum"] = signum
    if not _state["defer"]:
        raise _interrupt(signum)


@contextmanager
def handling_signals() -> Iterator[None]:
    """SIGINT -> KeyboardInterrupt, SIGTERM -> Terminated, inside the block (main thread only;
    elsewhere the block runs with the handlers as they are). The previous handlers come back
    afterwards, and the record of a signal is cleared."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _state.update(signum=None, defer=0)
    old = {s: signal.signal(s, _handler) for s in EXIT_CODES}
    old_hook = sys.unraisablehook

    def quiet_interrupts(unraisable: Any) -> None:
        # an interrupt raised in a finaliser is dropped by Python but recorded here, and
        # raised at the next commit (dlonid.atomic): no "Exception ignored" traceback for it
        if not isinstance(unraisable.exc_value, KeyboardInterrupt):
            old_hook(unraisable)

    sys.unraisablehook = quiet_interrupts
    try:
        yield
    finally:
        sys.unraisablehook = old_hook
        for s, h in old.items():
            signal.signal(s, h)
        _state.update(signum=None, defer=0)


@contextmanager
def deferred() -> Iterator[None]:
    """Record signals without raising inside the block; raise the interrupt on leaving it (also
    when the block raised something else: an interrupt wins).

    Outside :func:`handling_signals` (dlonid used as a library), Python's own SIGINT handler
    is replaced by the recording one for the block (main thread only): native code such as
    fatrop or IPOPT inside CasADi was measured to swallow a KeyboardInterrupt raised in it."""
    own = (threading.current_thread() is threading.main_thread()
           and signal.getsignal(signal.SIGINT) is signal.default_int_handler)
    old = signal.signal(signal.SIGINT, _handler) if own else None
    _state["defer"] += 1
    try:
        yield
    finally:
        _state["defer"] -= 1
        if own:
            signal.signal(signal.SIGINT, old)
            signum, _state["signum"] = _state["signum"], None
            if signum is not None:
                raise KeyboardInterrupt
        elif not _state["defer"]:
            raise_if_interrupted()


def is_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` (raised by native code) carries an interrupt: a signal was received, or
    its text or context is a KeyboardInterrupt (CasADi's wording when Python's own handler ran
    during a solve)."""
    return (_state["signum"] is not None or "KeyboardInterrupt" in str(exc)
            or isinstance(exc.__context__, KeyboardInterrupt)
            or isinstance(exc.__cause__, KeyboardInterrupt))


def _exit_with(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(1)  # the stage is gone (kill -9): nothing this worker computes has a reader


def init_worker() -> None:
    """A worker's initializer: Ctrl-C is the parent's to handle (SIGINT ignored), and the
    worker ends within a second of its parent's death (a killed stage would otherwise leave
    workers blocked on the pool's queue forever, or still writing an Optuna storage that a
    re-run resumes)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_with, args=(os.getppid(),), daemon=True).start()


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and terminate the workers, without waiting for their
    tasks (an interrupted stage keeps nothing a worker was still computing)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=10)


@contextmanager
def process_pool(max_workers: int) -> Iterator[ProcessPoolExecutor]:
    """A pool of ``max_workers`` spawned processes (fresh interpreters: no forked physics
    client, BLAS or torch threads) that ignore SIGINT and end with their parent
    (:func:`init_worker`). On any exception, an interrupt above
    all, the workers are terminated (:func:`stop_pool`) before it propagates; on success the
    pool is shut down normally."""
    pool = ProcessPoolExecutor(max_workers=max_workers, mp_context=mp.get_context("spawn"),
                               initializer=init_worker)
    try:
        yield pool
    except BaseException:
        with deferred():
            stop_pool(pool)
        raise
    pool.shutdown(wait=True)
