"""Fast tests of the probe harness itself (probes/): the probe list, one real probe, and that a
failing check, a write outside the work dir and a changed result are reported as failures.
The full probe run is ``python probes/run.py`` (minutes), not part of the test suite."""

from __future__ import annotations

import json
import sys

import pytest

from probes import run
from probes.cases import GROUPS, all_probes
from probes.checks import cli, expect
from probes.compare import compare_dirs
from probes.harness import Proc, Sandbox, Settings


@pytest.fixture(autouse=True)
def _python():
    Settings.python = sys.executable


def test_list_has_150_unique_ids_in_every_group(capsys):
    assert run.main(["--list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    ids = [ln.split("\t")[0] for ln in lines[:-1]]
    assert len(ids) >= 150
    assert len(set(ids)) == len(ids)
    assert {p.group for p in all_probes()} == set(GROUPS)
    assert all(p.desc and "\n" not in p.desc for p in all_probes())


def test_a_cheap_probe_passes_on_a_good_case(tmp_path):
    probe = next(p for p in all_probes() if p.id == "misc-version")
    res, _ = run.run_one(probe, tmp_path)
    assert res.ok, res.reason


def test_a_wrong_expectation_is_reported_as_fail(tmp_path):
    probe = cli("selftest-wrong", "misc", "--version is exit 2 (it is not)", ["--version"], 2)
    res, _ = run.run_one(probe, tmp_path)
    assert not res.ok
    assert "exit 0, expected 2" in res.reason
    rows = [{"id": probe.id, "group": "misc", "ok": res.ok, "reason": res.reason,
             "seconds": 0.1}]
    assert "FAIL" in run.table(rows)
    assert run.summary(rows, 1.0).endswith("tried 1, passed 0, failed 1 (1 s)")


def test_traceback_and_writes_outside_the_work_dir_fail(tmp_path):
    sb = Sandbox(tmp_path / "p")
    ok = Proc(["x"], 2, "", "dlonid: error: bad thing in x.yaml\n", 0.1)
    assert expect(ok, 2, sb, mention=["x.yaml"]).ok
    assert not expect(ok, 2, sb, mention=["y.yaml"]).ok
    tb = Proc(["x"], 1, "", "Traceback (most recent call last):\nValueError: boom\n", 0.1)
    res = expect(tb, 1, sb)
    assert not res.ok and "ValueError: boom" in res.reason
    (sb.cwd / "escaped.txt").write_text("x")
    (sb.work / "inside.txt").write_text("x")
    res = expect(Proc(["x"], 0, "", "", 0.1), 0, sb)
    assert not res.ok and "cwd/escaped.txt" in res.reason


def test_compare_ignores_wall_time_but_not_results(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d, err, wall in ((a, 0.5, 1.0), (b, 0.5, 9.0)):
        (d / "maps").mkdir(parents=True)
        (d / "maps" / "metrics.json").write_text(json.dumps(
            {"h": {"trans_err_m": err}, "wall_time_s": wall, "provenance": {"t": wall}}))
    assert compare_dirs(a, b, "maps") is None
    (b / "maps" / "metrics.json").write_text(json.dumps({"h": {"trans_err_m": 0.6}}))
    assert "trans_err_m" in compare_dirs(a, b, "maps")
    (b / "maps" / "extra.csv").write_text("x\n")
    assert "extra" in compare_dirs(a, b, "maps")


def test_compare_main_reports_each_arrays_largest_difference(tmp_path, capsys):
    """``python probes/compare.py REF GOT`` (the before/after check of a refactor, recorded in
    docs/notes): equal files say so, a run file's arrays give their largest difference, a
    changed non-finite value is "differs", and wall times are not compared."""
    import h5py
    import numpy as np

    from probes.compare import main

    for root, dy, c_last in ((tmp_path / "a", 0.0, np.inf), (tmp_path / "b", 3e-7, np.nan)):
        (root / "install").mkdir(parents=True)
        (root / "install" / "metrics.json").write_text('{"x": 1, "wall_time_s": 2}')
        with h5py.File(root / "install" / "p.rigid.h5", "w") as f:
            f["y"] = np.array([0.0, 1.0 + dy, np.nan])
            f["c"] = np.array([-1.0, c_last])
            f["solve_ms"] = np.random.default_rng().random(2)
    assert main([str(tmp_path / "a"), str(tmp_path / "b")]) == 1
    out = capsys.readouterr().out
    assert "install/metrics.json: equal" in out
    line = next(ln for ln in out.splitlines() if ln.startswith("install/p.rigid.h5"))
    assert "y 3.00e-07" in line and "c differs" in line and "solve_ms" not in line
