"""``dlonid generate``: random DLONs and problems that validate, draw, and come out the same
for the same seed (issue #13)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.config import DlonConfig, SimConfig, load_dlon, load_model
from dlonid.config.suite import SuiteConfig
from dlonid.control.constraints import cable_lengths
from dlonid.control.run import load_problem
from dlonid.generate.dlon import draw_dlon, rest_shape_gap
from dlonid.generate.suite import generate_case
from dlonid.sim.model import sim_model, terminal_poses
from dlonid.sim.scene import problem_scene

from .conftest import CONFIGS

TINY = CONFIGS / "suite" / "tiny.yaml"


def _suite(**changes) -> SuiteConfig:
    base = load_model(TINY, SuiteConfig)
    return base.model_copy(update=changes)


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((folder / "cases").glob("*.yaml"))}


def test_generate_is_deterministic_and_every_case_validates(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for wd in (a, b):
        res = CliRunner().invoke(cli, ["-q", "generate", "--suite", str(TINY), "--workdir",
                                       str(wd)])
        assert res.exit_code == 0, res.output
    fa = _files(a)
    assert fa == _files(b) and len(fa) == 5  # 2 cases x 2 files + the manifest
    manifest = yaml.safe_load(fa["suite.yaml"])
    assert [c["name"] for c in manifest["cases"]] == ["c000", "c001"]
    for c in manifest["cases"]:
        problem, dlon, _ = load_problem(str(a / "cases" / c["problem"]))  # the problem checks
        assert dlon.n_terminals == 3 and c["stdlo"]["passed"]
        assert sorted(r.terminal for r in problem.receptacles) == [0, 1, 2]
        out = tmp_path / f"{c['name']}.png"
        res = CliRunner().invoke(cli, ["-q", "show", "--problem",
                                       str(a / "cases" / c["problem"]), "-o", str(out)])
        assert res.exit_code == 0 and out.stat().st_size > 1000, res.output
    # a re-run keeps the cases (same hash): nothing redrawn, same bytes
    res = CliRunner().invoke(cli, ["generate", "--suite", str(TINY), "--workdir", str(a)])
    assert res.exit_code == 0 and "0 drawn now" in res.output and _files(a) == fa


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_cases_of_several_seeds_pass_the_checks(seed, tmp_path):
    suite = _suite(seed=seed, stdlo=None)
    base = load_dlon("paper3")[0]
    obstacles = 0
    for i in range(3):
        case = generate_case(suite, base, SimConfig(), i)
        d = tmp_path / f"{seed}-{i}"
        d.mkdir()
        (d / case.dlon_file).write_text(yaml.safe_dump(case.dlon))
        (d / case.problem_file).write_text(yaml.safe_dump(case.problem))
        problem, dlon, _ = load_problem(str(d / case.problem_file))
        model = sim_model(dlon)
        obstacles += bool(problem.obstacles)
        # goals within reach of each other along the cable
        goals = np.array([s.goal for s in problem_scene(problem).receptacles])
        order = [r.terminal for r in problem.receptacles]
        L = cable_lengths(model)[np.ix_(order, order)]
        gap = np.hypot(*(goals[:, None, :2] - goals[None, :, :2]).transpose(2, 0, 1))
        assert (gap <= L).all()
        # the same case again: the same mapping
        assert generate_case(suite, base, SimConfig(), i) == case
        assert terminal_poses(model, np.array(problem.initial_pose), model.rest_q).shape == (
            3, 3)


def test_random_dlons_stay_in_the_ranges():
    suite = load_model(CONFIGS / "suite" / "random50.yaml", SuiteConfig)
    base = load_dlon("paper3")[0]
    rng = np.random.default_rng(5)
    sizes, sides = set(), 0
    for _ in range(40):
        dlon = DlonConfig.model_validate(draw_dlon(rng, suite.dlon, base, "x"))
        sizes.add(dlon.n_terminals)
        sides += sum(b.parent is not None for b in dlon.branches)
        for b in dlon.branches:
            assert 0.12 <= b.length <= 0.45
            lo, hi = suite.dlon.bending_stiffness_scale  # per DLON, times [0.8, 1.25]
            assert 0.999 * lo * 0.8 * 0.015 <= b.bending_stiffness <= 1.001 * hi * 1.25 * 0.015
        assert np.isfinite(rest_shape_gap(dlon))
    assert sizes == {3, 4, 5, 6} and sides > 0


@pytest.mark.parametrize("suite", ["../x", "a/../../b.yaml", "", "no_such_suite"])
def test_bad_suite_names_are_exit_2(suite, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["generate", "--suite", suite])
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    assert not any(tmp_path.iterdir())


def _suite_file(folder: Path, base: str) -> Path:
    """A one-case suite without the stiff-DLO check (a second) on base DLON ``base``."""
    folder.mkdir(parents=True, exist_ok=True)
    suite = yaml.safe_load((CONFIGS / "suite" / "tiny.yaml").read_text())
    suite.update(name="mine", n_cases=1, stdlo=None)
    suite["dlon"]["base"] = base
    path = folder / "mine.yaml"
    path.write_text(yaml.safe_dump(suite))
    return path


def test_a_relative_base_dlon_is_found_beside_the_suite_file(tmp_path, monkeypatch):
    # README "naming configs": a relative path is looked up against the current directory,
    # else the folder of the file naming it (here the suite's, not its study's)
    _suite_file(tmp_path / "mine", "mybase.yaml")
    dlon = yaml.safe_load((CONFIGS / "dlon" / "paper3.yaml").read_text())
    (tmp_path / "mine" / "mybase.yaml").write_text(yaml.safe_dump({**dlon, "name": "mybase"}))
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["-q", "generate", "--suite", "mine/mine.yaml",
                                   "--workdir", "w"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "w" / "cases" / "suite.yaml").is_file()


def test_a_missing_base_dlon_is_exit_2_and_writes_nothing(tmp_path, monkeypatch):
    suite = _suite_file(tmp_path / "cfg", "nosuchdlon")
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["generate", "--suite", str(suite), "--workdir", "w"])
    assert res.exit_code == 2 and "nosuchdlon" in res.output, res.output
    assert not (tmp_path / "w").exists()  # it left an empty w/cases/ before
