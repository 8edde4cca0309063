"""The CLI on tiny real runs: help, version, exit codes, messages without tracebacks."""

import json

import yaml
from click.testing import CliRunner

from dlonid import __version__
from dlonid.cli import cli
from dlonid.dataset import read_dataset

from .conftest import CONFIGS, write_study


def _run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def test_help_and_version():
    r = _run("--help")
    assert r.exit_code == 0 and "collect" in r.output and "show" in r.output
    assert _run("--version").output.strip().endswith(__version__)
    r = _run("collect", "--help")
    assert r.exit_code == 0 and "--study" in r.output and "--workdir" in r.output
    assert "--jobs" in r.output and "--seed" in r.output and "interrupted" in r.output


def test_collect_tiny_run(tmp_path, tiny_study):
    r = _run("collect", "--study", tiny_study, "--workdir", tmp_path / "w", "--seed", 5)
    assert r.exit_code == 0, r.output
    ds = read_dataset(tmp_path / "w" / "dataset.h5")
    assert ds.n_trajectories == 4 and ds.attrs["seed"] == 5
    summary = json.loads((tmp_path / "w" / "collect.json").read_text())
    assert summary["n_trajectories"] == 4 and summary["seed"] == 5
    assert not (tmp_path / "w" / ".collect-partial").exists()
    resolved = json.loads(ds.attrs["config"])
    assert resolved["dlon"]["name"] == "paper3" and resolved["seed"] == 5


def test_unknown_key_exit_2_no_traceback(tmp_path):
    p = write_study(tmp_path)
    d = yaml.safe_load(p.read_text())
    d["collect"]["n_trajectorys"] = 3
    p.write_text(yaml.safe_dump(d))
    r = _run("collect", "--study", p, "--workdir", tmp_path / "w")
    assert r.exit_code == 2
    assert "collect.n_trajectorys" in r.output and str(p) in r.output
    assert "Traceback" not in r.output
    assert not (tmp_path / "w" / "dataset.h5").exists()


def test_impossible_value_and_missing_study(tmp_path):
    p = write_study(tmp_path, n_trajectories=-1)
    r = _run("collect", "--study", p, "--workdir", tmp_path / "w")
    assert r.exit_code == 2 and "collect.n_trajectories" in r.output
    r = _run("collect", "--study", "no_such_study")
    assert r.exit_code == 2 and "not found" in r.output and "Traceback" not in r.output


def test_verbose_shows_traceback(tmp_path):
    r = _run("-v", "collect", "--study", tmp_path / "missing.yaml")
    assert r.exit_code == 2 and "Traceback" in r.output


def test_bad_option_is_usage_error():
    assert _run("collect", "--jobs", "0").exit_code == 2


def test_existing_dataset_kept_on_failure(tmp_path, tiny_study):
    w = tmp_path / "w"
    assert _run("collect", "--study", tiny_study, "--workdir", w).exit_code == 0
    before = (w / "dataset.h5").read_bytes()
    p = write_study(tmp_path, name="bad", trim_s=[3, 1])
    assert _run("collect", "--study", p, "--workdir", w).exit_code == 2
    assert (w / "dataset.h5").read_bytes() == before


def test_show_writes_png(tmp_path):
    for args in (["--study", "smoke"], ["--dlon", CONFIGS / "dlon" / "tree4.yaml"]):
        out = tmp_path / "x.png"
        r = _run("show", *args, "-o", out)
        assert r.exit_code == 0, r.output
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert _run("show").exit_code == 2


def test_show_problem_and_overlap_refused(tmp_path):
    problem = {
        "name": "p", "dlon": "paper3", "initial_pose": [0, 0, 0],
        "workspace": {"x_min": -0.5, "x_max": 0.5, "y_min": -0.4, "y_max": 0.4},
        "r_t": 0.032, "r_eps": 0.01,
        "receptacles": [{"terminal": 0, "pose": [0.0, -0.3, 0], "r": 0.02,
                         "offset": [0, 0.05, 0]}],
        "obstacles": [{"x": 0.2, "y": 0.2, "r": 0.03}],
    }
    p = tmp_path / "p.yaml"
    p.write_text(yaml.safe_dump(problem))
    r = _run("show", "--problem", p, "-o", tmp_path / "p.png")
    assert r.exit_code == 0, r.output
    problem["obstacles"].append({"x": 0.15, "y": 0.0, "r": 0.03})  # on branch b
    p.write_text(yaml.safe_dump(problem))
    r = _run("show", "--problem", p, "-o", tmp_path / "q.png")
    assert r.exit_code == 2 and "obstacles.1" in r.output and "overlaps" in r.output
    problem["obstacles"].pop()
    problem["receptacles"][0]["terminal"] = 4
    p.write_text(yaml.safe_dump(problem))
    r = _run("show", "--problem", p, "-o", tmp_path / "q.png")
    assert r.exit_code == 2 and "receptacles.0.terminal" in r.output


def test_inspect(tmp_path, tiny_study):
    _run("collect", "--study", tiny_study, "--workdir", tmp_path)
    r = _run("inspect", tmp_path / "dataset.h5")
    assert r.exit_code == 0 and "4 trajectories" in r.output and "x0, y0, theta0" in r.output
    r = _run("inspect", tmp_path / "nothing.h5")
    assert r.exit_code == 2 and "dlonid collect" in r.output


def test_set_overrides_a_study_setting_and_config_is_an_alias(tmp_path, tiny_study):
    """--set KEY=VALUE (VALUE as YAML) overrides the study like the file would, validated;
    the command's own options win over it; --config is --study."""
    w = tmp_path / "w"
    r = _run("collect", "--config", tiny_study, "--workdir", w, "--set", "collect.n_trajectories=5",
             "--set", "seed=9", "--seed", 4)
    assert r.exit_code == 0, r.output
    ds = read_dataset(w / "dataset.h5")
    assert ds.n_trajectories == 5 and ds.attrs["seed"] == 4  # --seed beats --set seed=9
    base = _run("config-hash", "--study", "smoke", "--stage", "run-install").output
    other = _run("config-hash", "--study", "smoke", "--stage", "run-install", "--set",
                 "install.models=[rigid]").output
    assert base != other and base.startswith("run-install ")
    r = _run("config-hash", "--study", "smoke", "--set", "install.gama=1")
    assert r.exit_code == 2 and "install.gama: unknown key" in r.output
    assert "--set install.gama" in r.output and "Traceback" not in r.output
    r = _run("config-hash", "--study", "smoke", "--set", "install.gamma=2")
    assert r.exit_code == 2 and "install.gamma" in r.output
    r = _run("config-hash", "--study", "smoke", "--set", "nokey")
    assert r.exit_code == 2 and "KEY=VALUE" in r.output


def test_show_names_a_problems_picture_by_its_file(tmp_path, monkeypatch):
    """paper3_swivel_easy and easy are both named easy inside: `show --problem` of each wrote
    reports/show/easy.png, the second replacing the first; each is now its file's."""
    monkeypatch.chdir(tmp_path)
    for ref in ("easy", "paper3_swivel_easy"):
        assert _run("-q", "show", "--problem", ref).exit_code == 0
    assert sorted(p.name for p in (tmp_path / "reports" / "show").iterdir()) == [
        "easy.png", "paper3_swivel_easy.png"]
