"""dlonid.executor: the one executor of collect, fit-maps and run-install (local processes,
inline, or Dask), and run-install on Dask giving the runs local processes give."""

from __future__ import annotations

import json
import os
import signal

import pytest
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.errors import ConfigError
from dlonid.executor import open_executor

from .conftest import CONFIGS

SMOKE = str(CONFIGS / "study" / "smoke.yaml")


def test_local_pool_runs_in_spawned_workers_that_ignore_sigint():
    with open_executor("local", 2, n_tasks=5) as ex:
        assert (ex.kind, ex.slots, ex.inline) == ("local", 2, False)
        got = sorted(ex.imap_unordered(pow, ((2, i) for i in range(5)), in_flight=1))
        pids = {ex.submit(os.getpid).result() for _ in range(4)}
        handler = ex.submit(signal.getsignal, signal.SIGINT).result()
    assert got == [1, 2, 4, 8, 16]
    assert os.getpid() not in pids
    assert handler == signal.SIG_IGN


def test_one_job_or_one_task_runs_inline():
    for jobs, n_tasks in ((1, 5), (4, 1)):
        with open_executor("local", jobs, n_tasks=n_tasks) as ex:
            assert ex.inline and ex.slots == 1
            assert list(ex.imap_unordered(pow, [(3, 2)])) == [9]
            assert ex.submit(os.getpid).result() == os.getpid()


def test_an_error_in_a_worker_reaches_the_caller_and_stops_the_pool():
    with pytest.raises(ZeroDivisionError), open_executor("local", 2) as ex:
        list(ex.imap_unordered(divmod, [(1, 1), (1, 0), (2, 1)]))


def test_refusals():
    with pytest.raises(ConfigError, match="unknown executor"), open_executor("threads", 2):
        pass
    with pytest.raises(ConfigError, match="needs the dask executor"), \
            open_executor("local", 2, scheduler="tcp://127.0.0.1:1"):
        pass


@pytest.mark.parametrize("stage", ["fit-maps", "run-install"])
def test_scheduler_without_dask_is_a_usage_error(tmp_path, stage):
    r = CliRunner().invoke(cli, [stage, "--study", SMOKE, "--workdir", str(tmp_path),
                                 "--scheduler", "tcp://127.0.0.1:1"])
    assert r.exit_code == 2 and "--scheduler needs --executor dask" in r.output


def test_run_install_on_dask_gives_the_local_runs(tmp_path):
    """The same run, one task on a local Dask cluster and inline: equal metrics (timings
    aside), and the run file written in this process; the log line says where it ran."""
    pytest.importorskip("distributed")
    metrics = {}
    for name, extra, where in (("local", [], "on 1 process(es) into"),
                               ("dask", ["--executor", "dask", "-j", "1"],
                                "on a local Dask cluster of 1 worker(s) into")):
        w = tmp_path / name
        r = CliRunner().invoke(cli, ["run-install", "--study", SMOKE, "--workdir", str(w),
                                     "--model", "rigid", *extra])
        assert r.exit_code == 0, r.output
        assert f"run-install: 1 run(s) (tiny.rigid) {where}" in r.output
        assert (w / "install" / "tiny.rigid.h5").is_file()
        m = json.loads((w / "install" / "metrics.json").read_text())["tiny"]["rigid"]
        metrics[name] = {k: v for k, v in m.items() if "ms" not in k and k != "wall_s"}
    assert metrics["local"] == metrics["dask"]
    assert metrics["local"]["finished"] is True


@pytest.mark.slow  # ~40 s: two fit-maps runs and a cluster
def test_fit_maps_on_dask_gives_the_local_maps(tmp_path, smoke_dataset):
    """ĥ and Ĥ tuned on two workers of a local Dask cluster and of the local pool: the same
    networks' test errors and hyperparameters (the Optuna storage is in the work directory,
    which the local cluster's workers see)."""
    pytest.importorskip("distributed")
    out = {}
    for name, extra in (("local", []), ("dask", ["--executor", "dask"])):
        w = tmp_path / name
        w.mkdir()
        (w / "dataset.h5").symlink_to(smoke_dataset)
        r = CliRunner().invoke(cli, ["-q", "fit-maps", "--study", SMOKE, "--workdir", str(w),
                                     "--trials", "2", "-j", "2", *extra])
        assert r.exit_code == 0, r.output
        m = json.loads((w / "maps" / "metrics.json").read_text())
        out[name] = {role: {k: v for k, v in m[role].items() if "seconds" not in k}
                     for role in ("h", "H", "hH")}
    assert out["local"] == out["dask"]
