"""``dlonid benchmark``: a small suite end to end on local processes and on a local Dask
cluster (the same tables, byte for byte), resumed after an interrupt without redoing a
finished run, and the tables' statistics (issue #13).

The suite here is tiny's generation (3-terminal cases) run with a study whose TMs are cut to
1.5 s and two per run, so each run takes a few seconds: the machinery is what is tested, not
whether the cases install (the `tiny` suite with the smoke study is the slow test)."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from dlonid.benchmark.table import classify, project, wilson
from dlonid.cli import cli

from .minigrid import interrupted_then_resumed, mini_grid, run_grid, same_tables_local_and_dask

TABLES = ("runs.csv", "results.csv")


def _mini_suite(folder: Path, n_cases: int = 2, models=("rigid",)) -> Path:
    """A suite file (and its study) in ``folder``: tiny's cases, short TMs."""
    return mini_grid(folder, "suite", n_cases=n_cases, models=list(models), stdlo=None)


def _bench(suite: Path, wd: Path, *args: str):
    return run_grid("benchmark", "suite", suite, wd, *args)


def test_benchmark_local_and_dask_give_the_same_tables(tmp_path):
    suite = _mini_suite(tmp_path / "cfg")
    a, b = tmp_path / "data" / "benchmark" / "mini", tmp_path / "dask"
    same_tables_local_and_dask("benchmark", "suite", suite, a, b, TABLES)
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
    done = interrupted_then_resumed("benchmark", "suite", suite, tmp_path / "ref",
                                    tmp_path / "w", 3, TABLES)
    assert "c000.rigid.h5" in done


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
