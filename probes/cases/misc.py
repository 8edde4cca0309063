"""Usage and everything else: bad options, unknown commands, the environment, a closed
stdout, and a few good calls (a harness that only expects errors could pass a broken CLI)."""

from __future__ import annotations

import os
import subprocess

from probes.cases.common import S
from probes.checks import cli, expect
from probes.harness import Probe, Proc, Result, Sandbox, Settings, failed
from probes.refs import seed

#: (id, args, what the message must name).
USAGE = [
    ("unknown-command", ["fit-everything"], "fit-everything"),
    ("seed-negative", ["collect", *S, "--seed", "-1"], "--seed"),
    ("seed-huge", ["collect", *S, "--seed", str(2**40)], "--seed"),
    ("jobs-zero", ["collect", *S, "--jobs", "0"], "--jobs"),
    ("trials-zero", ["fit-maps", *S, "--trials", "0"], "--trials"),
    ("timeout-zero", ["fit-maps", *S, "--timeout", "0"], "--timeout"),
    ("timeout-nan", ["fit-maps", *S, "--timeout", "nan"], "--timeout"),
    ("ntraj-two", ["collect", *S, "--n-trajectories", "2"], "--n-trajectories"),
    ("gamma-zero", ["eval-composite", *S, "--gamma", "0"], "--gamma"),
    ("degree-five", ["fit-sindy", *S, "--degree", "5"], "--degree"),
    ("model-bogus", ["run-install", *S, "--model", "bogus"], "--model"),
    ("stage-bogus", ["config-hash", "--study", "probe", "--stage", "bogus"], "--stage"),
    ("scheduler-local", ["collect", *S, "--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
    ("show-none", ["show"], "--study"),
    ("show-two", ["show", "--dlon", "paper3", "--study", "probe"], "--study"),
    ("inspect-dir", ["inspect", "work"], "work"),
    ("inspect-missing", ["inspect", "work/nosuch.h5"], "nosuch.h5"),
    ("problem-non-yaml", ["run-install", *S, "--problem", "configs/dlon"], "configs/dlon"),
    ("config-reference-out-dir", ["config-reference", "--out", "work"], "work"),
    ("config-reference-bogus", ["config-reference", "--bogus"], "--bogus"),
]


def _closed_stdout(sb: Sandbox) -> Result:
    """``dlonid config-hash | head -0``: a closed pipe is no traceback."""
    sb.rebase()
    cmd = [Settings.python, "-m", "dlonid.cli", "config-hash", "--study", "probe"]
    env = {**os.environ, "DLONID_CONFIGS": str(sb.cwd / "configs")}  # as Sandbox.popen
    p = subprocess.Popen(cmd, cwd=sb.cwd, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE)
    p.stdout.close()
    try:
        _, err = p.communicate(timeout=Settings.timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        return failed("timed out")
    proc = Proc(cmd, p.returncode, "", err.decode(errors="replace"), 0.0)
    if "Traceback" in proc.stderr:
        return failed(f"exit {proc.rc} with a traceback: {proc.tail()}")
    return expect(proc, (0, 1, 141, -13), sb)


def _good() -> list[Probe]:
    return [
        cli("misc-version", "misc", "dlonid --version: exit 0", ["--version"], 0),
        cli("misc-help", "misc", "dlonid --help: exit 0", ["--help"], 0),
        cli("misc-config-hash", "misc", "config-hash of the probe study: exit 0, five stages",
            ["config-hash", "--study", "probe"], 0,
            extra=lambda sb, p: None if len(p.stdout.split()) == 10 else failed(
                f"unexpected output {p.stdout[:80]!r}")),
        cli("misc-show-ok", "misc", "show --dlon paper3: exit 0, a PNG in reports/show",
            ["show", "--dlon", "paper3"], 0, allow=["cwd/reports/show"],
            extra=lambda sb, p: None if (sb.cwd / "reports/show/paper3.png").is_file()
            else failed("no reports/show/paper3.png")),
        cli("misc-env-configs-missing", "misc", "DLONID_CONFIGS naming a missing folder: a "
            "named study is exit 2 naming the path", ["config-hash", "--study", "probe"], 2,
            mention=["nowhere-configs"], env={"DLONID_CONFIGS": "/nonexistent/nowhere-configs"}),
        cli("misc-problem-twice", "misc", "run-install --problem tiny twice: one run "
            "(exit 0) or refused (exit 2)", ["run-install", *S, "--problem", "tiny",
                                             "--problem", "tiny", "--set", "install.N_bar=5",
                                             "--set", "install.max_tms=1"], (0, 2),
            extra=_one_tiny_run),
        cli("misc-config-reference-ok", "misc", "config-reference --out work/c.md: exit 0, "
            "the file is docs/configuration.md", ["config-reference", "--out", "work/c.md"], 0,
            extra=_reference_is_the_docs),
        cli("misc-config-reference-under-file", "misc", "config-reference --out under a "
            "regular file: exit 2 naming it", ["config-reference", "--out", "work/f/c.md"], 2,
            mention=["work/f"], setup=lambda sb: sb.write("work/f", "x")),
        cli("misc-inspect-no-split", "misc", "inspect a dataset without /split: a split is "
            "made on reading, exit 0", ["inspect", "work/dataset.h5"], 0,
            setup=lambda sb: (seed(sb, "collect"), _drop(sb, "split"))),
    ]


def _reference_is_the_docs(sb: Sandbox, p: Proc) -> Result | None:
    from probes.harness import REPO

    same = (sb.work / "c.md").read_text() == (REPO / "docs" / "configuration.md").read_text()
    return None if same else failed("work/c.md differs from docs/configuration.md")


def _one_tiny_run(sb: Sandbox, p: Proc) -> Result | None:
    if p.rc == 2:
        return None
    n = p.stderr.count("tiny.rigid    ")
    return None if n == 1 else failed(f"tiny.rigid ran {n} times")


def _drop(sb: Sandbox, name: str) -> None:
    import h5py

    with h5py.File(sb.work / "dataset.h5", "r+") as f:
        del f[name]


def probes() -> list[Probe]:
    """The misc group."""
    out = [cli(f"misc-{pid}", "misc", f"{' '.join(a)[:60]}: exit 2 naming {m!r}", a, 2,
               mention=[m]) for pid, a, m in USAGE]
    out.append(Probe("misc-closed-stdout", "misc", "config-hash into a closed pipe: no "
                     "traceback", _closed_stdout))
    return out + _good()
