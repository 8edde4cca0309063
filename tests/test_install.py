"""Install-DLON (Algorithm 1) in closed loop with the simulator, and `dlonid run-install`."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.config import InstallConfig, ProblemConfig, SimConfig, load_dlon, load_study
from dlonid.control.install import install_dlon
from dlonid.control.run import load_problem
from dlonid.errors import ConfigError
from dlonid.sim.model import build_model, terminal_poses

from .conftest import ROOT

TINY = ROOT / "dlonid" / "configs" / "problems" / "tiny.yaml"


@pytest.fixture(scope="module")
def tiny() -> tuple[ProblemConfig, object]:
    problem, dlon, _ = load_problem(str(TINY))
    return problem, dlon


def _install(problem, dlon, model="composite", **cfg):
    cfg = {"N_bar": 600, "max_tms": 6, **cfg}
    return install_dlon(problem, dlon, SimConfig(), InstallConfig(**cfg), model)


def _drift_from_events(run) -> np.ndarray:
    """Post-release drift recomputed from the event list alone: for each release, the largest
    planar displacement of a terminal not yet mated (the mate events say which) between the
    release sample and the next 'settled' sample."""
    mated, start, out = set(), None, []
    for e in run.events:
        if e.kind == "mate":
            mated.add(e.terminal)
        elif e.kind == "release":
            start = e.k
        elif e.kind == "settled" and start is not None:
            free = [t for t in range(run.n_terminals) if t not in mated]
            out.append(max((float(np.linalg.norm(run.y[e.k, t, :2] - run.y[start, t, :2]))
                            for t in free), default=0.0))
            start = None
    return np.array(out)


@pytest.mark.parametrize("model", ["rigid", "composite", "composite_guarded"])
def test_smoke_problem_is_installed(tiny, model):
    run = _install(*tiny, model=model)
    m = run.metrics()
    assert run.finished and m["n_mated"] == 3 and m["n_tms"] == 3, run.reason
    assert m["max_c_all"] < 0 and m["solver_failures"] == 0
    kinds = [e.kind for e in run.events]
    assert kinds.count("grasp") == kinds.count("mate") == kinds.count("release") == 3
    drift = run.release_drift()  # one per release; none free after the last
    want = _drift_from_events(run)
    assert drift.shape == (3,) and drift[2] == 0
    np.testing.assert_allclose(drift, want, rtol=0, atol=1e-12)
    assert m["max_release_drift_m"] == pytest.approx(want.max(), abs=1e-6)  # rounded to 1 um
    # the recording: alpha is 1 at each grasp and decays only for the composite model
    starts = [e.k for e in run.events if e.kind == "grasp"]
    assert np.all(run.alpha[starts] == 1.0)
    ctl = run.phase == 1
    assert (run.alpha[ctl].min() < 0.9) == (model != "rigid")
    assert np.all(np.isfinite(run.y)) and run.y.shape == (len(run.t), 3, 3)
    # the cable's recorded state (for drawing) reproduces the measured terminal poses, to
    # within one physics step of motion (PyBullet's link states come from inside the step)
    model_ = build_model(tiny[1], 1 / 240)
    assert run.base_pose.shape == (len(run.t), 3)
    assert run.q.shape == (len(run.t), model_.n_joints)
    for i in np.linspace(0, len(run.t) - 1, 7).astype(int):
        fk = terminal_poses(model_, run.base_pose[i], run.q[i])
        assert np.abs(fk[:, :2] - run.y[i, :, :2]).max() < 5e-4
        assert np.abs(np.angle(np.exp(1j * (fk[:, 2] - run.y[i, :, 2])))).max() < 5e-3


def test_a_terminal_inside_a_clearance_is_pulled_out_by_another(tiny):
    problem, dlon = tiny
    d = problem.model_dump()
    # an obstacle 75 mm from terminal 2 (clearance radius 82 mm): it starts ungraspable
    d["obstacles"] = [{"x": -0.022, "y": 0.296, "r": 0.03}]
    run = _install(ProblemConfig.model_validate(d), dlon)
    selects = [e.terminal for e in run.events if e.kind == "select"]
    assert run.between_c[0] > 0 and selects[0] != 2
    assert run.c_terminal[0, 2] > 0 and run.c_terminal[run.between_k[1], 2] < 0
    assert run.finished and 2 in run.mated


def test_a_run_that_cannot_finish_ends_cleanly(tiny):
    run = _install(*tiny, N_bar=5, max_tms=2)
    assert not run.finished and run.reason.startswith("TM limit")
    m = run.metrics()
    assert m["finished"] is False and m["n_tms"] == 2
    assert [e.kind for e in run.events].count("give_up") == 2


def test_the_cable_lengths_are_computed_once_per_run(tiny, monkeypatch):
    """The MPC's bound and the planner's reach share one (n_t, n_t) matrix of cable lengths
    (it was computed twice)."""
    import dlonid.control.install as install_mod

    calls = []
    real = install_mod.cable_lengths
    monkeypatch.setattr(install_mod, "cable_lengths", lambda m: calls.append(1) or real(m))
    _install(*tiny, N_bar=5, max_tms=1)
    assert len(calls) == 1


def test_install_config_is_validated():
    with pytest.raises(ValueError, match="contain u = 0"):
        InstallConfig(mpc={"u_low": [0.01, -0.05, -0.3]})
    with pytest.raises(ValueError):
        InstallConfig(modles=["rigid"])
    assert load_study("stiff").config.install.problems == ["easy", "rotated", "obstacles",
                                                           "wall"]
    assert load_study("paper").config.install.problems == [
        "paper3_swivel_easy", "paper3_swivel_rotated", "paper3_swivel_obstacles",
        "paper3_swivel_wall"]


def test_shipped_problems_are_valid():
    for name in ("easy", "rotated", "obstacles", "wall", "tiny"):
        problem, dlon, _ = load_problem(name)
        assert problem.name == name and len(problem.receptacles) == 3


def test_a_problem_naming_a_missing_terminal_is_refused(tmp_path):
    d = yaml.safe_load(TINY.read_text())
    d["receptacles"][0]["terminal"] = 7
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(d))
    with pytest.raises(ConfigError, match="receptacles.0.terminal"):
        load_problem(str(path))


# ----------------------------------------------------------------------------- CLI
def test_run_install_cli_writes_runs_and_merges_metrics(tmp_path):
    wd = tmp_path / "w"
    r = CliRunner().invoke(cli, ["-q", "run-install", "--study", "smoke", "--workdir", str(wd),
                                 "--model", "composite"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(cli, ["-q", "run-install", "--study", "smoke", "--workdir", str(wd),
                                 "--model", "rigid"])
    assert r.exit_code == 0, r.output
    m = json.loads((wd / "install" / "metrics.json").read_text())
    for model in ("rigid", "composite"):
        e = m["tiny"][model]
        for key in ("finished", "max_c_between", "final_c", "max_c_all", "n_tms", "time_s",
                    "solve_ms_median", "solve_ms_p95", "solver_failures"):
            assert key in e
        assert e["finished"] is True
    assert m["paper_table3"]["obstacles"]["rigid"] == {"finished": False}
    with h5py.File(wd / "install" / "tiny.composite.h5") as f:
        assert f.attrs["schema"] == "dlonid.install" and f.attrs["schema_version"] == 1
        n = len(f["t"])
        assert f["y"].shape == (n, 3, 3) and f["u"].shape == (n, 3)
        for name in ("held", "alpha", "c", "solve_ms", "c_terminal"):
            assert f[name].shape[0] == n
        kinds = [k.decode() if isinstance(k, bytes) else k for k in f["events/kind"][()]]
        assert {"grasp", "mate", "release"} <= set(kinds)
        assert json.loads(f.attrs["metrics"])["finished"] is True
    assert not list((wd / "install").glob(".*tmp*"))  # written atomically
    # a re-run resumes: both runs are kept (same configuration), metrics unchanged
    before = (wd / "install" / "tiny.rigid.h5").stat().st_mtime_ns
    r = CliRunner().invoke(cli, ["run-install", "--study", "smoke", "--workdir", str(wd)])
    assert r.exit_code == 0 and "keeping 2 finished run(s)" in r.output, r.output
    assert (wd / "install" / "tiny.rigid.h5").stat().st_mtime_ns == before
    m2 = json.loads((wd / "install" / "metrics.json").read_text())
    assert {k: m2["tiny"][k] for k in m2["tiny"]} == m["tiny"]
    # a study listing fewer models keeps those runs and drops the others from metrics.json
    data = yaml.safe_load((ROOT / "dlonid" / "configs" / "study" / "smoke.yaml").read_text())
    data["install"]["models"] = ["rigid"]
    data["dlon"] = str(ROOT / "dlonid" / "configs" / "dlon" / f"{data['dlon']}.yaml")
    data["install"]["problems"] = [str(ROOT / "dlonid" / "configs" / "problems" / f"{p}.yaml")
                                   for p in data["install"]["problems"]]
    fewer = tmp_path / "fewer.yaml"
    fewer.write_text(yaml.safe_dump(data))
    r = CliRunner().invoke(cli, ["run-install", "--study", str(fewer), "--workdir", str(wd)])
    assert r.exit_code == 0 and "keeping 1 finished run(s)" in r.output, r.output
    assert list(json.loads((wd / "install" / "metrics.json").read_text())["tiny"]) == ["rigid"]
    # --force redoes a run; another configuration (here the seed) redoes every run
    r = CliRunner().invoke(cli, ["-q", "run-install", "--study", "smoke", "--workdir", str(wd),
                                 "--model", "rigid", "--force"])
    assert r.exit_code == 0 and (wd / "install" / "tiny.rigid.h5").stat().st_mtime_ns > before
    r = CliRunner().invoke(cli, ["run-install", "--study", "smoke", "--workdir", str(wd),
                                 "--model", "rigid", "--seed", "7"])
    assert r.exit_code == 0 and "keeping" not in r.output, r.output
    m3 = json.loads((wd / "install" / "metrics.json").read_text())
    assert list(m3["tiny"]) == ["rigid"] and m3["provenance"]["seed"] == 7


def test_run_install_cli_refuses_an_unknown_problem(tmp_path):
    r = CliRunner().invoke(cli, ["run-install", "--study", "smoke", "--workdir", str(tmp_path),
                                 "--problem", "no_such_problem"])
    assert r.exit_code == 2 and "no_such_problem" in r.output


def test_dlon_is_resolved_for_the_smoke_study():
    dlon, _ = load_dlon("paper3")
    assert dlon.n_terminals == 3


def test_a_four_terminal_tree_is_installed_whatever_the_terminal_order():
    """Nothing assumes 3 terminals or an order: problem tree4_turn (DLON tree4, a branch
    leaving mid-trunk) has receptacles for terminals 3, 1 and 0 only, its goals the DLON at
    rest turned by 0.25 rad. Terminal 2 has no receptacle: it is never selected, stays free."""
    problem, dlon, _ = load_problem("tree4_turn")
    run = _install(problem, dlon)
    assert run.finished and run.mated == (0, 1, 3), run.reason
    assert run.y.shape[1:] == (4, 3) and run.c_terminal.shape[1] == 4
    selected = [e.terminal for e in run.events if e.kind == "select"]
    assert 2 not in selected and selected[0] != 0
    assert run.metrics()["max_c_all"] < 0
    for t in (0, 1, 3):  # every installed terminal ends at its goal (5 mm)
        assert np.hypot(*(run.y[-1, t, :2] - np.array(run.goals[t][:2]))) < 5e-3


def test_a_problem_or_model_given_twice_is_run_once(tmp_path):
    from dlonid.control.run import plan_jobs

    study = load_study("smoke")
    jobs = plan_jobs(study, ["tiny", "tiny", str(TINY)], ["rigid", "composite", "rigid"])
    assert [j.key for j in jobs] == ["tiny.rigid", "tiny.composite"]
    other = tmp_path / "other.yaml"  # another problem that is also named tiny
    data = yaml.safe_load(TINY.read_text())
    data["dlon"] = str(ROOT / "dlonid" / "configs" / "dlon" / f"{data['dlon']}.yaml")
    data["r_t"] = data.get("r_t", 0.05) * 1.01
    other.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="also named 'tiny'"):
        plan_jobs(study, ["tiny", str(other)], ["rigid"])


@pytest.mark.parametrize("text", ["[1, 2]\n", '"x"\n'])
def test_a_metrics_json_that_is_not_an_object_is_refused_before_any_run(tmp_path, text):
    ins = tmp_path / "w" / "install"
    ins.mkdir(parents=True)
    (ins / "metrics.json").write_text(text)
    r = CliRunner().invoke(cli, ["run-install", "--study", "smoke", "--workdir",
                                 str(tmp_path / "w"), "--model", "rigid"])
    assert r.exit_code == 2 and "Traceback" not in r.output, r.output
    assert str(ins / "metrics.json") in r.output and "move or delete it" in r.output
    assert (ins / "metrics.json").read_text() == text and not list(ins.glob("*.h5"))


def test_a_run_being_run_elsewhere_is_refused_and_other_runs_are_not(tmp_path):
    from dlonid.locks import exclusive

    wd = tmp_path / "w"
    with exclusive(wd / "install" / ".tiny.rigid.lock", "run-install"):  # another process
        r = CliRunner().invoke(cli, ["run-install", "--study", "smoke", "--workdir", str(wd)])
        assert r.exit_code == 2 and "tiny.rigid is running" in r.output, r.output
        assert not list((wd / "install").glob("*.h5"))
        assert not (wd / "install" / "metrics.json").exists()
        r = CliRunner().invoke(cli, ["-q", "run-install", "--study", "smoke", "--workdir",
                                     str(wd), "--model", "composite"])
        assert r.exit_code == 0, r.output
    assert sorted(p.name for p in (wd / "install").glob("*.h5")) == ["tiny.composite.h5"]


def test_a_problem_named_like_one_of_the_studys_own_is_refused():
    """The stiff study's ``easy.yaml`` given to the paper study, whose own easy is
    ``paper3_swivel_easy`` (also named ``easy``): its runs would replace the study's in
    ``easy.<model>.h5`` and metrics.json, so run-install refuses it and names the study's
    file; the study's own file, by its name, runs."""
    from dlonid.control.run import plan_jobs

    paper = load_study("paper")
    with pytest.raises(ConfigError, match="paper3_swivel_easy"):
        plan_jobs(paper, ["easy"], ["rigid"])
    jobs = plan_jobs(paper, ["paper3_swivel_easy"], ["rigid"])
    assert [j.key for j in jobs] == ["easy.rigid"]
    assert [j.key for j in plan_jobs(load_study("stiff"), ["easy"], ["rigid"])] == ["easy.rigid"]


def test_the_shadowing_check_reads_each_own_problem_once_and_skips_none(tmp_path,
                                                                       monkeypatch):
    """The study's own problem files are read once for all the problems given (they were
    read again for each), and one that cannot be read is an error naming it: it was skipped,
    so a problem named like it ran and replaced its runs."""
    import dlonid.control.run as run_mod

    paper = load_study("paper")
    reads: list[str] = []
    real = run_mod.load_model
    monkeypatch.setattr(run_mod, "load_model", lambda p, *a: reads.append(p.name) or real(p, *a))
    run_mod.plan_jobs(paper, ["paper3_swivel_easy", "paper3_swivel_rotated", "tiny"],
                      ["rigid"])
    assert sorted(reads) == sorted(f"paper3_swivel_{n}.yaml"
                                   for n in ("easy", "rotated", "obstacles", "wall"))
    broken = tmp_path / "mine.yaml"
    broken.write_text("name: easy\nreceptacles: [\n")  # cut short
    study = paper.model_copy(update={"config": paper.config.model_copy(update={
        "install": paper.config.install.model_copy(update={"problems": [str(broken)]})})})
    with pytest.raises(ConfigError, match="mine.yaml"):
        run_mod.plan_jobs(study, ["easy"], ["rigid"])


def test_every_shipped_study_installs_with_the_dlon_it_collects_on():
    """A study's models are fitted on its ``dlon:``; paper_cal and paper_cal30 collected
    paper3_cal / paper3_cal30 and installed the problems' paper3 (no ``dlon_from: study``).
    Each study's own problems, and each given by name, plan runs on the study's DLON, and
    none of its own is refused as shadowing another."""
    from dlonid.control.run import plan_jobs

    studies = sorted(p.stem for p in (ROOT / "dlonid" / "configs" / "study").glob("*.yaml"))
    assert {"paper", "paper_cal", "paper_cal30", "paper_lbfgs", "stiff"} <= set(studies)
    for name in studies:
        study = load_study(name)
        refs = [str(r) for r in study.config.install.problems]
        for jobs in (plan_jobs(study, None, ["rigid"]), plan_jobs(study, refs, ["rigid"])):
            assert {j.dlon.name for j in jobs} == {study.dlon.name}, name


def test_dlon_from_study_installs_the_problems_with_the_studys_dlon():
    """``install.dlon_from: study`` (the paper study, here given problems that name paper3):
    every job carries the study's DLON; ``problem`` keeps each problem's own; a study DLON
    that does not fit a problem is refused, naming both."""
    from dlonid.control.run import plan_jobs

    paper = load_study("paper")
    assert paper.config.install.dlon_from == "study"
    jobs = plan_jobs(paper, ["tiny", "paper3_blocked"], ["rigid"])
    assert {j.dlon.name for j in jobs} == {paper.dlon.name} and paper.dlon.name != "paper3"
    own = paper.model_copy(update={"config": paper.config.model_copy(update={
        "install": paper.config.install.model_copy(update={"dlon_from": "problem"})})})
    assert {j.dlon.name for j in plan_jobs(own, ["tiny"], ["rigid"])} == {"paper3"}
    with pytest.raises(ConfigError, match="with the study's DLON paper3_swivel"):
        plan_jobs(paper, ["star5_stretch"], ["rigid"])  # a 5-terminal problem, a 3-terminal DLON
