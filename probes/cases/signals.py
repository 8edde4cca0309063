"""Interrupts and kills: SIGINT (Ctrl-C, to the process group) must exit 130 and SIGTERM 143
(or die by SIGTERM), without a traceback, leaving no temp file and no final artifact; SIGKILL
leaves what it leaves. In every case the same command run again must exit 0 with the result of
an uninterrupted run (the reference), and no Optuna trial may stay RUNNING."""

from __future__ import annotations

import shutil
import signal
import sqlite3
from collections.abc import Callable
from pathlib import Path

from probes.cases.common import S
from probes.checks import expect
from probes.compare import compare_dirs
from probes.harness import (
    Probe,
    Proc,
    Result,
    Sandbox,
    after,
    failed,
    file_count,
    passed,
    stderr_has,
)
from probes.refs import Refs, seed

#: Exit codes: 130 / 143, or death by that signal (what a shell also shows as 130 / 143).
CODES = {signal.SIGINT: {130, -2}, signal.SIGTERM: {143, -15}, signal.SIGKILL: {-9}}
#: stage -> (args, reference, output to compare, inputs, when to signal (a factory), final
#: artifact).
STAGES: dict[str, tuple] = {
    "collect": (["collect", *S], "collect", "", (),
                lambda: file_count("work/.collect-partial/traj_*.npz", 2), "dataset.h5"),
    "fit-maps": (["fit-maps", *S], "maps", "maps", ("collect",),
                 lambda: stderr_has(r"trial 0: val loss"), "maps/metrics.json"),
    "fit-sindy": (["fit-sindy", *S], "sindy", "sindy", ("collect",),
                  lambda: stderr_has(r"fit-sindy trials: ([5-9]|[1-3]\d)/40"),
                  "sindy/metrics.json"),
    "eval-composite": (["eval-composite", *S], "composite", "composite", ("collect", "sindy"),
                       lambda: stderr_has(r"eval-composite: [1-9]\d*/"),
                       "composite/metrics.json"),
    "run-install": (["run-install", *S], "install", "install", (),
                    lambda: stderr_has(r"run-install: 0/1"), "install/metrics.json"),
    "report": (["report", *S, "--out", "work/report/index.html"], "report", "report",
               ("collect", "maps", "sindy", "composite", "install"), lambda: after(1.5),
               "report/index.html"),
}


def running_trials(work: Path) -> int:
    """Optuna trials left RUNNING in the work dir's databases."""
    n = 0
    for db in work.glob("*/optuna.db"):
        with sqlite3.connect(db) as c:
            try:
                n += c.execute("select count(*) from trials where state = 'RUNNING'").fetchone()[0]
            except sqlite3.DatabaseError:
                continue
    return n


def judge_interrupted(sb: Sandbox, p: Proc, sig: int, final: str) -> Result | None:
    """The interrupted command: signalled, the expected exit, no traceback, no temp file or
    final artifact left (SIGKILL: only that it was killed). None: no objection."""
    if not p.signalled:
        return failed(f"finished (exit {p.rc}) before the signal could be sent")
    if p.rc not in CODES[sig]:
        return failed(f"{p.signalled} gave exit {p.rc}, expected "
                      f"{'/'.join(map(str, sorted(CODES[sig])))}: {p.tail()[:160]}")
    if sig == signal.SIGKILL:
        return None
    if "Traceback (most recent call last)" in p.stderr:
        return failed(f"{p.signalled} (exit {p.rc}): a traceback on stderr: {p.error_line()}")
    tmp = [str(x.relative_to(sb.work)) for x in sb.work.rglob("*.tmp-*")]
    if tmp:
        return failed(f"{p.signalled} left temp files: {', '.join(tmp[:3])}")
    if (sb.work / final).exists():
        return failed(f"{p.signalled} (exit {p.rc}) but {final} was written")
    return None


def judge_rerun(sb: Sandbox, q: Proc, ref: str, only: str) -> Result:
    """The rerun: exit 0 and the reference's result; no RUNNING trial left (every problem
    found is reported)."""
    r = expect(q, 0, sb)
    if not r.ok:
        return failed(f"rerun: {r.reason}")
    problems = []
    d = compare_dirs(Refs.work(ref), sb.work, only)
    if d:
        problems.append(f"rerun differs from an uninterrupted run: {d}")
    n = running_trials(sb.work)
    if n:
        problems.append(f"{n} Optuna trial(s) left RUNNING after the rerun")
    return failed("; ".join(problems)) if problems else passed(
        "interrupted, resumed, same result")


def interrupt(stage: str, sig: int, tag: str = "", delay: float = 0.0,
              when: Callable | None = None, args: list[str] | None = None,
              again: float | None = None, desc: str = "") -> Probe:
    """Signal ``stage`` once it is under way, check that, rerun it, compare with the reference."""
    base_args, ref, only, inputs, marker, final = STAGES[stage]
    args = args or base_args
    name = {signal.SIGINT: "sigint", signal.SIGTERM: "sigterm", signal.SIGKILL: "kill9"}[sig]

    def fn(sb: Sandbox) -> Result:
        Refs.work(ref)
        seed(sb, *inputs)
        sb.rebase()
        p = sb.run_signalled(args, sig, when or marker(), delay=delay, again=again)
        bad = judge_interrupted(sb, p, sig, final)
        if bad is None and sb.outside():
            bad = failed(f"wrote outside the work dir: {sb.outside()[:3]}")
        if bad:
            return bad
        return judge_rerun(sb, sb.run(*args), ref, only)
    what = desc or f"{signal.Signals(sig).name} during {stage}"
    return Probe(f"sig-{stage}-{name}{tag}", "signals", f"{what}: clean exit, rerun = "
                 "uninterrupted run", fn, heavy=True)


def _install_sweep(sb: Sandbox) -> Result:
    """Ctrl-C at 12 points of run-install's MPC loop (a solve is a few ms of each step, so one
    SIGINT rarely lands in CasADi): every one must exit 130 without a traceback and leave no
    run file or metrics (a run that swallowed the interrupt is kept as finished); then the
    rerun must equal the reference."""
    args = STAGES["run-install"][0]
    Refs.work("install")
    sb.rebase()
    late = 0
    for i in range(12):
        delay = 0.1 + 0.2 * i
        p = sb.run_signalled(args, signal.SIGINT, stderr_has(r"run-install: 0/1"), delay=delay)
        ended = (p.rc == 0 and not p.signalled) or (p.signalled and p.rc in CODES[
            signal.SIGINT] and "Traceback (most recent call last)" not in p.stderr)
        if ended and (sb.work / "install/metrics.json").exists():
            # The run ended (and wrote its results) before the signal was sent or took effect:
            # no swallowed interrupt as long as what was kept is the uninterrupted result.
            d = compare_dirs(Refs.work("install"), sb.work, "install")
            if d:
                return failed(f"Ctrl-C {delay:.1f} s into the loop (exit {p.rc}) kept a result "
                              f"that differs from an uninterrupted run: {d}")
            late += 1
            shutil.rmtree(sb.work / "install")
            continue
        bad = judge_interrupted(sb, p, signal.SIGINT, "install/metrics.json")
        if bad:
            return failed(f"Ctrl-C {delay:.1f} s into the loop: {bad.reason}")
        for f in (sb.work / "install").glob("*.h5"):
            return failed(f"Ctrl-C {delay:.1f} s into the loop (exit {p.rc}) left {f.name}")
    r = judge_rerun(sb, sb.run(*args), "install", "install")
    if r.ok and late:
        return passed(f"{r.reason} ({late} of 12 signals came after the run had ended; what "
                      "it kept equals the uninterrupted run)")
    return r


def probes() -> list[Probe]:
    """The signals group."""
    out = []
    for stage in STAGES:
        out += [interrupt(stage, signal.SIGINT), interrupt(stage, signal.SIGTERM),
                interrupt(stage, signal.SIGKILL)]
    out.append(Probe("sig-run-install-sigint-sweep", "signals", "Ctrl-C at 12 points of "
                     "run-install's MPC loop: always exit 130, nothing kept; rerun = "
                     "uninterrupted run", _install_sweep, heavy=True))
    out += [
        interrupt("collect", signal.SIGINT, "-jobs2", args=["collect", *S, "--jobs", "2"],
                  desc="Ctrl-C during collect --jobs 2 (workers get it too)"),
        interrupt("fit-maps", signal.SIGINT, "-jobs2", args=["fit-maps", *S, "--jobs", "2"],
                  when=stderr_has(r"trials per network"), delay=1.0,
                  desc="Ctrl-C during fit-maps --jobs 2 (workers get it too)"),
        interrupt("collect", signal.SIGINT, "-twice", again=0.15,
                  desc="Ctrl-C twice during collect"),
        interrupt("fit-sindy", signal.SIGINT, "-twice", again=0.1,
                  desc="Ctrl-C twice during fit-sindy"),
    ]
    return out
