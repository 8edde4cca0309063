"""The harness's core: a probe, its sandbox, running dlonid in it (with signals), and checks.

A sandbox is a fresh folder ``<probe dir>/sb`` holding ``cwd/`` (the commands' working
directory, with a copy of the shipped ``dlonid/configs/`` and the probe study) and, inside it,
``work/``, the work directory every command is given. Everything under ``sb`` is snapshotted
when the sandbox is made; a command may create or change files only under the directories a
probe allows (``work/`` by default), so a write outside the work directory is caught. The
commands' stdout and stderr go to ``<probe dir>/logs`` (outside the snapshot).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
#: The probe study: the smoke study, smaller (6 trajectories, tiny budgets, one install model).
PROBE_STUDY = """\
name: probe
description: the probe harness's study (smoke, smaller)
seed: 1
dlon: paper3
collect:
  n_trajectories: 6
  duration_s: 6.0
  sample_rate_hz: 30
  held_terminal: 0
  trim_s: [0.5, 1.5]
  end_margin_s: 0.5
  jobs: 1
maps:
  n_trials: 2
  max_epochs: 6
  patience: 3
  n_startup_trials: 1
  pruner_startup_trials: 1
  pruner_warmup_epochs: 2
sindy:
  n_trials: 40
composite:
  horizon_s: 2.5
install:
  problems: [tiny]
  models: [rigid]
  N_bar: 600
  max_tms: 6
"""
FINAL_ARTIFACTS = re.compile(r"(^|/)(metrics\.json|collect\.json|dataset\.h5|model\.json|"
                             r"equations\.txt|index\.html|[^/]*\.(csv|pt|png))$|"
                             r"(^|/)install/[^/]*\.h5$")


class Settings:
    """Session-wide settings, set by run.py: the interpreter that runs dlonid, a timeout."""

    python: str = sys.executable
    timeout: float = 120.0
    keep: bool = False


@dataclass
class Result:
    """A probe's verdict."""

    ok: bool
    reason: str


def passed(reason: str = "ok") -> Result:
    """A passing verdict."""
    return Result(True, reason)


def failed(reason: str) -> Result:
    """A failing verdict."""
    return Result(False, reason)


@dataclass
class Proc:
    """One finished command: its arguments, exit code (negative: killed by that signal),
    output, wall time, and whether the harness had to kill it (timeout)."""

    args: list[str]
    rc: int
    stdout: str
    stderr: str
    seconds: float
    timed_out: bool = False
    signalled: str = ""

    def error_line(self) -> str:
        """The exception line of the last traceback on stderr (or the last line)."""
        lines = [ln for ln in self.stderr.splitlines() if ln.strip()]
        hits = [ln for ln in lines if re.match(r"^[A-Za-z_][\w.]*(Error|Exception|Interrupt|"
                                               r"Exit)\b", ln)]
        return (hits or lines or [""])[-1][:160]

    def tail(self, n: int = 1) -> str:
        """The last ``n`` non-empty lines of stderr (or stdout), for reasons."""
        lines = [ln for ln in (self.stderr or self.stdout).splitlines() if ln.strip()]
        return " | ".join(lines[-n:])[:300]


@dataclass
class Probe:
    """A probe: id, group, one-line description, and ``fn(sandbox) -> Result``."""

    id: str
    group: str
    desc: str
    fn: Callable[[Sandbox], Result]
    heavy: bool = False


def _files(root: Path) -> dict[str, tuple[int, int]]:
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in filenames + [d for d in dirnames if os.path.islink(os.path.join(dirpath, d))]:
            p = os.path.join(dirpath, name)
            try:
                st = os.lstat(p)
            except OSError:
                continue
            out[os.path.relpath(p, root)] = (st.st_size, st.st_mtime_ns)
    return out


@dataclass
class Sandbox:
    """A probe's fresh folder (see the module docstring)."""

    base: Path
    allowed: list[str] = field(default_factory=lambda: ["cwd/work"])
    n_runs: int = 0

    def __post_init__(self) -> None:
        if self.base.exists():
            shutil.rmtree(self.base)
        self.root = self.base / "sb"
        self.logs = self.base / "logs"
        self.cwd = self.root / "cwd"
        self.work = self.cwd / "work"
        self.logs.mkdir(parents=True)
        shutil.copytree(REPO / "dlonid" / "configs", self.cwd / "configs")
        (self.cwd / "configs" / "study" / "probe.yaml").write_text(PROBE_STUDY)
        self.work.mkdir()
        self.rebase()

    def rebase(self) -> None:
        """Take the snapshot now (after a probe has put its inputs in place)."""
        self.before = _files(self.root)

    def allow(self, *rel: str) -> None:
        """Also allow writes under these paths (relative to ``sb``; ``cwd/...``)."""
        self.allowed += list(rel)

    def path(self, rel: str) -> Path:
        """A path inside the sandbox's cwd."""
        return self.cwd / rel

    def write(self, rel: str, text: str | bytes) -> Path:
        """Write a file under cwd (before the snapshot: call ``rebase`` after)."""
        p = self.cwd / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, bytes):
            p.write_bytes(text)
        else:
            p.write_text(text)
        return p

    def changes(self) -> tuple[list[str], list[str]]:
        """(new or changed files, files gone) since the snapshot, relative to ``sb``."""
        now = _files(self.root)
        changed = [p for p, st in now.items() if self.before.get(p) != st]
        gone = [p for p in self.before if p not in now]
        return sorted(changed), sorted(gone)

    def outside(self) -> list[str]:
        """New or changed files outside the allowed directories."""
        changed, _ = self.changes()
        return [p for p in changed if not any(p == a or p.startswith(a.rstrip("/") + "/")
                                              for a in self.allowed)]

    def popen(self, args: list[str], env: dict | None = None) -> tuple[subprocess.Popen, Path]:
        """Start ``dlonid ARGS`` in its own session (so a signal reaches the whole group)."""
        self.n_runs += 1
        log = self.logs / f"run{self.n_runs}"
        e = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
             "PYTHONUNBUFFERED": "1", "MPLBACKEND": "Agg"}
        # names resolve in the sandbox's copy of the configs (a name is never looked up in
        # the current directory: dlonid/config/resolve.py)
        e["DLONID_CONFIGS"] = str(self.cwd / "configs")
        e.update(env or {})
        cmd = [Settings.python, "-m", "dlonid.cli", *args]
        out = open(f"{log}.out", "wb")  # noqa: SIM115 - closed in finish()
        err = open(f"{log}.err", "wb")  # noqa: SIM115
        p = subprocess.Popen(cmd, cwd=self.cwd, env=e, stdout=out, stderr=err,
                             stdin=subprocess.DEVNULL, start_new_session=True)
        p._dl = (out, err, log, time.monotonic(), list(args))  # type: ignore[attr-defined]
        return p, log

    def finish(self, p: subprocess.Popen, timeout: float | None = None,
               signalled: str = "") -> Proc:
        """Wait for a started command (killing its group after ``timeout``) -> Proc."""
        out, err, log, t0, args = p._dl  # type: ignore[attr-defined]
        timed_out = False
        try:
            p.wait(timeout=Settings.timeout if timeout is None else timeout)
        except subprocess.TimeoutExpired:
            timed_out = True
            kill_group(p)
            p.wait()
        out.close()
        err.close()
        rd = lambda s: Path(f"{log}.{s}").read_bytes().decode("utf-8", "replace")  # noqa: E731
        return Proc(args, p.returncode, rd("out"), rd("err"), time.monotonic() - t0, timed_out,
                    signalled)

    def run(self, *args: str, env: dict | None = None, timeout: float | None = None) -> Proc:
        """Run ``dlonid ARGS`` to its end."""
        p, _ = self.popen(list(args), env)
        return self.finish(p, timeout)

    def run_signalled(self, args: list[str], sig: int, when: Callable[[Sandbox, Path], bool],
                      delay: float = 0.0, timeout: float | None = None,
                      group: bool | None = None, again: float | None = None) -> Proc:
        """Run ``dlonid ARGS``, send ``sig`` once ``when(sandbox, log)`` holds (+ ``delay``
        s), and wait for the end. SIGINT goes to the process group, as Ctrl-C does; other
        signals to the main process, as ``kill PID`` does; ``again``: send it once more after
        that many seconds (an impatient user). ``Proc.signalled`` is empty if the command
        ended before the signal could be sent."""
        p, log = self.popen(args)
        limit = time.monotonic() + (Settings.timeout if timeout is None else timeout)
        sent = ""
        while p.poll() is None and time.monotonic() < limit:
            if when(self, log):
                time.sleep(delay)
                if p.poll() is None:
                    to_group = sig == signal.SIGINT if group is None else group
                    (os.killpg if to_group else os.kill)(p.pid, sig)
                    sent = signal.Signals(sig).name
                    if again is not None:
                        time.sleep(again)
                        if p.poll() is None:
                            (os.killpg if to_group else os.kill)(p.pid, sig)
                            sent += " x2"
                break
            time.sleep(0.05)
        return self.finish(p, max(1.0, limit - time.monotonic()), sent)

    def cleanup(self) -> None:
        """Remove the probe's folder unless --keep."""
        if not Settings.keep:
            shutil.rmtree(self.base, ignore_errors=True)


def kill_group(p: subprocess.Popen) -> None:
    """SIGKILL a command's process group (only processes the harness started)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(p.pid, signal.SIGKILL)


# ----------------------------------------------------------------------------- "when" markers
def stderr_has(pattern: str) -> Callable[[Sandbox, Path], bool]:
    """Signal once stderr matches ``pattern`` (a regex)."""
    rx = re.compile(pattern)

    def when(sb: Sandbox, log: Path) -> bool:
        try:
            return bool(rx.search(Path(f"{log}.err").read_text(errors="replace")))
        except OSError:
            return False
    return when


def file_count(glob: str, n: int = 1) -> Callable[[Sandbox, Path], bool]:
    """Signal once at least ``n`` files match ``glob`` under the sandbox's cwd."""
    def when(sb: Sandbox, log: Path) -> bool:
        return len(list(sb.cwd.glob(glob))) >= n
    return when


def after(seconds: float) -> Callable[[Sandbox, Path], bool]:
    """Signal ``seconds`` after the command started."""
    t0: list[float] = []

    def when(sb: Sandbox, log: Path) -> bool:
        if not t0:
            t0.append(time.monotonic())
        return time.monotonic() - t0[0] >= seconds
    return when
