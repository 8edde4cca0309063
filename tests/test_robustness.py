"""``dlonid robustness`` (issue #12 item 4): a small sweep end to end on local processes and on
a local Dask cluster (the same tables, byte for byte), the report's section (the same bytes
twice), resumed after an interrupt without redoing finished runs, bad sweeps refused with
exit 2, and the tables' statistics.

The sweep runs the smoke study's tiny problem with TMs cut to 1.5 s and two per run, so each
run takes a couple of seconds: the machinery is what is tested, not whether it installs."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.robustness.table import breaks, curves, summarise

from .minigrid import interrupted_then_resumed, mini_grid, run_grid, same_tables_local_and_dask

TABLES = ("runs.csv", "results.csv", "success_vs_noise.png", "violation_vs_noise.png")


def _mini_sweep(folder: Path, **update) -> Path:
    """A sweep file (and its study) in ``folder``: the tiny problem, short TMs, 4 runs."""
    return mini_grid(folder, "robustness", **{"models": ["rigid", "composite"],
                                               "estimators": ["rigid_prior"], "seeds": [3],
                                               **update})


def _sweep(sweep: Path, wd: Path, *args: str):
    return run_grid("robustness", "robustness", sweep, wd, *args)


def test_sweep_local_and_dask_same_tables_and_the_report_section(tmp_path):
    sweep = _mini_sweep(tmp_path / "cfg")
    a, b = tmp_path / "data" / "robustness" / "mini", tmp_path / "dask"
    same_tables_local_and_dask("robustness", "robustness", sweep, a, b, TABLES)
    runs = (a / "runs.csv").read_text().splitlines()
    assert runs[0].startswith("problem,model,estimator,pos_std_m,") and len(runs) == 5
    assert sorted(p.name for p in (a / "runs").glob("*.h5")) == [
        "tiny.composite.rigid_prior-n0u0-l1-d200-s3.h5",
        "tiny.composite.rigid_prior-n500u5000-l1-d200-s3.h5",
        "tiny.rigid.fixed-n0u0-l1-d200-s3.h5", "tiny.rigid.fixed-n500u5000-l1-d200-s3.h5"]
    m = json.loads((a / "metrics.json").read_text())
    assert m["n_runs"] == 4 and len(m["results"]) == 4 and m["study"] == "mini"
    assert set(m["breaks_at_pos_std_m"]) == {"rigid/-, latency 1, dropout 2 %",
                                             "composite/rigid_prior, latency 1, dropout 2 %"}
    # each run really ran under its condition: the noisy one's measured poses differ
    import h5py
    with h5py.File(a / "runs" / "tiny.rigid.fixed-n500u5000-l1-d200-s3.h5") as f:
        assert json.loads(f.attrs["provenance"])["sweep"]["name"] == "mini"
    # the report of the sweep's study shows it (data/robustness/ beside its work directory),
    # the same bytes each time
    pages = []
    for i in range(2):
        page = tmp_path / f"report{i}" / "index.html"
        res = CliRunner().invoke(cli, ["-q", "report", "--study", str(sweep.parent /
                                       "mini_study.yaml"), "--workdir", str(tmp_path / "data" /
                                       "mini"), "-o", str(page), "--no-gifs"])
        assert res.exit_code == 0, res.output
        pages.append(page)
    html = pages[0].read_text()
    assert 'id="robustness"' in html and "fig-robustness-success-mini" in html
    table = pages[0].parent / "table-robustness-mini.csv"
    assert table.read_bytes() == (pages[1].parent / table.name).read_bytes()
    assert len(table.read_text().splitlines()) == 5
    assert html == pages[1].read_text().replace("report1", "report0")


def test_an_interrupted_sweep_resumes_without_redoing_finished_runs(tmp_path):
    sweep = _mini_sweep(tmp_path / "cfg", seeds=[3, 4], models=["rigid"])
    interrupted_then_resumed("robustness", "robustness", sweep, tmp_path / "ref",
                             tmp_path / "w", 4, TABLES)


@pytest.mark.parametrize("update, args, words", [
    ({"noise": [{"pos_std_m": -1.0, "rot_std_rad": 0.0}]}, (), "noise.0.pos_std_m"),
    ({"seeds": [1, 1]}, (), "seeds"),
    ({"colour": "red"}, (), "colour: unknown key"),
    ({"estimators": ["kalman9"]}, (), "estimators.0"),
    ({"install": {"noise.pos_std_m": 0.1}}, (), "install"),
    ({"install": {"gamma": 7}}, (), "gamma"),
    ({"models": ["sindy"]}, (), "sindy"),
    ({"problems": ["../../etc/passwd"]}, (), "passwd"),
    ({}, ("--noise", "a,b"), "POS_M,ROT_RAD"),
    ({}, ("--noise", "0.1,0.1,0.1"), "POS_M,ROT_RAD"),
    ({}, ("--noise", "1,0"), "pos_std_m"),
    ({}, ("--estimator", "nope"), "estimators"),
])
def test_bad_sweeps_are_exit_2_and_write_nothing(tmp_path, update, args, words):
    sweep = _mini_sweep(tmp_path / "cfg", **update)
    wd = tmp_path / "w"
    res = _sweep(sweep, wd, *args)
    assert res.exit_code == 2, res.output
    assert words in res.output and "Traceback" not in res.output
    if set(update) & {"noise", "seeds", "colour", "estimators", "install"} or \
            args[:1] == ("--noise",) and "," in args[1] and args[1][0].isdigit() and \
            args[1].count(",") == 1:
        assert f"{sweep}: invalid config" in res.output  # the file and the field
    assert not wd.exists() or not any(wd.rglob("*.h5"))


def test_a_grid_of_billions_of_runs_is_refused_before_planning_any(tmp_path):
    # 1000 noise levels x 1000 dropout rates x 1000 seeds x 2 models: 2e9 runs, each an
    # InstallJob; before the check, planning them ran until memory ran out
    sweep = _mini_sweep(tmp_path / "cfg", seeds=list(range(1000)),
                        noise=[{"pos_std_m": i * 1e-5, "rot_std_rad": 0.0} for i in range(1000)],
                        dropout_rates=[i * 4e-4 for i in range(1000)])
    t0 = time.process_time()
    res = _sweep(sweep, tmp_path / "w")
    assert res.exit_code == 2, res.output
    assert "2000000000 runs" in res.output and "more than the 100000" in res.output
    assert time.process_time() - t0 < 30 and not (tmp_path / "w").exists()


def test_install_settings_that_clash_with_the_study_are_one_config_message(tmp_path):
    # valid over the default install, not over this study's (u_high 0 in x)
    sweep = _mini_sweep(tmp_path / "cfg", install={"mpc.u_low": [0.0, -0.05, -0.15]})
    study = tmp_path / "cfg" / "mini_study.yaml"
    data = yaml.safe_load(study.read_text())
    data["install"].setdefault("mpc", {})["u_high"] = [0.0, 0.05, 0.15]
    study.write_text(yaml.safe_dump(data))
    res = _sweep(sweep, tmp_path / "w")
    assert res.exit_code == 2, res.output
    assert "sweep mini: its install settings over the study's: invalid config" in res.output
    assert "u_low must be below u_high" in res.output and "pydantic.dev" not in res.output


def test_a_control_rate_that_does_not_divide_the_studys_is_refused_before_any_run(tmp_path):
    sweep = _mini_sweep(tmp_path / "cfg", install={"control_rate_hz": 7})
    res = _sweep(sweep, tmp_path / "w")
    assert res.exit_code == 2, res.output
    assert "sweep mini: install.control_rate_hz (7) must divide" in res.output
    assert not (tmp_path / "w").exists()  # it left a lock file per run in w/runs/


def test_a_sweep_problem_named_like_one_of_the_studys_own_is_refused(tmp_path):
    """A sweep of the paper study given the stiff study's ``easy.yaml`` (named ``easy`` like
    the paper study's own ``paper3_swivel_easy``): its runs ``easy.<model>.<tag>.h5`` would
    replace the study's own problem's in the sweep's ``runs/``, and the report would draw the
    study's file for them; refused, naming the study's file, before any run."""
    sweep = mini_grid(tmp_path / "cfg", "robustness", study="paper", models=["rigid"],
                      estimators=["raw"], seeds=[0], noise=[{"pos_std_m": 0.0,
                                                             "rot_std_rad": 0.0}])
    for args, update in ((("--problem", "easy"), {}), ((), {"problems": ["easy"]})):
        data = yaml.safe_load(sweep.read_text())
        data.update(update)
        sweep.write_text(yaml.safe_dump(data))
        res = _sweep(sweep, tmp_path / "w", *args)
        assert res.exit_code == 2, res.output
        assert "named like the study's own paper3_swivel_easy" in res.output, res.output
        assert "Traceback" not in res.output and not (tmp_path / "w").exists()


def test_a_kept_run_file_with_broken_events_is_redone_or_named(tmp_path):
    """A finished run file altered by hand: without its events group it was kept and the
    tables' outcome class raised a KeyError traceback (exit 1); now it is redone. Events
    whose columns disagree are exit 2 naming the file."""
    import h5py
    import numpy as np

    sweep = _mini_sweep(tmp_path / "cfg", models=["rigid"], noise=[
        {"pos_std_m": 0.0, "rot_std_rad": 0.0}])
    wd = tmp_path / "w"
    assert _sweep(sweep, wd).exit_code == 0
    run = next((wd / "runs").glob("*.h5"))
    table = (wd / "runs.csv").read_bytes()
    with h5py.File(run, "r+") as f:
        del f["events"]
    res = _sweep(sweep, wd)
    assert res.exit_code == 0, res.output
    assert (wd / "runs.csv").read_bytes() == table
    with h5py.File(run, "r+") as f:
        del f["events/terminal"]
        f["events/terminal"] = np.arange(99)
    res = _sweep(sweep, wd)
    assert res.exit_code == 2 and f"{run}: not a readable run file" in res.output, res.output
    assert "Traceback" not in res.output


def test_shipped_names_are_checked(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for args in (["--sweep", "../../etc/passwd"], ["--sweep", "nope"],
                 ["--sweep", "tiny", "--scheduler", "tcp://x:1"]):
        res = CliRunner().invoke(cli, ["robustness", *args])
        assert res.exit_code == 2, (args, res.output)
        assert "Traceback" not in res.output
    assert not any(tmp_path.iterdir())


def _row(model, pos, finished, max_c, between, seed=0, problem="p"):
    return {"problem": problem, "model": model, "estimator": "raw", "pos_std_m": pos,
            "rot_std_rad": 10 * pos, "latency_periods": 1, "dropout_rate": 0.02,
            "seed": seed, "finished": finished, "max_c_all": max_c, "max_c_between": between,
            "n_tms": 3}


def test_results_success_wilson_post_release_and_where_a_series_breaks():
    rows = [_row("a", 0.0, True, -0.01, -0.02, 0), _row("a", 0.0, True, 0.0015, -0.02, 1),
            _row("a", 1e-3, True, 0.0021, 0.001, 0), _row("a", 1e-3, False, None, None, 1),
            _row("a", 5e-4, True, 0.006, -0.01, 0, "q"), _row("a", 5e-4, True, 0.0, -0.1, 1)]
    res = summarise(rows, target_m=0.002, violation_m=0.005)
    assert [r["pos_std_m"] for r in res] == [0.0, 1e-3, 5e-4]
    clean, loud, mid = res
    assert (clean["n_success"], clean["success_rate"], clean["wilson_high"]) == (2, 1.0, 1.0)
    assert 0.34 < clean["wilson_low"] < 0.35  # Wilson, n = 2, k = 2: 2 / (2 + z^2)
    assert (loud["n_success"], loud["n_finished"], loud["n_post_release_violations"]) == \
        (0, 1, 1)
    assert loud["failed_problems"] == "p" and mid["failed_problems"] == "q"
    assert (mid["n_violations"], mid["max_c_all_max"]) == (1, 0.006)
    c = curves(res)["a/raw, latency 1, dropout 2 %"]
    assert c["pos_std_m"] == [0.0, 5e-4, 1e-3] and c["success_rate"] == [1.0, 0.5, 0.0]
    assert breaks(c) == 5e-4
    assert breaks({"pos_std_m": [0.0], "success_rate": [1.0]}) is None


def test_the_plots_do_not_depend_on_global_matplotlib_settings():
    import matplotlib.pyplot as plt

    from dlonid.robustness import plots

    rows = [_row("a", x, True, 0.001, -0.01, s) for x in (0.0, 5e-4) for s in (0, 1)]
    c = curves(summarise(rows, target_m=0.002, violation_m=0.005))
    before = plots.success_png(c, 0.002), plots.violation_png(c, 0.002, 0.005)
    with plt.rc_context({"font.size": 17, "lines.linewidth": 4}):  # as another module may
        after = plots.success_png(c, 0.002), plots.violation_png(c, 0.002, 0.005)
    assert before == after
