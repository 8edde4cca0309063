"""The config package: one resolver for config names and paths, the configs shipped as package
data (an installed wheel finds the paper study), the generated configuration reference, the
shared -v/-q options, and the stable API of ``dlonid``."""

from __future__ import annotations

import shutil
import subprocess
import sys
import typing
import zipfile
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner
from pydantic import BaseModel

import dlonid
from dlonid.cli import cli
from dlonid.config import (
    ProblemConfig,
    load_problem_config,
    load_study,
    resolve_config_path,
    shipped_configs,
)
from dlonid.config.reference import FILES, render
from dlonid.control.run import load_problem
from dlonid.errors import ConfigError
from dlonid.report.artifacts import InstallRecord
from dlonid.report.install import _problem_and_dlon
from dlonid.stamps import config_part

from .conftest import CONFIGS, ROOT

REFERENCE = ROOT / "docs" / "configuration.md"


# ----------------------------------------------------------------------------- the resolver
def test_a_name_is_a_shipped_config_and_the_current_directory_is_not_searched(tmp_path,
                                                                               monkeypatch):
    monkeypatch.delenv("DLONID_CONFIGS", raising=False)
    monkeypatch.chdir(tmp_path)
    # a configs/ folder in the current directory (a work directory, say) is not picked up
    (tmp_path / "configs" / "study").mkdir(parents=True)
    (tmp_path / "configs" / "study" / "paper.yaml").write_text("name: other\ndlon: paper3\n")
    study = load_study("paper")
    assert study.path == shipped_configs() / "study" / "paper.yaml"
    assert study.config.name == "paper"
    assert shipped_configs() == CONFIGS.resolve()


def test_dlonid_configs_names_a_folder_of_configs(tmp_path, monkeypatch):
    (tmp_path / "study").mkdir()
    (tmp_path / "study" / "mine.yaml").write_text("name: mine\ndlon: paper3\n")
    monkeypatch.setenv("DLONID_CONFIGS", str(tmp_path))
    assert resolve_config_path("mine", "study") == tmp_path / "study" / "mine.yaml"
    with pytest.raises(ConfigError, match="dlon/paper3.yaml: config file not found"):
        load_study("mine")  # every name resolves in $DLONID_CONFIGS, the DLON's too


def test_a_relative_path_resolves_against_the_current_directory_then_the_naming_file(
        tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "here.yaml").write_text("x")
    base = tmp_path / "elsewhere"
    assert resolve_config_path("here.yaml", "dlon", base) == Path("here.yaml")
    assert resolve_config_path("sub/there.yaml", "dlon", base) == base / "sub" / "there.yaml"
    assert resolve_config_path("/abs/d.yaml", "dlon", base) == Path("/abs/d.yaml")
    with pytest.raises(ValueError, match="unknown config kind"):
        resolve_config_path("paper", "studies")


def _disagreeing_layout(root: Path) -> Path:
    """A study whose problem (in a sub-folder) names its DLON by a relative path that exists
    both beside the study and beside the problem, as two different DLONs: the copies that
    resolved it against the study's folder and against the problem's disagreed."""
    paper3 = yaml.safe_load((CONFIGS / "dlon" / "paper3.yaml").read_text())
    (root / "problems").mkdir(parents=True)
    for folder, name in ((root, "beside_study"), (root / "problems", "beside_problem")):
        (folder / "d.yaml").write_text(yaml.safe_dump({**paper3, "name": name}))
    problem = yaml.safe_load((CONFIGS / "problems" / "tiny.yaml").read_text())
    problem.update(dlon="d.yaml", name="p")
    (root / "problems" / "p.yaml").write_text(yaml.safe_dump(problem))
    study = {"name": "s", "dlon": "paper3", "install": {"problems": ["problems/p.yaml"]}}
    (root / "s.yaml").write_text(yaml.safe_dump(study))
    return root / "s.yaml"


def test_a_problems_dlon_resolves_against_the_problem_file_for_every_reader(tmp_path,
                                                                            monkeypatch):
    monkeypatch.chdir(tmp_path)  # not the study's folder
    study_path = _disagreeing_layout(tmp_path / "case")
    study = load_study(study_path)
    base = study.path.parent
    # run-install
    _, dlon, path = load_problem("problems/p.yaml", base=base)
    assert dlon.name == "beside_problem" and path == base / "problems" / "p.yaml"
    # config-hash / the Make stamps
    part = config_part(study.resolved(), "run-install", base)
    assert part["problems"][0]["dlon"]["name"] == "beside_problem"
    # the report, reading a run file that carries the problem but not its DLON
    problem = ProblemConfig.model_validate(yaml.safe_load(path.read_text()))
    # (its provenance records the study, whose DLON is not the problem's)
    attrs = {"problem_config": problem.model_dump(mode="json"),
             "provenance": {"config": study.resolved()}}
    run = InstallRecord(key="p.rigid", problem="p", model="rigid", arrays={}, events=[],
                        attrs=attrs)
    _, dlon_report, _ = _problem_and_dlon(run, base)
    assert dlon_report.name == "beside_problem"
    assert load_problem_config("problems/p.yaml", base)[1] == dlon_report


# ----------------------------------------------------------------------------- package data
def test_the_wheel_ships_the_configs_and_an_installed_copy_finds_the_paper_study(tmp_path):
    """Build the wheel (~2 s) from a copy of the sources (a build leaves build/ behind),
    unpack it as an installer would and load `paper` from it."""
    src, out = tmp_path / "src", tmp_path / "wheel"
    for name in ("pyproject.toml", "README.md"):
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / name, src / name)
    shutil.copytree(ROOT / "dlonid", src / "dlonid",
                    ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps",
                    "--no-build-isolation", "-q", "-w", str(out)], check=True, cwd=tmp_path,
                   capture_output=True)
    (whl,) = out.glob("dlonid-*.whl")
    with zipfile.ZipFile(whl) as z:
        names = set(z.namelist())
        z.extractall(tmp_path / "site")
    shipped = {f"dlonid/configs/{p.relative_to(CONFIGS).as_posix()}"
               for p in CONFIGS.rglob("*.yaml")}
    assert "dlonid/configs/study/paper.yaml" in shipped and shipped <= names
    code = ("import dlonid, dlonid.config as c; s = c.load_study('paper'); "
            "p = c.load_problem_config('easy')[2]; print(dlonid.__file__, s.dlon_path, p)")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                       text=True, env={"PYTHONPATH": str(tmp_path / "site"), "PATH": ""})
    assert r.returncode == 0, r.stderr
    site = str(tmp_path / "site" / "dlonid")
    assert all(w.startswith(site) for w in r.stdout.split()), r.stdout


# ----------------------------------------------------------------------------- the reference
def _models() -> list[type[BaseModel]]:
    seen: list[type[BaseModel]] = []

    def walk(m: type[BaseModel]) -> None:
        if m in seen:
            return
        seen.append(m)
        for f in m.model_fields.values():
            for a in (f.annotation, *typing.get_args(f.annotation)):
                for b in (a, *typing.get_args(a)):
                    if isinstance(b, type) and issubclass(b, BaseModel):
                        walk(b)
    for _, model, _ in FILES:
        walk(model)
    return seen


def test_every_config_field_has_a_description():
    models = _models()
    assert len(models) > 20
    missing = [f"{m.__name__}.{n}" for m in models for n, f in m.model_fields.items()
               if not (f.description or "").strip()]
    assert not missing


def test_the_checked_in_configuration_reference_is_current():
    assert REFERENCE.read_text(encoding="utf-8") == render(), (
        "docs/configuration.md is stale: run `dlonid config-reference --out "
        "docs/configuration.md`")


def test_the_reference_names_every_key():
    text = render()
    for m in _models():
        for name in m.model_fields:
            assert f"| `{name}` |" in text
    assert "### `study.install.mpc`" in text and "### `dlon.branches[]`" in text


def test_config_reference_command_writes_the_page(tmp_path):
    out = tmp_path / "ref.md"
    r = CliRunner().invoke(cli, ["config-reference", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert out.read_text(encoding="utf-8") == render()


# ----------------------------------------------------------------------------- -v / -q
@pytest.mark.parametrize("args", [["-q", "config-reference"], ["config-reference", "-q"]])
def test_quiet_before_or_after_the_command(tmp_path, args):
    out = tmp_path / "ref.md"
    r = CliRunner().invoke(cli, [*args, "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert out.is_file() and "wrote" not in r.output
    loud = CliRunner().invoke(cli, ["config-reference", "--out", str(out)])
    assert "wrote" in loud.output


@pytest.mark.parametrize("args", [["-v", "config-hash", "--study", "nosuch"],
                                  ["config-hash", "--study", "nosuch", "-v"]])
def test_verbose_before_or_after_the_command(args):
    r = CliRunner().invoke(cli, args)
    assert r.exit_code == 2
    assert "Traceback" in r.output and "nosuch.yaml: config file not found" in r.output
    plain = CliRunner().invoke(cli, args[1:] if args[0] == "-v" else args[:-1])
    assert plain.exit_code == 2 and "Traceback" not in plain.output


# ----------------------------------------------------------------------------- the API
def test_every_name_in_all_resolves_and_import_dlonid_stays_light():
    for name in dlonid.__all__:
        assert getattr(dlonid, name) is not None, name
    with pytest.raises(AttributeError, match="no attribute"):
        dlonid.nosuch  # noqa: B018
    r = subprocess.run([sys.executable, "-c", "import sys, dlonid; print(sorted(m for m in "
                        "('torch', 'casadi', 'pybullet', 'optuna') if m in sys.modules))"],
                       capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]"
