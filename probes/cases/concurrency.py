"""Two runs on one work dir at once: a second run of the same stage is refused (exit 2, a
message saying another run holds the folder) and the first's result is the reference's; two
different stages that share no files both succeed."""

from __future__ import annotations

import json
import time
from collections.abc import Callable

from probes.cases.common import S
from probes.checks import expect
from probes.compare import compare_dirs
from probes.harness import (
    Probe,
    Proc,
    Result,
    Sandbox,
    failed,
    file_count,
    passed,
    stderr_has,
)
from probes.refs import Refs, seed

ALL_INPUTS = ("collect", "maps", "sindy", "composite", "install")


def pair(sb: Sandbox, a: list[str], b: list[str], when: Callable) -> tuple[Proc, Proc] | str:
    """Start ``a``; once ``when`` holds start ``b`` while ``a`` runs; both finished, or why
    ``b`` could not be started in time."""
    pa, log = sb.popen(a)
    limit = time.monotonic() + 120
    while pa.poll() is None and not when(sb, log) and time.monotonic() < limit:
        time.sleep(0.05)
    if pa.poll() is not None:
        qa = sb.finish(pa)
        return f"the first run ended (exit {qa.rc}) before the second could start"
    pb, _ = sb.popen(b)
    qb = sb.finish(pb)
    return sb.finish(pa), qb


def same_stage(stage: str, args: list[str], inputs: tuple[str, ...], when: Callable,
               ref: str, only: str) -> Probe:
    """Two identical runs of a stage: the second refused, the first = the reference."""
    def fn(sb: Sandbox) -> Result:
        Refs.work(ref)
        seed(sb, *inputs)
        sb.rebase()
        got = pair(sb, args, args, when())
        if isinstance(got, str):
            return failed(got)
        qa, qb = got
        rb = expect(qb, 2, sb, mention=["running"], keep_artifacts=False)
        if not rb.ok:
            return failed(f"second run: {rb.reason}")
        ra = expect(qa, 0, sb)
        if not ra.ok:
            return failed(f"first run: {ra.reason}")
        d = compare_dirs(Refs.work(ref), sb.work, only)
        return failed(f"result differs from the reference: {d}") if d else passed(
            "second refused, first = reference")
    return Probe(f"conc-{stage}", "concurrency", f"two {stage} on one work dir: the second "
                 "is refused (exit 2), the first's result is the reference's", fn, heavy=True)


def _install_other_model(sb: Sandbox) -> Result:
    """run-install --model composite while run-install (rigid) runs: refused, or both entries
    kept in install/metrics.json (no lost update)."""
    Refs.work("install")
    sb.rebase()
    got = pair(sb, ["run-install", *S], ["run-install", *S, "--model", "composite"],
               stderr_has(r"run-install: 0/1"))
    if isinstance(got, str):
        return failed(got)
    qa, qb = got
    rb = expect(qb, (0, 2), sb, mention=["running"] if qb.rc == 2 else [],
                keep_artifacts=False)
    ra = expect(qa, 0, sb)
    if not (ra.ok and rb.ok):
        return failed(f"first: {ra.reason}; second: {rb.reason}")
    m = json.loads((sb.work / "install" / "metrics.json").read_text())
    models = sorted(m.get("tiny", {}))
    if qb.rc == 0 and models != ["composite", "rigid"]:
        return failed(f"both exit 0 but install/metrics.json holds tiny: {models} (lost update)")
    return passed(f"second exit {qb.rc}; tiny: {models}")


def _different_stages(sb: Sandbox) -> Result:
    """fit-maps and fit-sindy at once on one work dir: both exit 0 with their references."""
    Refs.work("maps")
    Refs.work("sindy")
    seed(sb, "collect")
    sb.rebase()
    got = pair(sb, ["fit-maps", *S], ["fit-sindy", *S], stderr_has(r"trials per network"))
    if isinstance(got, str):
        return failed(got)
    for q, ref, only in zip(got, ("maps", "sindy"), ("maps", "sindy"), strict=True):
        r = expect(q, 0, sb)
        if not r.ok:
            return failed(f"{q.args[0]}: {r.reason}")
        d = compare_dirs(Refs.work(ref), sb.work, only)
        if d:
            return failed(f"{q.args[0]} differs from its reference: {d}")
    return passed("both exit 0, both = reference")


def _reports(sb: Sandbox) -> Result:
    """Two reports to one page at once: the second refused or harmless; the page = reference."""
    Refs.work("report")
    seed(sb, *ALL_INPUTS)
    sb.rebase()
    args = ["report", *S, "--out", "work/report/index.html"]
    got = pair(sb, args, args, lambda s, log: time.sleep(0.8) or True)
    if isinstance(got, str):
        return failed(got)
    qa, qb = got
    for tag, q in (("first", qa), ("second", qb)):
        r = expect(q, (0, 2) if tag == "second" else 0, sb, keep_artifacts=False)
        if not r.ok:
            return failed(f"{tag}: {r.reason}")
    d = compare_dirs(Refs.work("report"), sb.work, "report")
    return failed(f"page differs from the reference: {d}") if d else passed(
        f"second exit {qb.rc}; page = reference")


def probes() -> list[Probe]:
    """The concurrency group."""
    return [
        # 40 trajectories: the probe study's 6 are done before a second process has started
        same_stage("collect", ["collect", *S, "--n-trajectories", "40"], (),
                   lambda: file_count("work/.collect-partial/traj_*.npz", 1), "collect_long",
                   ""),
        same_stage("fit-maps", ["fit-maps", *S], ("collect",),
                   lambda: stderr_has(r"trials per network"), "maps", "maps"),
        same_stage("fit-sindy", ["fit-sindy", *S], ("collect",),
                   lambda: stderr_has(r"fit-sindy trials: "), "sindy", "sindy"),
        same_stage("run-install", ["run-install", *S], (),
                   lambda: stderr_has(r"run-install: 0/1"), "install", "install"),
        Probe("conc-run-install-other-model", "concurrency", "run-install of another model "
              "while one runs: refused, or both kept in metrics.json", _install_other_model,
              heavy=True),
        Probe("conc-maps-and-sindy", "concurrency", "fit-maps and fit-sindy at once on one "
              "work dir: both succeed with their references' results", _different_stages,
              heavy=True),
        Probe("conc-report", "concurrency", "two reports to one page at once: the page is the "
              "reference's", _reports, heavy=True),
    ]
