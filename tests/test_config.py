"""Configs: unknown keys and impossible values are refused naming the file and the field."""

from pathlib import Path

import pytest
import yaml

from dlonid.config import DlonConfig, load_model, load_study
from dlonid.errors import ConfigError

from .conftest import CONFIGS, write_study


def _dlon_dict() -> dict:
    return yaml.safe_load((CONFIGS / "dlon" / "paper3.yaml").read_text())


def _write(tmp_path: Path, data: dict, name: str = "d.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return p


@pytest.mark.parametrize("name", ["paper", "smoke"])
def test_shipped_studies_load(name):
    s = load_study(name)
    assert s.config.name == name
    assert s.dlon.n_terminals >= 2


@pytest.mark.parametrize("name", ["paper3", "tree4"])
def test_shipped_dlons_load(name):
    d = load_model(CONFIGS / "dlon" / f"{name}.yaml", DlonConfig)
    assert d.name == name


def test_defaults_merge_and_branch_override(paper_dlon):
    a, _, c = paper_dlon.branches
    assert a.bending_stiffness == 0.015 and c.bending_stiffness == 0.0112
    assert a.links == c.links == 10


def test_unknown_key_names_file_and_field(tmp_path):
    d = _dlon_dict()
    d["branches"][1]["stifness"] = 1.0
    p = _write(tmp_path, d)
    with pytest.raises(ConfigError) as e:
        load_model(p, DlonConfig)
    msg = str(e.value)
    assert str(p) in msg and "branches.1.stifness" in msg and "unknown key" in msg


@pytest.mark.parametrize("path,value,field", [
    (("branches", 0, "length"), -0.3, "branches.0.length"),
    (("branches", 2, "links"), 0, "branches.2.links"),
    (("terminal", "size"), 0.0, "terminal.size"),
])
def test_impossible_values(tmp_path, path, value, field):
    d = _dlon_dict()
    node = d
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_model(_write(tmp_path, d), DlonConfig)


def test_parent_must_precede(tmp_path):
    d = _dlon_dict()
    d["branches"][0]["parent"] = "b"
    d["branches"][0]["at"] = 0.5
    with pytest.raises(ConfigError, match="must be a branch listed before it"):
        load_model(_write(tmp_path, d), DlonConfig)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_study(tmp_path / "nope.yaml")


def test_bad_yaml(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_study(p)


def test_study_overrides_and_held_terminal_range(tmp_path):
    p = write_study(tmp_path)
    s = load_study(p, {"collect.jobs": 2, "seed": 9, "collect.n_trajectories": None})
    assert s.config.collect.jobs == 2 and s.config.seed == 9
    assert s.config.collect.n_trajectories == 4
    with pytest.raises(ConfigError, match="held_terminal"):
        load_study(write_study(tmp_path, name="h", held_terminal=5))


def test_collect_consistency(tmp_path):
    with pytest.raises(ConfigError, match="u_low"):
        load_study(write_study(tmp_path, u_low=[0.1, 0, 0], u_high=[0.0, 0, 0]))
    with pytest.raises(ConfigError, match="fewer than 3 stored samples"):
        load_study(write_study(tmp_path, name="s", duration_s=0.5))
