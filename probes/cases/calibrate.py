"""`dlonid calibrate`: bad targets and settings are exit 2 naming what is wrong; hostile names
and paths stay inside the work directory; Ctrl-C, SIGTERM and kill -9 during a tiny
calibration leave a state whose re-run ends with the result of an uninterrupted run."""

from __future__ import annotations

import csv
import io
import json
import re
import signal
from pathlib import Path
from typing import Any

from probes.cases.common import dump, load
from probes.cases.signals import CODES
from probes.checks import cli, expect
from probes.harness import Probe, Result, Sandbox, failed, passed, stderr_has

#: The shipped tiny calibration (dlonid/configs/calibrate/tiny.yaml: 2 trials of seconds).
TINY: dict[str, Any] = load("calibrate/tiny.yaml")
C = ["calibrate", "--study", "probe"]
#: Keys whose values depend on the clock or the command line, not on the result.
VOLATILE = re.compile(r"^(seconds\w*|trial_seconds_median|command|created_utc|date|n_failed|"
                      r"new_trials|provenance|wall\w*)$")


def _targets(sb: Sandbox, data: Any = None, text: str | bytes | None = None) -> None:
    sb.write("t.yaml", text if text is not None else dump(TINY if data is None else data))


def _with(**change: Any) -> dict[str, Any]:
    d = json.loads(json.dumps(TINY))
    for dotted, v in change.items():
        *parents, leaf = dotted.split("__")
        node = d
        for p in parents:
            node = node[p]
        node[leaf] = v
    return d


def _usage() -> list[Probe]:
    T = [*C, "--targets", "t.yaml", "--workdir", "work"]
    cases = [
        ("r2-trans-above-1", ["--r2-trans", "1.5", "--r2-rot", "0.4"], "r2_trans", None),
        ("r2-rot-negative", ["--r2-trans", "0.9", "--r2-rot", "-0.1"], "r2_rot", None),
        ("r2-nan", ["--r2-trans", "nan", "--r2-rot", "0.4"], "r2", None),
        ("rigid-trans-soft-rot", ["--r2-trans", "1.0", "--r2-rot", "0.4"], "rigid", None),
        ("excursion-unreachable", ["--r2-trans", "0.9", "--r2-rot", "0.4", "--excursion",
                                   "3.0"], "excursion", None),
        ("no-targets", [], "targets", None),
        ("only-rot", ["--r2-rot", "0.4"], "r2_trans", None),
        ("targets-missing-file", ["--targets", "nosuch"], "nosuch", None),
        ("trials-zero", ["--r2-trans", "0.9", "--r2-rot", "0.4", "--trials", "0"], "--trials",
         None),
        ("dlon-dotdot", ["--r2-trans", "0.9", "--r2-rot", "0.4", "--dlon", "../../x"], "x",
         None),
        ("ntraj-billion", ["--r2-trans", "0.9", "--r2-rot", "0.4", "--n-trajectories",
                           "1000000000"], "--n-trajectories", None),
        ("dlon-absolute-foreign", ["--r2-trans", "0.9", "--r2-rot", "0.4", "--dlon",
                                   "/etc/passwd"], "passwd", None),
    ]
    out = [cli(f"cal-{pid}", "calibrate", f"calibrate {' '.join(a) or '(no targets)'}: exit 2 "
               f"naming {m!r}", [*C, "--workdir", "work", *a], 2, mention=[m], setup=s)
           for pid, a, m, s in cases]
    files = [
        ("unknown-key", _with(bogus=1), "bogus"),
        ("unknown-search-key", _with(search__bogus=[1, 2]), "bogus"),
        ("range-reversed", _with(search__stiffness_scale=[4.0, 1.5]), "stiffness_scale"),
        ("range-negative", _with(search__stiffness_scale=[-1.0, 2.0]), "stiffness_scale"),
        ("tol-zero", _with(targets__tol_rot=0), "tol_rot"),
        ("ntraj-two", _with(protocol__n_trajectories=2), "n_trajectories"),
        ("name-dotdot", _with(name="../escape"), "name"),
        ("name-dot", _with(name="a.b"), "name"),
        ("list-top", [1, 2], "mapping"),
        # absurd sizes: refused before any trial, not a MemoryError or an OOM kill
        ("protocol-duration-huge", _with(protocol__duration_s=1e12), "protocol.duration_s"),
        ("protocol-ntraj-huge", _with(protocol__n_trajectories=10**9),
         "protocol.n_trajectories"),
        ("protocol-jobs-huge", _with(protocol__jobs=10**6), "protocol.jobs"),
        ("protocol-trim-reversed", _with(protocol__trim_s=[3.0, 2.0]), "trim_s"),
        ("stdlo-settle-huge", _with(stdlo__settle_s=1e12), "stdlo.settle_s"),
        ("stdlo-hold-huge", _with(stdlo__hold_s=1e12), "stdlo.hold_s"),
        ("stdlo-perturbations-huge", _with(stdlo__n_perturbations=10**9),
         "stdlo.n_perturbations"),
        ("stdlo-amplitude-nan", _with(stdlo__amplitude_rad=float("nan")), "amplitude_rad"),
        ("stdlo-tol-rad-inf", _with(stdlo__tol_rad=float("inf")), "tol_rad"),
        ("search-unknown-lever", _with(search__swivel_damping=[0.1, 1.0]), "swivel_damping"),
        ("search-tip-links-reversed", _with(search__tip_links=[4, 2]), "tip_links"),
        ("search-tip-scale-above-1", _with(search__tip_stiffness_scale=[0.5, 2.0]),
         "tip_stiffness_scale"),
    ]
    out += [cli(f"cal-file-{pid}", "calibrate", f"calibrate --targets with {pid}: exit 2 naming "
                f"{m!r}", T, 2, mention=[m], setup=lambda sb, d=d: _targets(sb, d))
            for pid, d, m in files]
    out += [
        cli("cal-file-binary", "calibrate", "calibrate --targets of a binary file: exit 2", T, 2,
            mention=["t.yaml"], setup=lambda sb: _targets(sb, text=b"\x00\xff\xfe" * 50)),
        cli("cal-file-empty", "calibrate", "calibrate --targets of an empty file: exit 2", T, 2,
            mention=["t.yaml"], setup=lambda sb: _targets(sb, text="")),
        cli("cal-workdir-under-file", "calibrate", "calibrate --workdir under a file: exit 2",
            [*C, "--targets", "t.yaml", "--workdir", "f/w"], 2, mention=["f"],
            setup=lambda sb: (_targets(sb), sb.write("f", "x"))),
        cli("cal-out-under-file", "calibrate", "calibrate --out under a file: exit 2 before any "
            "trial", [*T, "--out", "f/x.yaml"], 2, mention=["f"],
            setup=lambda sb: (_targets(sb), sb.write("f", "x"))),
        cli("cal-db-symlink-out", "calibrate", "calibrate with optuna.db a link out of the "
            "work dir: exit 2, nothing written through it", T, 2, mention=["symbolic link"],
            setup=lambda sb: (_targets(sb), sb.write("outside/keep", "x"),
                              (sb.work / "calibrate").mkdir(parents=True),
                              (sb.work / "calibrate" / "optuna.db").symlink_to(
                                  sb.cwd / "outside" / "x.db"))),
        cli("cal-db-junk", "calibrate", "calibrate with a corrupt optuna.db: exit 2 naming it",
            T, 2, mention=["optuna.db"],
            setup=lambda sb: (_targets(sb), sb.write("work/calibrate/optuna.db", "junk" * 100))),
    ]
    return out


# ----------------------------------------------------------------------------- signals
def _result(folder: Path) -> dict[str, Any]:
    """What a calibration decided: metrics without clock/command keys, trials.csv without its
    time column, the written DLON without its comment header."""
    def clean(x: Any) -> Any:
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items() if not VOLATILE.match(k)}
        return [clean(v) for v in x] if isinstance(x, list) else x
    metrics = clean(json.loads((folder / "metrics.json").read_text()))
    rows = list(csv.DictReader(io.StringIO((folder / "trials.csv").read_text())))
    trials = [{k: v for k, v in r.items() if not VOLATILE.match(k)} for r in rows]
    dlon = [ln for ln in (folder / "tiny_cal.yaml").read_text().splitlines()
            if not ln.startswith("#")]
    return {"metrics": metrics, "trials": trials, "dlon": dlon}


def _interrupt(sig: int) -> Probe:
    name = {signal.SIGINT: "sigint", signal.SIGTERM: "sigterm", signal.SIGKILL: "kill9"}[sig]

    def fn(sb: Sandbox) -> Result:
        _targets(sb)
        sb.rebase()
        ref = sb.run(*C, "--targets", "t.yaml", "--workdir", "work/ref")
        r = expect(ref, 0, sb)
        if not r.ok:
            return failed(f"uninterrupted run: {r.reason}")
        args = [*C, "--targets", "t.yaml", "--workdir", "work/run"]
        p = sb.run_signalled(args, sig, stderr_has(r"calibrate: trial 0:"), delay=0.5)
        if not p.signalled:
            return failed(f"finished (exit {p.rc}) before the signal could be sent")
        if p.rc not in CODES[sig]:
            return failed(f"{p.signalled} gave exit {p.rc}: {p.tail()[:160]}")
        if sig != signal.SIGKILL and "Traceback (most recent call last)" in p.stderr:
            return failed(f"{p.signalled}: a traceback: {p.error_line()}")
        if sig != signal.SIGKILL and (sb.work / "run/calibrate/metrics.json").exists():
            return failed(f"{p.signalled} but metrics.json was written")
        q = sb.run(*args)
        r = expect(q, 0, sb)
        if not r.ok:
            return failed(f"rerun: {r.reason}")
        a, b = _result(sb.work / "ref/calibrate"), _result(sb.work / "run/calibrate")
        for part in a:
            if a[part] != b[part]:
                return failed(f"rerun differs from an uninterrupted run in {part}")
        return passed("interrupted, resumed, same result")
    return Probe(f"cal-{name}", "calibrate", f"{signal.Signals(sig).name} during a tiny "
                 "calibration: clean exit, rerun = uninterrupted run", fn, heavy=True)


def probes() -> list[Probe]:
    """The calibrate group."""
    return [*_usage(), *(_interrupt(s) for s in (signal.SIGINT, signal.SIGTERM,
                                                 signal.SIGKILL))]
