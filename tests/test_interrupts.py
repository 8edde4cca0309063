"""Interrupts and kills of every stage (issue #17): SIGINT ends a stage with exit 130, SIGTERM
with 143, without a traceback, with no final artifact half-written and no worker left running;
a re-run then ends with exactly the result of an uninterrupted run.

Every stage runs for real as ``python -m dlonid.cli`` on the smoke study (or a tinier one) and is
signalled once its progress is under way (a log line or a file shows it). One test per stage is
fast (in ``make test``); the other signals, the kills and the concurrent run are ``slow``.
Comparisons are exact: bytes of CSV, text and report files, HDF5 arrays, and JSON metrics
without wall times (``SOURCE_DATE_EPOCH`` fixes the provenance's date).
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

from dlonid.dataset import read_dataset

from .conftest import CONFIGS, ROOT, write_study

SMOKE = CONFIGS / "study" / "smoke.yaml"
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "SOURCE_DATE_EPOCH": "1700000000"}
INT, TERM, KILL = signal.SIGINT, signal.SIGTERM, signal.SIGKILL
EXIT = {INT: 130, TERM: 143, KILL: -9}
SINDY_TRIALS = 40
# eval-composite takes ~0.3 s on the smoke dataset: a finer gamma grid gives it ~2 s.
GAMMA_GRID = "[" + ",".join(str(round(0.5 + 0.0025 * i, 4)) for i in range(200)) + "]"


def _cmd(*args: object) -> list[str]:
    return [sys.executable, "-m", "dlonid.cli", *map(str, args)]


@pytest.fixture(scope="module", autouse=True)
def _source_date_epoch():
    """The in-process runs' provenance date too (reports are compared byte for byte)."""
    old = os.environ.get("SOURCE_DATE_EPOCH")
    os.environ["SOURCE_DATE_EPOCH"] = ENV["SOURCE_DATE_EPOCH"]
    yield
    if old is None:
        del os.environ["SOURCE_DATE_EPOCH"]
    else:
        os.environ["SOURCE_DATE_EPOCH"] = old


def _run(*args: object) -> str:
    """An uninterrupted run, or a re-run, in this process (no interpreter start-up); its log."""
    from click.testing import CliRunner

    from dlonid.cli import cli

    r = CliRunner().invoke(cli, [str(a) for a in args])
    assert r.exit_code == 0, r.output
    return r.output


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


class _Stage:
    """A stage running in a subprocess; its stderr is collected by a thread."""

    def __init__(self, *args: object) -> None:
        self.proc = subprocess.Popen(_cmd(*args), cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.lines.append(line)

    @property
    def stderr(self) -> str:
        return "".join(self.lines)

    def wait_for(self, ready: Callable[[], bool], timeout: float = 180) -> None:
        """Poll ``ready`` until true; fail if the stage ends first."""
        deadline = time.monotonic() + timeout
        while not ready():
            assert self.proc.poll() is None, f"the stage ended before it was signalled:\n" \
                                             f"{self.stderr}"
            assert time.monotonic() < deadline, self.stderr
            time.sleep(0.02)

    def logged(self, pattern: str, at_least: int | None = None) -> Callable[[], bool]:
        """A ``ready`` test: a stderr line matches ``pattern`` (and its first group, a number,
        is at least ``at_least``)."""
        def ready() -> bool:
            for line in list(self.lines):
                m = re.search(pattern, line)
                if m and (at_least is None or int(m.group(1)) >= at_least):
                    return True
            return False
        return ready

    def signal(self, sig: int, delay: float = 0.0) -> list[int]:
        """Send ``sig`` after ``delay`` s, wait for the end; returns the workers seen."""
        time.sleep(delay)
        kids = _children(self.proc.pid)
        self.proc.send_signal(sig)
        self.proc.wait(timeout=120)
        self._reader.join(timeout=10)
        return kids


def _assert_interrupted(stage: _Stage, sig: int, kids: list[int] = ()) -> None:
    assert stage.proc.returncode == EXIT[sig], stage.stderr
    err = stage.stderr
    assert "Traceback" not in err, err
    if sig != KILL:
        assert err.rstrip().endswith("re-run the same command to resume"), err
        assert err.count("dlonid: interrupted") == 1, err
        deadline = time.monotonic() + 10
        while any(_alive(k) for k in kids) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not any(_alive(k) for k in kids), "a worker outlived the interrupted stage"


def _no_temp_files(folder: Path) -> None:
    assert not [p for p in folder.rglob(".*.tmp-*")], list(folder.rglob(".*.tmp-*"))


def _strip(obj: object, keys: set[str]) -> object:
    if isinstance(obj, dict):
        return {k: _strip(v, keys) for k, v in obj.items() if k not in keys}
    return obj


def _json(path: Path, keys: set[str]) -> object:
    return _strip(json.loads(path.read_text()), keys)


def _bytes(folder: Path, pattern: str) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob(pattern))}


def _workdir(tmp: Path, dataset: Path | None = None) -> Path:
    tmp.mkdir(parents=True)
    if dataset is not None:
        shutil.copy(dataset, tmp / "dataset.h5")
    return tmp


# ----------------------------------------------------------------------------- collect
@pytest.fixture(scope="module")
def collect_ref(tmp_path_factory):
    folder = tmp_path_factory.mktemp("collect")
    study = write_study(folder, n_trajectories=6)
    _run("-q", "collect", "--study", study, "--workdir", folder / "ref")
    return study, read_dataset(folder / "ref" / "dataset.h5")


def _same_dataset(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k))
               for k in ("y", "ydot", "x", "u", "t", "split", "traj_seed", "trim_s"))


@pytest.mark.parametrize("sig", [INT, pytest.param(TERM, marks=pytest.mark.slow)])
def test_collect_interrupted_resumes_to_the_same_dataset(tmp_path, collect_ref, sig):
    study, ref = collect_ref
    w = tmp_path / "w"
    stage = _Stage("collect", "--study", study, "--workdir", w, "-j", "2")
    stage.wait_for(stage.logged(r"collect: ([1-9]\d*)/6", at_least=1))
    _assert_interrupted(stage, sig, stage.signal(sig))
    assert not (w / "dataset.h5").exists() and not (w / "collect.json").exists()
    partial = w / ".collect-partial"
    kept = sorted(partial.glob("traj_*.npz"))
    assert 1 <= len(kept) < 6
    _no_temp_files(w)
    time.sleep(1.0)  # the workers are gone: nothing more appears
    assert sorted(partial.glob("traj_*.npz")) == kept
    err = _run("collect", "--study", study, "--workdir", w, "-j", "2")
    assert f"resuming: {len(kept)} of 6 trajectories already collected" in err
    assert _same_dataset(read_dataset(w / "dataset.h5"), ref)


# ----------------------------------------------------------------------------- fit-maps
# best_trial is Optuna's number, which counts failed trials too
MAPS_TIMING = {"wall_time_s", "trial_seconds_median", "tuning_seconds", "n_failed",
               "best_trial", "provenance", "jobs"}


@pytest.fixture(scope="module")
def maps_ref(tmp_path_factory, smoke_dataset):
    w = _workdir(tmp_path_factory.mktemp("maps") / "ref", smoke_dataset)
    _run("-q", "fit-maps", "--study", SMOKE, "--workdir", w, "--trials", 2)
    return w / "maps"


def _same_maps(maps: Path, ref: Path) -> None:
    assert _bytes(maps, "*.csv") == _bytes(ref, "*.csv")
    assert _json(maps / "metrics.json", MAPS_TIMING) == _json(ref / "metrics.json",
                                                               MAPS_TIMING)


def _maps_trials(maps: Path) -> int:
    return len(list(maps.glob("trials/*/*.pt")))


@pytest.mark.parametrize("sig, jobs", [(TERM, 1), pytest.param(INT, 2, marks=pytest.mark.slow)])
def test_fit_maps_interrupted_resumes_to_the_same_maps(tmp_path, smoke_dataset, maps_ref, sig,
                                                       jobs):
    """With -j 2 the networks' studies run in two workers (ĥ and Ĥ, the same trials as -j 1):
    they are terminated with the stage."""
    w = _workdir(tmp_path / "w", smoke_dataset)
    args = ("fit-maps", "--study", SMOKE, "--workdir", w, "--trials", 2, "-j", jobs)
    stage = _Stage(*args)
    stage.wait_for(lambda: _maps_trials(w / "maps") >= 1)
    _assert_interrupted(stage, sig, stage.signal(sig))
    assert not (w / "maps" / "metrics.json").exists() and not (w / "maps" / "h.pt").exists()
    _no_temp_files(w)
    _run(*args)
    _same_maps(w / "maps", maps_ref)


# ----------------------------------------------------------------------------- fit-sindy
SINDY_TIMING = {"time_s", "new_trials", "s_per_trial", "validation_cache_s", "dataset"}
SINDY_FILES = "*.[ct][sx][vt]"  # the CSVs and equations.txt


@pytest.fixture(scope="module")
def sindy_ref(tmp_path_factory, smoke_dataset):
    w = _workdir(tmp_path_factory.mktemp("sindy") / "ref", smoke_dataset)
    _run("-q", "fit-sindy", "--study", SMOKE, "--workdir", w, "--trials", SINDY_TRIALS)
    return w / "sindy"


def _trial_states(db: Path) -> dict[str, int]:
    with sqlite3.connect(db) as con:
        return dict(con.execute("SELECT state, COUNT(*) FROM trials GROUP BY state"))


def _same_sindy(sindy: Path, ref: Path) -> None:
    files = _bytes(sindy, SINDY_FILES)
    assert set(files) >= {"coefficients.csv", "trials.csv", "rollout.csv", "equations.txt"}
    assert files == _bytes(ref, SINDY_FILES)
    assert (sindy / "model.json").read_bytes() == (ref / "model.json").read_bytes()
    m, r = (_json(p / "metrics.json", SINDY_TIMING) for p in (sindy, ref))
    assert (m["lambda"], m["threshold"]) == (r["lambda"], r["threshold"])
    assert m == r
    states = _trial_states(sindy / "optuna.db")
    assert states.get("COMPLETE") == SINDY_TRIALS and "RUNNING" not in states, states


def _sindy_stage(w: Path) -> _Stage:
    stage = _Stage("fit-sindy", "--study", SMOKE, "--workdir", w, "--trials", SINDY_TRIALS)
    stage.wait_for(stage.logged(rf"fit-sindy trials: (\d+)/{SINDY_TRIALS}", at_least=4))
    return stage


@pytest.mark.parametrize("sig", [INT, pytest.param(TERM, marks=pytest.mark.slow),
                                 pytest.param(KILL, marks=pytest.mark.slow)])
def test_fit_sindy_interrupted_resumes_to_the_same_result(tmp_path, smoke_dataset, sindy_ref,
                                                          sig):
    w = _workdir(tmp_path / "w", smoke_dataset)
    stage = _sindy_stage(w)
    _assert_interrupted(stage, sig, stage.signal(sig))
    assert not list((w / "sindy").glob("*.csv")) and not (w / "sindy" / "metrics.json").exists()
    done = _trial_states(w / "sindy" / "optuna.db").get("COMPLETE", 0)
    assert 4 <= done < SINDY_TRIALS
    err = _run("fit-sindy", "--study", SMOKE, "--workdir", w, "--trials", SINDY_TRIALS)
    assert f"{done} trial(s) done, {SINDY_TRIALS - done} to go" in err
    _same_sindy(w / "sindy", sindy_ref)


def test_fit_sindy_refuses_a_second_run_on_its_folder(tmp_path, smoke_dataset):
    """While sindy/.lock is held (here by the test), fit-sindy exits 2 naming the lock and
    adds nothing: neither trials nor artifacts."""
    w = _workdir(tmp_path / "w", smoke_dataset)
    (w / "sindy").mkdir()
    with open(w / "sindy" / ".lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        r = subprocess.run(_cmd("fit-sindy", "--study", SMOKE, "--workdir", w), cwd=ROOT,
                           env=ENV, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    assert "another fit-sindy is running" in r.stderr and "sindy/.lock" in r.stderr
    assert "Traceback" not in r.stderr
    assert sorted(p.name for p in (w / "sindy").iterdir()) == [".lock"]


@pytest.mark.slow
def test_concurrent_fit_sindy_is_refused_and_the_first_unaltered(tmp_path, smoke_dataset,
                                                                 sindy_ref):
    w = _workdir(tmp_path / "w", smoke_dataset)
    first = _sindy_stage(w)
    r = subprocess.run(_cmd("fit-sindy", "--study", SMOKE, "--workdir", w, "--trials",
                            SINDY_TRIALS), cwd=ROOT, env=ENV, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2 and "another fit-sindy is running" in r.stderr, r.stderr
    assert first.proc.wait(timeout=300) == 0, first.stderr
    first._reader.join(timeout=10)
    _same_sindy(w / "sindy", sindy_ref)


# ----------------------------------------------------------------------------- eval-composite
@pytest.fixture(scope="module")
def composite_ref(tmp_path_factory, smoke_dataset):
    w = _workdir(tmp_path_factory.mktemp("composite") / "ref", smoke_dataset)
    _run("-q", "eval-composite", "--study", SMOKE, "--workdir", w, "--set",
         f"composite.gamma_grid={GAMMA_GRID}")
    return w / "composite"


@pytest.mark.parametrize("sig", [TERM, pytest.param(INT, marks=pytest.mark.slow)])
def test_eval_composite_interrupted_reruns_to_the_same_result(tmp_path, smoke_dataset,
                                                              composite_ref, sig):
    w = _workdir(tmp_path / "w", smoke_dataset)
    args = ("eval-composite", "--study", SMOKE, "--workdir", w, "--set",
            f"composite.gamma_grid={GAMMA_GRID}")
    stage = _Stage(*args)
    stage.wait_for(stage.logged(r"eval-composite: 1/2"))
    _assert_interrupted(stage, sig, stage.signal(sig))
    assert not (w / "composite").exists() or not list((w / "composite").iterdir())
    _run(*args)
    c = w / "composite"
    assert _bytes(c, "*.csv") == _bytes(composite_ref, "*.csv") and _bytes(c, "*.csv")
    keys = {"wall_time_s", "dataset"}  # the dataset's path
    assert _json(c / "metrics.json", keys) == _json(composite_ref / "metrics.json", keys)


# ----------------------------------------------------------------------------- run-install
INSTALL_TIMING = {"wall_s", "solve_ms_median", "solve_ms_p95", "solve_ms_max"}


@pytest.fixture(scope="module")
def install_ref(tmp_path_factory):
    w = tmp_path_factory.mktemp("install") / "ref"
    _run("-q", "run-install", "--study", SMOKE, "--workdir", w)
    return w / "install"


def _install_runs(folder: Path) -> dict[str, tuple]:
    """Each run file's metrics (without timings), events and arrays (without solve times)."""
    out = {}
    for p in sorted(folder.glob("*.h5")):
        with h5py.File(p) as f:
            metrics = _strip(json.loads(f.attrs["metrics"]), INSTALL_TIMING)
            events = {k: f["events"][k][()].tolist() for k in f["events"]}
            arrays = {k: f[k][()] for k in f if k not in ("events", "solve_ms")}
        out[p.name] = (metrics, events, arrays)
    return out


def _same_runs(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        a[k][:2] == b[k][:2] and a[k][2].keys() == b[k][2].keys()
        and all(np.array_equal(a[k][2][n], b[k][2][n], equal_nan=True) for n in a[k][2])
        for k in a)


def _install_metrics(folder: Path) -> object:
    m = json.loads((folder / "metrics.json").read_text())
    m.pop("provenance")
    return _strip(m, INSTALL_TIMING)


def _interrupt_install(tmp_path: Path, ref: Path, sig: int, jobs: int) -> None:
    w = tmp_path / "w"
    stage = _Stage("run-install", "--study", SMOKE, "--workdir", w, "-j", jobs)
    stage.wait_for(stage.logged(r"run-install: 0/2"))
    _assert_interrupted(stage, sig, stage.signal(sig, delay=1.0))
    out = w / "install"
    assert not (out / "metrics.json").exists()
    _no_temp_files(w)
    left = _install_runs(out)
    # A run file is only ever a complete run, and the uninterrupted one.
    reference = _install_runs(ref)
    assert _same_runs(left, {k: reference[k] for k in left})
    err = _run("run-install", "--study", SMOKE, "--workdir", w, "-j", jobs)
    assert (f"keeping {len(left)} finished run(s)" in err) == bool(left), err
    assert _same_runs(_install_runs(out), reference)
    assert _install_metrics(out) == _install_metrics(ref)


@pytest.mark.parametrize("sig, jobs", [(INT, 1), pytest.param(TERM, 1, marks=pytest.mark.slow),
                                       pytest.param(INT, 2, marks=pytest.mark.slow),
                                       pytest.param(TERM, 2, marks=pytest.mark.slow),
                                       pytest.param(KILL, 1, marks=pytest.mark.slow)])
def test_run_install_interrupted_resumes_to_the_same_runs(tmp_path, install_ref, sig, jobs):
    """The MPC's solves run in this process with -j 1: a signal during a CasADi solve is an
    interrupt (exit 130/143), never a solver failure in a run kept as finished."""
    _interrupt_install(tmp_path, install_ref, sig, jobs)


def test_an_incomplete_run_file_is_not_kept(tmp_path, install_ref):
    from dlonid.config import load_study
    from dlonid.control.run import finished_runs, install_key, plan_jobs

    study = load_study(SMOKE)
    jobs = plan_jobs(study)
    out = tmp_path / "install"
    shutil.copytree(install_ref, out)
    key = install_key(study)
    assert set(finished_runs(out, key, jobs)) == {"tiny.rigid", "tiny.composite"}
    with h5py.File(out / "tiny.rigid.h5", "a") as f:
        del f.attrs["complete"]  # as a run file that does not say it completed
    assert set(finished_runs(out, key, jobs)) == {"tiny.composite"}


def test_install_metrics_are_merged_under_a_lock(tmp_path):
    """update_metrics waits for .metrics.lock, then merges with what the holder wrote."""
    from dlonid.control.run import update_metrics

    path = tmp_path / "install" / "metrics.json"
    path.parent.mkdir()
    m = {"finished": True}
    update_metrics(path, "k", {"a.rigid": m}, None, {})
    held = threading.Event()

    def holder() -> None:
        with open(path.with_name(".metrics.lock"), "w") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            held.set()
            time.sleep(0.5)
            data = json.loads(path.read_text())
            data["b"] = {"rigid": m}
            path.write_text(json.dumps(data))

    t = threading.Thread(target=holder)
    t.start()
    held.wait()
    t0 = time.monotonic()
    out = update_metrics(path, "k", {"c.rigid": m}, None, {})
    t.join()
    assert time.monotonic() - t0 >= 0.4
    assert {"a", "b", "c"} <= set(out) and set(json.loads(path.read_text())) >= {"a", "b", "c"}


def test_a_full_run_keeps_what_a_concurrent_run_added(tmp_path):
    """A full run-install drops the entries its study no longer lists, as they were when it
    started; an entry that a concurrent ``run-install --model X`` adds meanwhile is kept (the
    probe conc-run-install-other-model saw it lost when the second run finished first)."""
    from dlonid.control.run import stale_entries, update_metrics

    path = tmp_path / "install" / "metrics.json"
    path.parent.mkdir()
    m = {"finished": True}
    update_metrics(path, "k", {"tiny.rigid": m, "gone.rigid": m}, None, {})
    drop = stale_entries(path, "k", {"tiny.rigid"})  # the full run starts
    assert drop == {"gone.rigid"}
    update_metrics(path, "k", {"tiny.composite": m}, None, {})  # --model composite ends first
    out = update_metrics(path, "k", {"tiny.rigid": m}, drop, {})  # then the full run
    assert out["tiny"] == {"composite": m, "rigid": m} and "gone" not in out
    assert json.loads(path.read_text())["tiny"] == out["tiny"]
    assert stale_entries(path, "other-config", {"tiny.rigid"}) == set()


# ----------------------------------------------------------------------------- report
@pytest.fixture(scope="module")
def report_ref(tmp_path_factory, install_ref):
    folder = tmp_path_factory.mktemp("report")
    w = folder / "work"
    shutil.copytree(install_ref, w / "install")
    _run("-q", "report", "--study", SMOKE, "--workdir", w, "--out", folder / "ref" /
         "index.html")
    return w, folder / "ref"


@pytest.mark.parametrize("sig", [INT, pytest.param(TERM, marks=pytest.mark.slow)])
def test_report_interrupted_reruns_to_the_same_page(tmp_path, report_ref, sig):
    w, ref = report_ref
    out = tmp_path / "page"
    args = ("report", "--study", SMOKE, "--workdir", w, "--out", out / "index.html")
    stage = _Stage("-v", *args)
    stage.wait_for(stage.logged(r"report: building the page"))
    _assert_interrupted(stage, sig, stage.signal(sig))
    assert not (out / "index.html").exists()
    if out.exists():
        _no_temp_files(out)
    _run(*args)
    assert _bytes(out, "*") == _bytes(ref, "*")


# ----------------------------------------------------------------------------- Optuna storage
@pytest.mark.parametrize("sig", [INT, TERM])
@pytest.mark.parametrize("call", ["storage", "study"])
def test_a_signal_inside_a_storage_query_waits_for_the_query(tmp_path, sig, call, caplog):
    """A signal that lands while SQLAlchemy runs a query (sent here from inside it) is raised
    when the storage call has returned: the write is complete, and no "Error closing cursor"
    traceback is logged (CI saw one when a SIGTERM cut a fetch short). Both ways in: the
    storage's own methods, and a Study's (through Optuna's cache and its private methods)."""
    import optuna
    import sqlalchemy

    from dlonid.interrupts import Terminated, handling_signals
    from dlonid.paths import sqlite_url
    from dlonid.tuning import storage

    st = storage(sqlite_url(tmp_path / "optuna.db"))
    study = optuna.create_study(study_name="s", storage=st)
    sent = []

    def send(*_args: object) -> None:
        if not sent:
            sent.append(sig)
            os.kill(os.getpid(), sig)

    sqlalchemy.event.listen(st.engine, "after_cursor_execute", send)
    try:
        with pytest.raises(Terminated if sig == TERM else KeyboardInterrupt) as raised, \
                handling_signals():
            if call == "storage":
                st.create_new_trial(study._study_id)
            else:
                study.get_trials()
    finally:
        sqlalchemy.event.remove(st.engine, "after_cursor_execute", send)
    assert sent and "Error closing cursor" not in caplog.text
    where = [f.filename for f in traceback.extract_tb(raised.value.__traceback__)]
    assert not [f for f in where if "sqlalchemy" in f], where  # raised after the query, not in it
    if call == "storage":  # the write that was under way is complete (read without the cache)
        assert len(st.get_all_trials(study._study_id)) == 1
    study.ask()  # and the storage goes on working


# ----------------------------------------------------------------------------- the MPC
@pytest.mark.parametrize("backend", ["rti", "fatrop", "ipopt"])
@pytest.mark.parametrize("ours", [True, False])
def test_a_signal_during_a_solve_is_an_interrupt_not_a_failure(backend, ours):
    """SIGINT while the TM-MPC solves, with dlonid's handlers (the CLI) or Python's own
    (library use: fatrop and IPOPT were measured to swallow that KeyboardInterrupt): the
    control step raises KeyboardInterrupt and no failure is counted."""
    from contextlib import nullcontext

    from dlonid.config import MpcConfig
    from dlonid.control.mpc import TmMpc
    from dlonid.interrupts import handling_signals
    from dlonid.models import RigidBodyModel

    from .test_control import Y0, _geom

    mpc = TmMpc(_geom(obstacles=((0.0, -0.3, 0.05),)), RigidBodyModel(3, 0), 1 / 30,
                MpcConfig(N=30, backend=backend))
    mpc.start(np.array([0.2, -0.6, 0.5]))
    mpc.control(Y0)
    timer = threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT))
    # Python's own handler (an earlier test's library may have left another one installed)
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt), (handling_signals() if ours else nullcontext()):
            timer.start()
            for _ in range(2000):
                mpc.control(Y0)
    finally:
        timer.join()
        signal.signal(signal.SIGINT, before)
    assert mpc.failures_ == 0


@pytest.mark.slow
def test_fit_maps_workers_stop_when_the_stage_is_killed(tmp_path, smoke_dataset, maps_ref):
    """kill -9 of fit-maps -j 2: its orphaned workers end within a second or so (mid-trial:
    the re-run marks that trial FAIL and redoes it), and the re-run ends with the
    uninterrupted maps."""
    w = _workdir(tmp_path / "w", smoke_dataset)
    args = ("fit-maps", "--study", SMOKE, "--workdir", w, "--trials", 2, "-j", 2)
    stage = _Stage(*args)
    stage.wait_for(lambda: _maps_trials(w / "maps") >= 1)
    kids = stage.signal(KILL)
    deadline = time.monotonic() + 20
    while any(_alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert kids and not any(_alive(k) for k in kids)
    _run(*args)
    _same_maps(w / "maps", maps_ref)


# ----------------------------------------------------------------------------- busy work dirs
def test_a_collect_on_a_busy_workdir_is_refused(tmp_path, tiny_study):
    from click.testing import CliRunner

    from dlonid.cli import cli
    from dlonid.locks import exclusive

    w = tmp_path / "w"
    with exclusive(w / ".collect.lock", "collect"):  # another collect holds the work dir
        r = CliRunner().invoke(cli, ["collect", "--study", str(tiny_study), "--workdir",
                                     str(w)])
    assert r.exit_code == 2 and "another collect is running" in r.output, r.output
    assert sorted(p.name for p in w.iterdir()) == [".collect.lock"]


# ----------------------------------------------------------------------------- lost interrupts
@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")  # the point
@pytest.mark.parametrize("sig", [INT, TERM])
def test_an_interrupt_swallowed_by_a_finaliser_still_stops_the_write(tmp_path, sig):
    """Python drops an exception raised in ``__del__`` or a weakref callback ("Exception ignored
    in ..."): a signal whose handler ran there (CI saw it in the report, inside a
    WeakValueDictionary callback) must not let the stage go on to commit its artifact. The
    atomic rename raises the recorded interrupt, and nothing is written."""
    from dlonid.atomic import write_text
    from dlonid.interrupts import Terminated, handling_signals

    class Finalised:
        def __del__(self) -> None:
            os.kill(os.getpid(), sig)  # the handler runs here; its raise is dropped

    target = tmp_path / "artifact.txt"
    with pytest.raises(Terminated if sig == TERM else KeyboardInterrupt), handling_signals():
        Finalised()  # collected at once: __del__ sends the signal
        write_text(target, "complete")
    assert not target.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("sig", [INT, TERM])
def test_an_error_caused_by_an_interrupt_is_an_interrupt(sig):
    """A signal landing in a C extension's import comes out as that library's ImportError
    caused by the interrupt (CI saw it in the report's first plot): exit 130 / 143, not 1."""
    from click.testing import CliRunner

    from dlonid.cli.app import DlonidGroup
    from dlonid.interrupts import Terminated

    group = DlonidGroup(name="g")

    @group.command()
    def boom() -> None:
        try:
            raise Terminated() if sig == TERM else KeyboardInterrupt()
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    r = CliRunner().invoke(group, ["boom"])
    assert r.exit_code == (143 if sig == TERM else 130), r.output
    assert "interrupted" in r.output
