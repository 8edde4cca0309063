"""The real Makefile's pipeline logic, with the stage commands replaced by a recorder.

`make` runs with BIN pointing at a fake `dlonid` whose stage commands only log and write their
output file, and whose `config-hash` is the real one; so what is tested is which stages Make
runs, in which order, for which change (not the stages themselves).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from .conftest import ROOT
from .test_report import write_study

MAKE = shutil.which("make")
pytestmark = pytest.mark.skipif(MAKE is None, reason="GNU make not installed")

FAKE = """#!{python}
import os, sys, time
from pathlib import Path
args = sys.argv[1:]
while args and args[0].startswith("-") and args[0] not in ("--study",):
    args = args[1:]                       # global options (-q)
cmd = args[0]
if cmd == "config-hash":
    os.execv({dlonid!r}, [{dlonid!r}, "-q", *args])
opts = dict(zip(args[1::2], args[2::2]))
work = Path(os.environ["FAKE_WORK"])
out = {{"collect": work / "dataset.h5", "fit-maps": work / "maps/metrics.json",
       "fit-sindy": work / "sindy/metrics.json",
       "eval-composite": work / "composite/metrics.json",
       "run-install": work / "install/metrics.json"}}.get(cmd) or Path(opts["--out"])
log = Path(os.environ["FAKE_LOG"])
with open(log, "a") as f:
    f.write(f"start {{cmd}} {{time.monotonic():.6f}}\\n")
time.sleep(float(os.environ.get("FAKE_SLEEP", "0")))
barrier = os.environ.get("FAKE_BARRIER", "")
if cmd in barrier.split(","):
    # a rendezvous, not a timing: wait until another of these stages has started too
    (work / f".started-{{cmd}}").parent.mkdir(parents=True, exist_ok=True)
    (work / f".started-{{cmd}}").write_text("")
    others = [work / f".started-{{c}}" for c in barrier.split(",") if c != cmd]
    deadline = time.monotonic() + 120
    while not any(o.exists() for o in others) and time.monotonic() < deadline:
        time.sleep(0.01)
    with open(log, "a") as f:
        f.write(f"met {{cmd}} {{int(any(o.exists() for o in others))}}\\n")
out.parent.mkdir(parents=True, exist_ok=True)
out.write_text(cmd)
with open(log, "a") as f:
    f.write(f"end {{cmd}} {{time.monotonic():.6f}}\\n")
"""
ORDER = ["collect", "fit-maps", "fit-sindy", "eval-composite", "run-install", "report"]
NEEDS = {"fit-maps": ["collect"], "fit-sindy": ["collect"],
         "eval-composite": ["collect", "fit-sindy"], "report": ORDER[:5]}


@pytest.fixture()
def env(tmp_path):
    bindir = tmp_path / "bin"
    bindir.mkdir()
    fake = bindir / "dlonid"
    fake.write_text(FAKE.format(python=sys.executable, dlonid=str(ROOT / ".venv/bin/dlonid")))
    fake.chmod(0o755)
    installed = tmp_path / "installed"
    installed.write_text("")
    study = write_study(tmp_path / "study")
    e = {"tmp": tmp_path, "bin": bindir, "installed": installed, "study": study,
         "work": tmp_path / "work", "report": tmp_path / "report" / "index.html",
         "log": tmp_path / "log"}
    return e


def make(e, *args, sleep=0.0, barrier=()):
    e["log"].write_text("")
    env = {**os.environ, "FAKE_WORK": str(e["work"]), "FAKE_LOG": str(e["log"]),
           "FAKE_SLEEP": str(sleep), "FAKE_BARRIER": ",".join(barrier)}
    r = subprocess.run([MAKE, "-C", str(ROOT), "all", f"STUDY={e['study']}",
                        f"WORK={e['work']}", f"REPORT={e['report']}", f"BIN={e['bin']}",
                        f"INSTALLED={e['installed']}", *args], env=env, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    events = [line.split() for line in e["log"].read_text().splitlines()]
    return [name for kind, name, _ in events if kind == "start"], events


def edit(path: Path, dotted: str, value) -> None:
    d = yaml.safe_load(path.read_text())
    node = d
    *parents, leaf = dotted.split(".")
    for k in parents:
        node = node.setdefault(k, {})
    node[leaf] = value
    path.write_text(yaml.safe_dump(d))


def test_runs_once_then_only_what_a_change_affects(env):
    os.utime(env["installed"], None)  # newer than pyproject.toml: no venv install
    ran, _ = make(env)
    assert ran == ORDER
    assert make(env)[0] == []
    time.sleep(0.01)
    edit(env["study"], "maps.n_trials", 4)
    assert make(env)[0] == ["fit-maps", "report"]
    edit(env["study"], "composite.horizon_s", 2.0)
    assert make(env)[0] == ["eval-composite", "report"]
    edit(env["study"], "collect.jobs", 2)           # results do not depend on it
    assert make(env)[0] == []
    p = yaml.safe_load((env["tmp"] / "study" / "tinyp.yaml").read_text())
    p["r_eps"] = 0.02
    (env["tmp"] / "study" / "tinyp.yaml").write_text(yaml.safe_dump(p))
    assert make(env)[0] == ["run-install", "report"]
    edit(env["study"], "sindy.degree", 3)
    assert make(env)[0] == ["fit-sindy", "eval-composite", "report"]
    edit(env["study"], "seed", 7)
    assert make(env)[0] == ORDER
    assert make(env)[0] == []


def test_parallel_make_respects_the_order(env):
    os.utime(env["installed"], None)
    # fit-maps, fit-sindy and run-install are independent: under -j each waits (up to 120 s)
    # for another of them to start, which only a parallel make can satisfy (no timing)
    indep = ("fit-maps", "fit-sindy", "run-install")
    ran, events = make(env, "-j4", barrier=indep)
    assert sorted(ran) == sorted(ORDER)
    t = {(kind, name): float(ts) for kind, name, ts in events if kind != "met"}
    for stage, needs in NEEDS.items():  # order: a stage starts after what it reads ended
        for n in needs:
            assert t[("start", stage)] >= t[("end", n)], (stage, n)
    met = {name: flag for kind, name, flag in events if kind == "met"}
    assert sorted(met) == sorted(indep) and all(f == "1" for f in met.values()), met
    assert make(env, "-j4")[0] == []


def test_a_failing_stage_leaves_no_output(env, tmp_path):
    os.utime(env["installed"], None)
    make(env)
    bad = env["bin"] / "dlonid"
    text = bad.read_text().replace('out.write_text(cmd)',
                                   'out.write_text("half")\nif cmd == "fit-sindy": sys.exit(1)')
    bad.write_text(text)
    edit(env["study"], "sindy.degree", 3)
    r = subprocess.run([MAKE, "-C", str(ROOT), "all", f"STUDY={env['study']}",
                        f"WORK={env['work']}", f"REPORT={env['report']}", f"BIN={env['bin']}",
                        f"INSTALLED={env['installed']}"],
                       env={**os.environ, "FAKE_WORK": str(env["work"]),
                            "FAKE_LOG": str(env["log"])}, capture_output=True, text=True)
    assert r.returncode != 0
    assert not (env["work"] / "sindy" / "metrics.json").exists()  # .DELETE_ON_ERROR


def test_a_model_that_reads_an_artifact_makes_run_install_follow_its_stage(env):
    """With the offline SINDy model in install.models, run-install follows fit-sindy (also
    under -j, from an empty work directory) and re-runs when SINDy is re-fitted; without it,
    run-install is independent again (test_parallel_make_respects_the_order)."""
    os.utime(env["installed"], None)
    edit(env["study"], "install.models", ["rigid", "sindy"])
    ran, events = make(env, "-j4")
    assert sorted(ran) == sorted(ORDER)
    t = {(kind, name): float(ts) for kind, name, ts in events}
    assert t[("start", "run-install")] >= t[("end", "fit-sindy")]
    needs = (env["work"] / ".stamps" / "needs.mk").read_text()
    assert "$(WORK)/install/metrics.json: $(WORK)/sindy/metrics.json" in needs
    assert make(env, "-j4")[0] == []
    edit(env["study"], "sindy.degree", 3)
    assert make(env)[0] == ["fit-sindy", "eval-composite", "run-install", "report"]
    edit(env["study"], "install.models", ["rigid"])   # run-install's part changed
    assert make(env)[0] == ["run-install", "report"]
    assert "install/metrics.json:" not in (env["work"] / ".stamps" / "needs.mk").read_text()
    edit(env["study"], "sindy.degree", 2)
    assert make(env)[0] == ["fit-sindy", "eval-composite", "report"]


def test_every_artifact_stage_is_a_stage():
    """A model's ``stage`` names a pipeline stage, so needs.mk can name its artifact."""
    from dlonid.models import registry
    from dlonid.stamps import STAGE_NAMES

    for spec in registry.specs():
        assert (spec.stage in STAGE_NAMES) == ("artifact" in spec.needs), spec.name


@pytest.mark.parametrize(("jobs", "maps_jobs"), [("5", "2"), ("2", "2"), ("1", "1")])
def test_jobs_reaches_the_stages_and_fit_maps_takes_at_most_two(env, jobs, maps_jobs):
    os.utime(env["installed"], None)
    r = subprocess.run([MAKE, "-n", "-C", str(ROOT), "all", f"STUDY={env['study']}",
                        f"WORK={env['work']}", f"REPORT={env['report']}", f"BIN={env['bin']}",
                        f"INSTALLED={env['installed']}", f"JOBS={jobs}"],
                       env={**os.environ, "FAKE_WORK": str(env["work"]),
                            "FAKE_LOG": str(env["log"])},
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    lines = {ln.split()[1]: ln for ln in r.stdout.splitlines()
             if ln.startswith(str(env["bin"])) and len(ln.split()) > 1}
    assert lines["collect"].endswith(f"--jobs {jobs}")
    assert lines["run-install"].endswith(f"--jobs {jobs}")
    assert lines["fit-maps"].endswith(f"--jobs {maps_jobs}")  # > 2: timing-dependent trials
    assert "--jobs" not in lines["fit-sindy"]
