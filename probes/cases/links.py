"""Where a stage may write, and whose runs it may replace: a folder inside the work directory
that is a symbolic link out of it (each stage's output folder) is exit 2 naming the link, with
nothing written through it; the work directory itself may be a link; ``--out`` in /proc is
exit 2; a problem named like one of the study's own (run-install's ``--problem``, a
robustness sweep's) is exit 2 naming the study's file; a kept run file without its events is
redone (docs/notes/2026-12-24-audit2.md)."""

from __future__ import annotations

import h5py

from probes.cases.common import S, dump, load
from probes.checks import cli
from probes.harness import Probe, Proc, Result, Sandbox, failed
from probes.refs import seed

QUICK = ["--set", "install.N_bar=5", "--set", "install.max_tms=1"]
#: (stage, its command line, the folder in the work directory made a link out)
LINKED = [
    ("run-install", ["run-install", *S, *QUICK], "install"),
    ("fit-maps", ["fit-maps", *S, "--trials", "1"], "maps"),
    ("fit-sindy", ["fit-sindy", *S, "--trials", "2"], "sindy"),
    ("eval-composite", ["eval-composite", *S], "composite"),
    ("calibrate", ["calibrate", *S, "--targets", "tiny"], "calibrate"),
    ("config-hash", ["config-hash", *S, "--write-stamps"], ".stamps"),
    ("generate", ["generate", "--suite", "tiny", "--workdir", "work"], "cases"),
    ("robustness", ["robustness", "--sweep", "tiny", "--workdir", "work"], "runs"),
]


def _link_out(sub: str):
    def setup(sb: Sandbox) -> None:
        seed(sb, "collect")
        (sb.cwd / "outside").mkdir()
        (sb.work / sub).symlink_to(sb.cwd / "outside")
    return setup


def _outside_empty(sb: Sandbox, p: Proc) -> Result | None:
    left = list((sb.cwd / "outside").iterdir())
    return failed(f"written through the link: {left[:3]}") if left else None


def _workdir_link(sb: Sandbox) -> None:
    (sb.cwd / "real").mkdir()
    (sb.cwd / "linked").symlink_to(sb.cwd / "real")


def _tiny_named(sb: Sandbox) -> None:
    """configs/problems/mytiny.yaml: the tiny problem (named tiny) in another file."""
    sb.write("configs/problems/mytiny.yaml", dump(load("problems/tiny.yaml")))


def _sweep_run_without_events(sb: Sandbox) -> None:
    """A one-run sweep made, then its run file's events deleted by hand."""
    sw = load("robustness/tiny.yaml")
    sw.update(name="one", models=["rigid"], seeds=[0], noise=[sw["noise"][0]],
              install={"N_bar": 5, "max_tms": 1})
    sb.write("configs/robustness/one.yaml", dump(sw))
    rc = sb.run("robustness", "--sweep", "one", "--workdir", "work").rc
    if rc != 0:
        raise RuntimeError(f"the first sweep run failed (exit {rc})")
    with h5py.File(next((sb.work / "runs").glob("*.h5")), "r+") as f:
        del f["events"]


def _events_back(sb: Sandbox, p: Proc) -> Result | None:
    for path in (sb.work / "runs").glob("*.h5"):
        with h5py.File(path, "r") as f:
            if "events" not in f:
                return failed(f"{path.name} still has no events")
    return None


def probes() -> list[Probe]:
    """The links group."""
    out = [cli(f"links-{stage}-{sub.strip('.')}-out", "links", f"{stage} with work/{sub} a "
               "link out of the work dir: exit 2 naming it, nothing written through it",
               args, 2, mention=[f"work/{sub}", "symbolic link"], setup=_link_out(sub),
               extra=_outside_empty) for stage, args, sub in LINKED]
    out += [
        cli("links-workdir-is-link", "links", "config-hash --write-stamps into a --workdir "
            "that is itself a link: exit 0, the stamps in its target",
            ["config-hash", "--study", "probe", "--workdir", "linked", "--write-stamps"], 0,
            setup=_workdir_link, allow=["cwd/real", "cwd/linked"],
            extra=lambda sb, p: None if any((sb.cwd / "real" / ".stamps").iterdir())
            else failed("no stamps in real/.stamps")),
        cli("links-out-proc", "links", "config-reference --out /proc/x.md: exit 2 naming it",
            ["config-reference", "--out", "/proc/dlonid-probe.md"], 2,
            mention=["/proc/dlonid-probe.md", "cannot write it there"]),
        cli("links-show-out-proc", "links", "show --out /proc/x.png: exit 2 naming it",
            ["show", "--dlon", "paper3", "--out", "/proc/dlonid-probe.png"], 2,
            mention=["/proc/dlonid-probe.png"]),
        cli("links-install-shadow", "links", "run-install --problem of another file named "
            "like the study's own (tiny): exit 2 naming the study's, no run",
            ["run-install", *S, *QUICK, "--problem", "configs/problems/mytiny.yaml"], 2,
            mention=["named like the study's own tiny"], setup=_tiny_named),
        cli("links-robustness-shadow", "links", "robustness --problem of another file named "
            "like the study's own (tiny): exit 2 naming the study's, no run",
            ["robustness", "--sweep", "tiny", "--workdir", "work", "--problem",
             "configs/problems/mytiny.yaml"], 2, mention=["named like the study's own tiny"],
            setup=_tiny_named),
        cli("links-robustness-run-no-events", "links", "a sweep re-run over a kept run file "
            "whose events were deleted: exit 0, the run redone (a KeyError traceback before)",
            ["robustness", "--sweep", "one", "--workdir", "work"], 0,
            setup=_sweep_run_without_events,
            extra=_events_back),
    ]
    return out
