"""`collect`: processing against analytic signals; determinism, resume and atomicity."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from dlonid.collect import (
    CollectJob,
    collect,
    process_recording,
    simulate_trajectory,
    trajectory_seed,
)
from dlonid.config import CollectConfig, load_study
from dlonid.dataset import TrajectoryStore, read_dataset

from .conftest import write_study


def test_process_recording_analytic():
    """A smooth signal survives the zero-phase filter, and its central difference is the
    analytic derivative; samples start at the trim and are 1/F_c apart."""
    c = CollectConfig(duration_s=6.0, trim_s=(1.0, 2.0), end_margin_s=0.5)
    rate = 240
    t = np.arange(6 * rate + 1) / rate
    y = np.stack([0.02 * t + 0.1, 0.3 * np.sin(0.5 * t), -0.05 * t**2], axis=1)
    ys, ydots, xs = process_recording(y, y[:, :1], 1.5, c, rate)
    ts = 1.5 + np.arange(ys.shape[0]) / 30
    assert ys.shape == (int(3.5 * 30), 3)
    expected = np.stack([0.02 * ts + 0.1, 0.3 * np.sin(0.5 * ts), -0.05 * ts**2], axis=1)
    # measured: 2.7e-8 (filtered y), 5.2e-7 (its central difference), 9e-10 (x); ~10x that
    np.testing.assert_allclose(ys, expected, atol=3e-7)
    dexp = np.stack([np.full_like(ts, 0.02), 0.15 * np.cos(0.5 * ts), -0.1 * ts], axis=1)
    np.testing.assert_allclose(ydots, dexp, atol=5e-6)
    np.testing.assert_allclose(xs[:, 0], expected[:, 0], atol=1e-8)


def test_filter_removes_high_frequency():
    c = CollectConfig(duration_s=6.0, trim_s=(1.0, 2.0), end_margin_s=0.5)
    t = np.arange(6 * 240 + 1) / 240
    y = (0.01 * np.sin(2 * np.pi * 40 * t))[:, None]
    ys, _, _ = process_recording(y, y, 1.0, c, 240)
    assert np.abs(ys).max() < 1e-5


def test_trajectory_seeds_are_distinct():
    seeds = {trajectory_seed(0, i) for i in range(1000)}
    assert len(seeds) == 1000 and trajectory_seed(0, 5) != trajectory_seed(1, 5)


def test_trajectory_is_pure(tiny_study):
    s = load_study(tiny_study)
    job = CollectJob(s.dlon, s.config.sim, s.config.collect, s.config.seed)
    a = simulate_trajectory(job, 2)
    simulate_trajectory(job, 0)
    b = simulate_trajectory(job, 2)
    assert all(np.array_equal(a[k], b[k]) for k in a)
    u_lo, u_hi = np.array(s.config.collect.u_low), np.array(s.config.collect.u_high)
    assert np.all(a["u"] >= u_lo) and np.all(a["u"] <= u_hi)
    assert 0.2 <= a["trim_s"] <= 0.5
    # x's held-terminal pose equals the held terminal's columns of y
    h = s.config.collect.held_terminal
    np.testing.assert_allclose(a["x"][:, :3], a["y"][:, 3 * h:3 * h + 3], atol=1e-12)


def _collect(path, tmp, jobs=1, interrupt_after=None):
    s = load_study(path)
    job = CollectJob(s.dlon, s.config.sim, s.config.collect, s.config.seed)
    store = TrajectoryStore(tmp / ".partial", job.key()).open()
    progress = None
    if interrupt_after is not None:
        def progress(done, total):
            if done >= interrupt_after:
                raise KeyboardInterrupt
    return collect(s, store, jobs=jobs, progress=progress)


def _same(a, b):
    return all(np.array_equal(getattr(a, k), getattr(b, k))
               for k in ("y", "ydot", "x", "u", "t", "split", "traj_seed", "trim_s"))


def test_deterministic_regardless_of_jobs(tmp_path, tiny_study):
    one = _collect(tiny_study, tmp_path / "a", jobs=1)
    two = _collect(tiny_study, tmp_path / "b", jobs=2)
    assert _same(one, two)
    assert one.y.shape == (4, 37, 9) and one.x.shape == (4, 37, 33)
    assert one.state_names[:3] == ("x0", "y0", "theta0")


def test_resume_after_interrupt_gives_same_arrays(tmp_path, tiny_study):
    full = _collect(tiny_study, tmp_path / "full")
    with pytest.raises(KeyboardInterrupt):
        _collect(tiny_study, tmp_path / "cut", interrupt_after=2)
    assert len(list((tmp_path / "cut" / ".partial").glob("traj_*.npz"))) == 2
    resumed = _collect(tiny_study, tmp_path / "cut")
    assert _same(full, resumed)


def test_changed_config_discards_partial(tmp_path, tiny_study):
    with pytest.raises(KeyboardInterrupt):
        _collect(tiny_study, tmp_path / "w", interrupt_after=2)
    other = write_study(tmp_path, name="other", u_high=[0.02, 0.02, 0.1])
    s = load_study(other)
    key = CollectJob(s.dlon, s.config.sim, s.config.collect, s.config.seed).key()
    assert TrajectoryStore(tmp_path / "w" / ".partial", key).open().done() == set()


def test_killed_cli_run_resumes_and_is_atomic(tmp_path):
    """SIGKILL mid-run: no dataset at the final path; re-running completes with the same
    arrays as an uninterrupted run."""
    study = write_study(tmp_path, n_trajectories=8, duration_s=3.0)
    exe = [sys.executable, "-m", "dlonid.cli", "-q", "collect", "--study", str(study)]
    ref = tmp_path / "ref"
    subprocess.run(exe + ["--workdir", str(ref)], check=True, timeout=300)
    work = tmp_path / "killed"
    proc = subprocess.Popen(exe + ["--workdir", str(work)])
    partial = work / ".collect-partial"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if len(list(partial.glob("traj_*.npz"))) >= 2:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not (work / "dataset.h5").exists()
    subprocess.run(exe + ["--workdir", str(work)], check=True, timeout=300)
    assert not partial.exists()
    assert _same(read_dataset(ref / "dataset.h5"), read_dataset(work / "dataset.h5"))


def test_dask_executor_gives_the_same_bytes(tmp_path, tiny_study, monkeypatch):
    """docs/architecture.md#executors: the same per-trajectory function on a local Dask cluster
    (Client()) writes
    the same dataset file, byte for byte, as local processes (same --jobs: the resolved
    config, jobs included, is recorded in the file's provenance; SOURCE_DATE_EPOCH fixes
    its created_utc)."""
    pytest.importorskip("distributed")
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    from click.testing import CliRunner

    from dlonid.cli import cli

    out = {}
    for name, extra in (("local", ["-j", "2"]), ("dask", ["--executor", "dask", "-j", "2"])):
        r = CliRunner().invoke(cli, ["collect", "--study", str(tiny_study), "--workdir",
                                     str(tmp_path / name), *extra])
        assert r.exit_code == 0, r.output
        out[name] = (tmp_path / name / "dataset.h5").read_bytes()
    assert "local Dask cluster of 2 worker(s)" in r.output
    assert out["local"] == out["dask"]


def test_dask_executor_refusals(tmp_path, tiny_study, monkeypatch):
    pytest.importorskip("distributed")
    from click.testing import CliRunner

    import dlonid.executor
    from dlonid.cli import cli

    args = ["collect", "--study", str(tiny_study), "--workdir", str(tmp_path / "w")]
    r = CliRunner().invoke(cli, [*args, "--scheduler", "tcp://127.0.0.1:1"])
    assert r.exit_code == 2 and "--scheduler needs --executor dask" in r.output
    monkeypatch.setattr(dlonid.executor, "DASK_CONNECT_TIMEOUT_S", 1)
    r = CliRunner().invoke(cli, [*args, "--executor", "dask", "--scheduler",
                                 "tcp://127.0.0.1:1"])
    assert r.exit_code == 1 and "cannot reach the Dask scheduler" in r.output, r.output
    assert "Traceback" not in r.output and not (tmp_path / "w" / "dataset.h5").exists()


def test_created_utc_follows_source_date_epoch(monkeypatch):
    from dlonid.provenance import created_utc

    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    assert created_utc() == "1970-01-01T00:00:00Z"
    monkeypatch.delenv("SOURCE_DATE_EPOCH")
    assert created_utc().startswith("20") and created_utc().endswith("Z")
