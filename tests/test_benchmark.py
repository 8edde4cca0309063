"""``dlonid benchmark``: a small suite end to end on local processes and on a local Dask
cluster (the same tables, byte for byte), resumed after an interrupt without redoing a
finished run, and the tables' statistics (issue #13).

The suite here is tiny's generation (3-terminal cases) run with a study whose TMs are cut to
1.5 s and two per run, so each run takes a few seconds: the machinery is what is tested, not
whether the cases install (the `tiny` suite with the smoke study is the slow test)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from dlonid.benchmark.table import classify, project, wilson
from dlonid.cli import cli

from .conftest import CONFIGS

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "SOURCE_DATE_EPOCH": "1700000000"}
TABLES = ("runs.csv", "results.csv")


def _mini_suite(folder: Path, n_cases: int = 2, models=("rigid",)) -> Path:
    """A suite file (and its study) in ``folder``: tiny's cases, short TMs."""
    folder.mkdir(parents=True, exist_ok=True)
    study = yaml.safe_load((CONFIGS / "study" / "smoke.yaml").read_text())
    study.update(name="mini")
    study["install"].update(N_bar=45, max_tms=2)
    (folder / "mini_study.yaml").write_text(yaml.safe_dump(study))
    suite = yaml.safe_load((CONFIGS / "suite" / "tiny.yaml").read_text())
    suite.update(name="mini", n_cases=n_cases, study="mini_study.yaml", models=list(models),
                 stdlo=None)
    path = folder / "mini.yaml"
    path.write_text(yaml.safe_dump(suite))
    return path


def _bench(suite: Path, wd: Path, *args: str):
    return CliRunner().invoke(cli, ["-q", "benchmark", "--suite", str(suite), "--workdir",
                                    str(wd), *args])


def test_benchmark_local_and_dask_give_the_same_tables(tmp_path):
    pytest.importorskip("distributed")
    suite = _mini_suite(tmp_path / "cfg")
    a, b = tmp_path / "data" / "benchmark" / "mini", tmp_path / "dask"
    res = _bench(suite, a)
    assert res.exit_code == 0, res.output
    res = _bench(suite, b, "--executor", "dask", "--jobs", "2")
    assert res.exit_code == 0, res.output
    for name in TABLES:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    runs = (a / "runs.csv").read_text().splitlines()
    assert runs[0].startswith("case,model,") and len(runs) == 3  # 2 cases x 1 model
    import json

    m = json.loads((a / "metrics.json").read_text())
    assert m["rigid"]["n_cases"] == 2 and 0 <= m["rigid"]["success_rate"] <= 1
    assert "max_c_all_p95" in m["rigid"] and m["projected_wall_s"]["1"] > 0
    assert sorted(p.name for p in (a / "runs").glob("*.h5")) == ["c000.rigid.h5",
                                                                  "c001.rigid.h5"]
    # the report of the suite's study shows it (data/benchmark/ beside its work directory)
    page = tmp_path / "report" / "index.html"
    res = CliRunner().invoke(cli, ["-q", "report", "--study", str(suite.parent /
                                   "mini_study.yaml"), "--workdir", str(tmp_path / "data" /
                                   "mini"), "-o", str(page), "--no-gifs"])
    assert res.exit_code == 0, res.output
    html = page.read_text()
    assert 'id="benchmark"' in html and "fig-benchmark-mini" in html
    assert (page.parent / "table-benchmark-mini.csv").is_file()


def test_an_interrupted_benchmark_resumes_without_redoing_finished_runs(tmp_path):
    suite = _mini_suite(tmp_path / "cfg", n_cases=3)
    ref, wd = tmp_path / "ref", tmp_path / "w"
    assert _bench(suite, ref).exit_code == 0
    cmd = [sys.executable, "-m", "dlonid.cli", "benchmark", "--suite", str(suite),
           "--workdir", str(wd)]
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    first = wd / "runs" / "c000.rigid.h5"
    deadline = time.monotonic() + 300
    while not first.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert first.exists(), proc.communicate()[1]
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and not (wd / "metrics.json").exists()
    done = {p.name: p.stat().st_mtime_ns for p in (wd / "runs").glob("*.h5")}
    assert "c000.rigid.h5" in done and len(done) < 3
    rerun = subprocess.run(cmd, env=ENV, capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr
    assert f"keeping {len(done)} finished run(s)" in rerun.stderr
    for name, mtime in done.items():  # not run again
        assert (wd / "runs" / name).stat().st_mtime_ns == mtime
    for name in TABLES:
        assert (wd / name).read_bytes() == (ref / name).read_bytes(), name


def test_bad_suites_and_models_are_exit_2(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for args in (["--suite", "../../etc/passwd"], ["--suite", "nope"],
                 ["--suite", "tiny", "--model", "sindy"],
                 ["--suite", "tiny", "--scheduler", "tcp://x:1"]):
        res = CliRunner().invoke(cli, ["benchmark", *args])
        assert res.exit_code == 2, (args, res.output)
        assert "Traceback" not in res.output
    assert not any(tmp_path.iterdir())


def test_wilson_interval_and_outcomes():
    lo, hi = wilson(19, 20)
    assert 0.763 < lo < 0.765 and 0.99 < hi <= 1.0  # 0.7639..0.9911 (Wilson, z = 1.96)
    assert wilson(0, 10)[0] == 0.0 and 0.277 < wilson(0, 10)[1] < 0.278  # z^2 / (n + z^2)
    assert classify({"finished": True, "max_c_all": 0.001}, []) == "success"
    assert classify({"finished": True, "max_c_all": 0.006}, []) == "violation"
    assert classify({"finished": False, "reason": "simulation failed: x"}, []) == "divergence"
    assert classify({"finished": False, "reason": "infeasible order: terminals 1, 2 failed"},
                    [1, 2, 1, 2]) == "infeasible order"
    stuck = {"finished": False, "reason": "TM limit (12) reached"}
    assert classify(stuck, [0, 1, 1, 1]) == "stuck in a local minimum"
    assert classify(stuck, [1, 0, 1]) == "TM limit"
    assert project([10.0, 10.0, 5.0, 5.0], 2) == 15.0


@pytest.mark.slow
def test_the_tiny_suite_end_to_end(tmp_path):
    res = CliRunner().invoke(cli, ["-q", "benchmark", "--suite", "tiny", "--workdir",
                                   str(tmp_path)])
    assert res.exit_code == 0, res.output
    rows = (tmp_path / "results.csv").read_text().splitlines()
    assert [r.split(",")[0] for r in rows[1:]] == ["rigid", "composite"]
