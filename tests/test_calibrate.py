"""`dlonid calibrate` (issue #11): targets, the candidate DLON, the search and its outputs."""

import csv
import json

import optuna
import pytest
import yaml
from click.testing import CliRunner

from dlonid.calibrate import (
    PENALTY,
    CalibrateProblem,
    candidate,
    check_targets,
    distance,
    load_config,
    protocol_collect,
)
from dlonid.cli import cli
from dlonid.config import CalibrateConfig, CollectConfig, DlonConfig, SimConfig, load_dlon
from dlonid.errors import ConfigError, InputError

from .conftest import ROOT

#: The paper protocol on paper3 (the `stiff` study: the paper study before it moved to
#: paper3_swivel), the base the tiny calibration was designed on.
STUDY = str(ROOT / "dlonid" / "configs" / "study" / "stiff.yaml")

#: A tiny calibration (~10 s a trial), the shipped dlonid/configs/calibrate/tiny.yaml (its comment
#: says what it does); the base, two trials and a resumed third: 23 s at a load of 2, 49 s at 7.
TINY = yaml.safe_load((ROOT / "dlonid" / "configs" / "calibrate" / "tiny.yaml").read_text())


def _invoke(*args: str):
    return CliRunner().invoke(cli, ["-q", "calibrate", "--study", STUDY, *args])


def _problem(cfg: CalibrateConfig, dlon: DlonConfig) -> CalibrateProblem:
    return CalibrateProblem(base=dlon, sim=SimConfig(),
                            collect=protocol_collect(CollectConfig(), cfg), cfg=cfg)


# ----------------------------------------------------------------------------- targets
@pytest.mark.parametrize("args, words", [
    (["--r2-trans", "1.5", "--r2-rot", "0.4"], "must lie in [0, 1]"),
    (["--r2-trans", "0.9", "--r2-rot", "-0.1"], "must lie in [0, 1]"),
    (["--r2-trans", "1.0", "--r2-rot", "0.4"], "translation exactly rigid"),
    (["--r2-trans", "0.9", "--r2-rot", "0.4", "--excursion", "3.0"], "cannot be reached"),
    (["--r2-rot", "0.4"], "r2_trans"),
    ([], "calibrate needs targets"),
])
def test_bad_targets_exit_2(tmp_path, args, words):
    r = _invoke(*args, "--workdir", str(tmp_path))
    assert r.exit_code == 2, r.output
    assert words in r.output
    assert not (tmp_path / "calibrate" / "optuna.db").exists()


@pytest.mark.parametrize("name", ["../escape", "a.b", "", "a b"])
def test_unsafe_calibrated_name_is_refused_before_any_trial(tmp_path, name):
    f = tmp_path / "t.yaml"
    f.write_text(yaml.safe_dump({**TINY, "name": name}))
    r = _invoke("--targets", str(f), "--workdir", str(tmp_path / "w"))
    assert r.exit_code == 2 and "name" in r.output, r.output
    assert not (tmp_path / "w").exists()


@pytest.mark.parametrize("change, args, words", [
    # a collection per trial too large to hold: refused with its estimate, not an OOM kill
    ({}, ["--n-trajectories", "1000000000"], "protocol.n_trajectories (--n-trajectories) "
                                            "(1000000000)"),
    ({"protocol": {"n_trajectories": 3, "duration_s": 1e12}}, [], "protocol.duration_s"),
    # the stiff-DLO check's simulated time and count are bounded (a MemoryError before)
    ({"stdlo": {"settle_s": 1e12}}, [], "stdlo.settle_s"),
    ({"stdlo": {"hold_s": 1e12}}, [], "stdlo.hold_s"),
    ({"stdlo": {"n_perturbations": 10**9}}, [], "stdlo.n_perturbations"),
    ({"stdlo": {"amplitude_rad": 1e9}}, [], "stdlo.amplitude_rad"),
    # a protocol that is no collection: the field, in the config message's form
    ({"protocol": {"n_trajectories": 3, "jobs": 10**6}}, [], "protocol.jobs"),
    ({"protocol": {"n_trajectories": 3, "trim_s": [3.0, 2.0]}}, [], "trim_s must be"),
])
def test_absurd_calibrations_are_refused_before_any_trial(tmp_path, change, args, words):
    f = tmp_path / "t.yaml"
    f.write_text(yaml.safe_dump({**TINY, **change}))
    r = _invoke("--targets", str(f), "--workdir", str(tmp_path / "w"), *args)
    assert r.exit_code == 2, r.output
    assert words in r.output and "Traceback" not in r.output
    assert "pydantic.dev" not in r.output  # one config message, not pydantic's own
    assert not (tmp_path / "w" / "calibrate" / "optuna.db").exists()


def test_out_under_a_file_is_refused_before_any_trial(tmp_path):
    f = tmp_path / "t.yaml"
    f.write_text(yaml.safe_dump(TINY))
    (tmp_path / "file").write_text("x")
    r = _invoke("--targets", str(f), "--workdir", str(tmp_path / "w"), "--out",
                str(tmp_path / "file" / "x.yaml"))
    assert r.exit_code == 2 and "file" in r.output, r.output
    assert not (tmp_path / "w" / "calibrate" / "optuna.db").exists()


def test_targets_file_and_overrides(tmp_path):
    f = tmp_path / "t.yaml"
    f.write_text(yaml.safe_dump({"targets": {"r2_trans": 0.9, "r2_rot": 0.5}, "n_trials": 7}))
    cfg = load_config(str(f), {"targets.r2_rot": 0.45, "n_trials": None})
    assert (cfg.targets.r2_trans, cfg.targets.r2_rot, cfg.n_trials) == (0.9, 0.45, 7)
    f.write_text(yaml.safe_dump({"targets": {"r2_trans": 0.9, "r2_rot": 0.5}, "trails": 3}))
    with pytest.raises(ConfigError, match="trails"):
        load_config(str(f), {})
    shipped = load_config("paper3", {})
    assert (shipped.targets.r2_trans, shipped.targets.r2_rot) == (0.972, 0.477)


def test_nothing_to_search_is_an_error():
    empty = dict.fromkeys(TINY["search"])
    with pytest.raises(ValueError, match="nothing to calibrate"):
        CalibrateConfig(targets={"r2_trans": 0.9, "r2_rot": 0.5}, search=empty)


def test_impossible_excursion(paper_dlon):
    cfg = CalibrateConfig(targets={"r2_trans": 0.9, "r2_rot": 0.5, "joint_excursion_rad": 1.0},
                          search={"joint_limit_deg": None})
    with pytest.raises(InputError, match="at most twice its limit"):
        check_targets(_problem(cfg, paper_dlon))  # paper3's 25 deg: at most 0.87 rad


def test_distance_weighs_by_tolerance():
    cfg = CalibrateConfig(targets={"r2_trans": 0.97, "r2_rot": 0.5, "tol_trans": 0.01,
                                   "tol_rot": 0.1, "joint_excursion_rad": 0.2,
                                   "tol_excursion_rad": 0.1})
    m = {"r2_trans": 0.95, "r2_rot": 0.7, "joint_excursion_rad": 0.1}
    assert distance(m, cfg) == pytest.approx(4.0 + 4.0 + 1.0)
    assert distance({**m, "r2_rot": float("nan")}, cfg) == PENALTY


# ----------------------------------------------------------------------------- candidate
def test_candidate_applies_parameters(paper_dlon):
    params = {"stiffness_scale": 0.5, "stiffness_ratio.b": 2.0, "stiffness_ratio.c": 0.25,
              "damping_scale": 3.0, "drag_linear": 5.0, "friction_scale": 0.1,
              "joint_limit_deg": 40.0}
    d = candidate(paper_dlon, params, "x")
    a, b, c = d.branches
    assert d.name == "x" and d.n_terminals == 3
    assert a.bending_stiffness == pytest.approx(0.0075)
    assert b.bending_stiffness == pytest.approx(0.015)
    assert c.bending_stiffness == pytest.approx(0.0112 * 0.125)
    assert [br.damping for br in d.branches] == pytest.approx([0.006] * 3)
    assert {br.joint_limit_deg for br in d.branches} == {40.0}
    assert (d.drag.linear, d.drag.angular) == (5.0, 5.0)  # angular follows the linear drag
    assert [br.length for br in d.branches] == [br.length for br in paper_dlon.branches]
    assert [br.links for br in d.branches] == [br.links for br in paper_dlon.branches]
    d2 = candidate(paper_dlon, {"drag_linear": 5.0, "drag_angular": 30.0})
    assert (d2.drag.linear, d2.drag.angular, d2.name) == (5.0, 30.0, "paper3_cal")


# ----------------------------------------------------------------------------- a real run
@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """Two trials, then a re-run asking for three (the first two must be reused)."""
    work = tmp_path_factory.mktemp("cal")
    cfg = work / "tiny.yaml"
    cfg.write_text(yaml.safe_dump(TINY))
    out = work / "out" / "tiny_cal.yaml"
    with pytest.MonkeyPatch.context() as mp:  # the header's date, as every artifact's
        mp.setenv("SOURCE_DATE_EPOCH", "86400")
        first = _invoke("--targets", str(cfg), "--workdir", str(work), "--out", str(out))
    assert first.exit_code == 0, first.output
    trials_2 = (work / "calibrate" / "trials.csv").read_text()
    again = _invoke("--targets", str(cfg), "--workdir", str(work), "--trials", "3")
    assert again.exit_code == 0, again.output
    return work, trials_2, out


def _rows(text: str) -> list[dict]:
    return list(csv.DictReader(text.splitlines()))


def test_calibration_moves_r2_towards_the_target(tiny_run):
    work, _, _ = tiny_run
    m = json.loads((work / "calibrate" / "metrics.json").read_text())
    base, best = m["base_scores"], m["best"]
    t = TINY["targets"]
    for key in ("r2_trans", "r2_rot"):
        assert abs(best[key] - t[key]) < abs(base[key] - t[key]), (key, base, best)
    assert best["value"] < distance(base, CalibrateConfig(targets=t))
    assert m["n_complete"] == 3 and m["seed"] == 1


def test_resume_keeps_the_first_trials(tiny_run):
    work, trials_2, _ = tiny_run
    before = _rows(trials_2)
    after = _rows((work / "calibrate" / "trials.csv").read_text())
    assert len(before) == 2 and len(after) == 3
    keep = ("number", "value", "stiffness_scale", "r2_trans", "r2_rot")
    assert [{k: r[k] for k in keep} for r in after[:2]] == [{k: r[k] for k in keep}
                                                            for r in before]
    storage = f"sqlite:///{work / 'calibrate' / 'optuna.db'}"
    assert len(optuna.get_all_study_summaries(storage)) == 1


def test_written_dlon_is_valid_and_says_what_it_is(tiny_run):
    work, _, out = tiny_run
    path = work / "calibrate" / "tiny_cal.yaml"
    dlon, _ = load_dlon(path)
    assert dlon.name == "tiny_cal"
    text = path.read_text()
    head = [ln for ln in text.splitlines() if ln.startswith("#")]
    joined = "\n".join(head)
    for words in ("command: dlonid calibrate", "seed 1", "translational 0.99", "rotational",
                  "stiff DLO", "base paper3 on the same protocol", "parameters: "):
        assert words in joined, words
    assert load_dlon(out)[0].name == "tiny_cal"  # --out wrote the first run's best
    # dated by SOURCE_DATE_EPOCH (README: the same command gives the same bytes)
    assert "date: 1970-01-02T00:00:00Z;" in out.read_text()
    m = json.loads((work / "calibrate" / "metrics.json").read_text())
    scale = m["best"]["rounded_params"]["stiffness_scale"]
    assert dlon.branches[0].bending_stiffness == pytest.approx(0.015 * scale, rel=1e-3)


# ----------------------------------------------------------------------------- the connector levers
#: A tiny calibration of the swivel and terminal-drag levers (2026-12-15): paper3_cal made 1.5x
#: stiffer (a margin on the 2 mm stiff-DLO rule), swivelling connectors on branches b and c
#: (0.002 N m/rad) whose angular drag is searched. On this 3 x 8 s protocol the base gives R²_rot
#: 0.69 and drags of 0.0005-0.002 N m s/rad gave 0.59-0.29 (seed 0, paper3_cal's own
#: stiffness): every trial moves R²_rot towards the target 0.5. (Seed 3's three trajectories:
#: the base's R² is 0.41 / 0.78 there; the stiffer candidates' R²_trans is not comparable.)
LEVERS = {
    "name": "lever_cal", "n_trials": 2, "n_startup_trials": 2, "seed": 3,
    "targets": {"r2_trans": 0.93, "r2_rot": 0.5},
    "search": {"stiffness_scale": [1.5, 1.5], "stiffness_ratio": None, "damping_scale": None,
               "drag_linear": None, "friction_scale": None, "joint_limit_deg": None,
               "swivel_stiffness": [0.002, 0.002], "terminal_drag_angular": [0.0004, 0.0015]},
    "protocol": {"n_trajectories": 3, "duration_s": 8.0, "trim_s": [1.0, 1.5]},
    "stdlo": {"n_perturbations": 2},
}


def test_connector_levers_move_r2_rot_towards_the_target(tmp_path):
    cfg = tmp_path / "levers.yaml"
    cfg.write_text(yaml.safe_dump(LEVERS))
    r = _invoke("--dlon", "paper3_cal", "--targets", str(cfg), "--workdir", str(tmp_path))
    assert r.exit_code == 0, r.output
    m = json.loads((tmp_path / "calibrate" / "metrics.json").read_text())
    base, best = m["base_scores"], m["best"]
    assert abs(best["r2_rot"] - 0.5) < abs(base["r2_rot"] - 0.5), (base, best)
    written = DlonConfig.model_validate(yaml.safe_load(
        (tmp_path / "calibrate" / "lever_cal.yaml").read_text()))
    assert [b.swivel is not None for b in written.branches] == [False, True, True]
    assert written.terminal.drag is not None and written.terminal.drag.angular > 0
