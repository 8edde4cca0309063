"""README.md#exit-codes at the edges, for every stage command: a missing upstream artifact (the
message names
the command that makes it), a truncated HDF5 file, another schema version, an unknown config key
and an impossible value are refused with exit 2 and one clear message (no traceback), and
nothing is overwritten: every file already in the work directory stays byte-identical.

Which cases apply to which command:

=============== ================ ============= =============== ============ ===============
command          missing upstream truncated HDF5 schema version unknown key  impossible value
=============== ================ ============= =============== ============ ===============
collect          the DLON file    (no HDF5 in)  (no HDF5 in)    collect.*    collect.*, DLON
fit-maps         dataset.h5       dataset.h5    dataset.h5      maps.*       maps.*
fit-sindy        dataset.h5       dataset.h5    dataset.h5      sindy.*      sindy.*
eval-composite   dataset.h5       dataset.h5    dataset.h5,     composite.*  composite.*
                                                sindy model
run-install      a problem file   (no HDF5 in)  (no HDF5 in)    install.*,   install.*,
                                                                problem      problem overlap
report           (none needed)    dataset.h5,   dataset.h5,     any section  any section
                                  install run   install run
=============== ================ ============= =============== ============ ===============
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import h5py
import pytest
import yaml

from .test_report import PROBLEM, pipeline_workdir, run, write_study

COMMANDS = ("collect", "fit-maps", "fit-sindy", "eval-composite", "run-install", "report")


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    return pipeline_workdir(tmp_path_factory)[1]


@pytest.fixture()
def w(source, tmp_path):
    """A copy of a work directory where every stage has run (and the report was built)."""
    dst = tmp_path / "work"
    shutil.copytree(source, dst)
    return dst


def snapshot(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def refused(args: list, w: Path, *needles: str) -> str:
    """Run a command that must be refused: exit 2, one message naming ``needles``, the work
    directory's files untouched (and none added but a lock)."""
    before = snapshot(w)
    r = run(*args)
    assert r.exit_code == 2, r.output
    out = r.output
    assert "Traceback" not in out and out.startswith("dlonid: error: "), out
    assert out.count("dlonid: error") == 1, out
    for n in needles:
        assert n in out, (n, out)
    after = snapshot(w)
    assert {k: after[k] for k in before} == before
    assert not set(after) - set(before) - {"maps/.lock"}, set(after) - set(before)
    return out


def study_with(tmp_path: Path, **changes) -> Path:
    return write_study(tmp_path / "study", **changes)


def stage_args(cmd: str, study: Path, w: Path) -> list:
    args = [cmd, "--study", study, "--workdir", w]
    if cmd == "report":
        args += ["--out", w / "report" / "index.html", "--no-gifs"]
    return args


# ----------------------------------------------------------------------------- missing upstream
@pytest.mark.parametrize("cmd", ["fit-maps", "fit-sindy", "eval-composite"])
def test_missing_dataset_names_collect(cmd, w, tmp_path):
    (w / "dataset.h5").unlink()
    refused(stage_args(cmd, study_with(tmp_path), w), w, "dataset.h5", "dlonid collect")


def test_collect_missing_dlon_file(w, tmp_path):
    study = study_with(tmp_path, dlon="no_such_dlon.yaml")
    refused(stage_args("collect", study, w), w, "no_such_dlon.yaml", "not found")


def test_run_install_missing_problem_file(w, tmp_path):
    study = study_with(tmp_path, **{"install.problems": ["missing_problem.yaml"]})
    refused(stage_args("run-install", study, w), w, "missing_problem.yaml", "not found")


def test_eval_composite_other_sindy_model_version(w, tmp_path):
    p = w / "sindy" / "model.json"
    d = json.loads(p.read_text())
    d["schema_version"] = "2.0"
    p.write_text(json.dumps(d))
    refused(stage_args("eval-composite", study_with(tmp_path), w), w, "model.json", "2.0",
            "dlonid fit-sindy")


# ----------------------------------------------------------------------------- bad HDF5
def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _version(path: Path, version: str = "2.0") -> None:
    with h5py.File(path, "r+") as f:
        f.attrs["schema_version"] = version


@pytest.mark.parametrize("cmd", ["fit-maps", "fit-sindy", "eval-composite", "report"])
def test_truncated_dataset(cmd, w, tmp_path):
    _truncate(w / "dataset.h5")
    refused(stage_args(cmd, study_with(tmp_path), w), w, "dataset.h5", "dlonid collect")


@pytest.mark.parametrize("cmd", ["fit-maps", "fit-sindy", "eval-composite", "report"])
def test_other_dataset_schema_version(cmd, w, tmp_path):
    _version(w / "dataset.h5")
    refused(stage_args(cmd, study_with(tmp_path), w), w, "dataset.h5", "version 2.0")


def test_report_truncated_and_other_version_install_run(w, tmp_path):
    study = study_with(tmp_path)
    run_file = w / "install" / "tinyp.rigid.h5"
    keep = run_file.read_bytes()
    _truncate(run_file)
    refused(stage_args("report", study, w), w, "tinyp.rigid.h5", "dlonid run-install")
    run_file.write_bytes(keep)
    _version(run_file, "7")
    refused(stage_args("report", study, w), w, "tinyp.rigid.h5", "version 7")


# ----------------------------------------------------------------------------- bad configs
UNKNOWN = {"collect": "collect.n_trajectorys", "fit-maps": "maps.n_trails",
           "fit-sindy": "sindy.degre", "eval-composite": "composite.horizonn",
           "run-install": "install.N_barr", "report": "sindy.rollout_ss"}
IMPOSSIBLE = {"collect": ("collect.n_trajectories", -1), "fit-maps": ("maps.n_trials", 0),
              "fit-sindy": ("sindy.degree", 9), "eval-composite": ("composite.horizon_s", -1.0),
              "run-install": ("install.N_bar", 0), "report": ("maps.max_epochs", 0)}


@pytest.mark.parametrize("cmd", COMMANDS)
def test_unknown_config_key(cmd, w, tmp_path):
    study = study_with(tmp_path, **{UNKNOWN[cmd]: 1})
    refused(stage_args(cmd, study, w), w, str(study), UNKNOWN[cmd], "unknown key")


@pytest.mark.parametrize("cmd", COMMANDS)
def test_impossible_value(cmd, w, tmp_path):
    key, value = IMPOSSIBLE[cmd]
    study = study_with(tmp_path, **{key: value})
    refused(stage_args(cmd, study, w), w, str(study), key)


def test_impossible_dlon_and_problem(w, tmp_path):
    study = study_with(tmp_path)
    dlon = yaml.safe_load((Path(__file__).parent.parent / "dlonid/configs/dlon/paper3.yaml")
                          .read_text())
    dlon["branches"][1]["length"] = -0.2
    (tmp_path / "study" / "neg.yaml").write_text(yaml.safe_dump(dlon))
    d = yaml.safe_load(study.read_text())
    d["dlon"] = "neg.yaml"
    study.write_text(yaml.safe_dump(d))
    refused(stage_args("collect", study, w), w, "neg.yaml", "branches.1.length")
    # An obstacle on the DLON's start pose, and an unknown key, in the problem file.
    study = study_with(tmp_path)
    p = json.loads(json.dumps(PROBLEM))
    p["obstacles"].append({"x": 0.15, "y": 0.0, "r": 0.03})
    (tmp_path / "study" / "tinyp.yaml").write_text(yaml.safe_dump(p))
    refused(stage_args("run-install", study, w), w, "tinyp.yaml", "obstacles.1", "overlaps")
    p = json.loads(json.dumps(PROBLEM))
    p["r_epsilon"] = 0.01
    (tmp_path / "study" / "tinyp.yaml").write_text(yaml.safe_dump(p))
    refused(stage_args("run-install", study, w), w, "tinyp.yaml", "r_epsilon", "unknown key")
