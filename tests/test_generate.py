"""``dlonid generate``: random DLONs and problems that validate, draw, and come out the same
for the same seed (issue #13)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.config import DlonConfig, ProblemConfig, SimConfig, load_dlon, load_model
from dlonid.config.suite import SuiteConfig
from dlonid.control.run import load_problem
from dlonid.generate.dlon import draw_dlon, rest_shape_gap
from dlonid.generate.suite import generate_case
from dlonid.sim.model import cable_lengths, sim_model, terminal_poses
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


@pytest.mark.parametrize("section,key,value", [
    ("problem", "turn_rad", [float("-inf"), 0.2]),
    ("problem", "turn_rad", [-1e308, 1e308]),
    ("dlon", "rest_curvature", [float("nan"), 1.0]),
])
def test_a_non_finite_or_overflowing_range_is_exit_2_naming_it(tmp_path, monkeypatch,
                                                               section, key, value):
    # an infinite (or 2e308-wide) turn_rad was an OverflowError traceback of the draw, exit 1
    suite = _suite_file(tmp_path / "cfg", "paper3")
    data = yaml.safe_load(suite.read_text())
    data[section][key] = value
    suite.write_text(yaml.safe_dump(data))
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["generate", "--suite", str(suite), "--workdir", "w"])
    assert res.exit_code == 2 and f"{section}.{key}.0" in res.output, res.output
    assert "Traceback" not in res.output and not (tmp_path / "w").exists()


def _receptacle_geometry(case) -> tuple[list[float], list[float]]:
    """Per receptacle: the cosine between its terminal's straight start-goal travel and the
    goal -> receptacle direction, and the least surface distance of the receptacle's clearance
    ring (r + r_t + r_eps) from another terminal's straight start-goal segment, m."""
    problem = ProblemConfig.model_validate(case.problem)
    model = sim_model(DlonConfig.model_validate(case.dlon))
    start = terminal_poses(model, np.array(problem.initial_pose), model.rest_q)[:, :2]
    cosines, gaps = [], []
    for rc in problem_scene(problem).receptacles:
        t, c, g = rc.terminal, np.array([rc.circle.x, rc.circle.y]), np.array(rc.goal[:2])
        travel, side = g - start[t], c - g
        cosines.append(float(travel @ side / np.hypot(*travel) / np.hypot(*side)))
        ring = rc.circle.r + problem.r_t + problem.r_eps
        for k in range(model.n_terminals):
            if k != t:
                gk = np.array(next(r.goal for r in problem_scene(problem).receptacles
                                   if r.terminal == k)[:2])
                ab = gk - start[k]
                s = np.clip((c - start[k]) @ ab / (ab @ ab), 0.0, 1.0)
                gaps.append(float(np.hypot(*(start[k] + s * ab - c))) - ring)
    return cosines, gaps


def test_receptacles_sit_beyond_their_goals_and_off_the_other_paths():
    """The paper's design rule (receptacle_side: travel): every terminal's straight path meets
    its receptacle only at its goal, and no clearance ring lies on another terminal's path.
    The 2026-12-15 rule (spread) put receptacles between start and goal on the same draws."""
    base = load_dlon("paper3")[0]
    suite = load_model(CONFIGS / "suite" / "random50.yaml", SuiteConfig)
    # the first-mate rule alone: the whole-order rule (tests/test_orders.py) draws the 5-6
    # terminal cases of this range 10-100 times longer
    travel = suite.model_copy(update={"stdlo": None, "problem": suite.problem.model_copy(
        update={"mating_order": "first"})})
    spread = travel.model_copy(update={"problem": travel.problem.model_copy(
        update={"receptacle_side": "spread"})})
    behind_spread, no_first_spread = 0, 0
    for i in range(6):
        case = generate_case(travel, base, SimConfig(), i)
        cosines, gaps = _receptacle_geometry(case)
        assert min(cosines) >= 0.0 and min(gaps) >= 0.0, (case.name, cosines, gaps)
        assert "problem_rejected" in case.info
        assert _first_mates(case), case.name
        old = generate_case(spread, base, SimConfig(), i)
        cosines, _ = _receptacle_geometry(old)
        behind_spread += sum(c < 0 for c in cosines)
        no_first_spread += not _first_mates(old)
    assert behind_spread > 0 and no_first_spread > 0


def _first_mates(case) -> list[int]:
    return _first_mates_of(ProblemConfig.model_validate(case.problem),
                           sim_model(DlonConfig.model_validate(case.dlon)))


def _first_mates_of(problem, model) -> list[int]:
    from dlonid.generate.problem import first_mates

    scene = problem_scene(problem)
    goals = np.array([next(r.goal for r in scene.receptacles if r.terminal == t)
                      for t in range(model.n_terminals)])
    circles = [(r.circle.x, r.circle.y, r.circle.r) for r in scene.receptacles]
    circles += [(o.x, o.y, o.r) for o in scene.obstacles]
    return first_mates(model, goals, circles, problem.r_t + problem.r_eps)


@pytest.mark.parametrize("name", ["easy", "rotated", "obstacles", "wall"])
def test_the_paper_problems_have_a_first_mate(name):
    """The paper's problems were designed so that the cable, settled after the first mate,
    leaves the other terminals clear (the rule generated problems must now pass)."""
    problem, dlon, _ = load_problem(name)
    assert _first_mates_of(problem, sim_model(dlon))


def test_the_suite_hash_covers_the_simulator(monkeypatch):
    """Cases made by another simulator (its code or the study's physics) are stale: their
    hash differs, so the benchmark regenerates them (docs/benchmark.md)."""
    import dlonid.generate.suite as gs

    suite, base = _suite(), load_dlon("paper3")[0]
    h = gs.suite_sha256(suite, base, SimConfig())
    assert gs.suite_sha256(suite, base, SimConfig()) == h
    assert gs.suite_sha256(suite, base, SimConfig(rate_hz=480)) != h
    monkeypatch.setattr(gs, "code_sha256", lambda: "another simulator")
    assert gs.suite_sha256(suite, base, SimConfig()) != h


def test_the_problem_checks_refuse_goals_out_of_the_cables_reach(tmp_path):
    """check_problem's reach check: two goals farther apart than the cable between them."""
    from dlonid.errors import ConfigError
    from dlonid.sim.scene import check_problem

    problem, dlon, _ = load_problem("easy")
    model = sim_model(dlon)
    check_problem(problem, model, "easy")  # the shipped problem is within reach
    data = problem.model_dump(mode="json")
    cable = cable_lengths(model)
    rec = data["receptacles"][1]
    far = rec["pose"][0] + cable.max()  # terminal 1's goal moved beyond every cable
    rec["pose"][0] = far
    data["workspace"]["x_max"] = far + 0.2
    with pytest.raises(ConfigError, match="out of reach"):
        check_problem(ProblemConfig.model_validate(data), model, "moved")
