"""`dlonid fit-maps` on the smoke dataset, and its refusals of bad input (exit 2)."""

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.dataset import read_dataset, write_dataset
from dlonid.maps.mlp import load_map

ROOT = Path(__file__).resolve().parent.parent
SPEC_KEYS = ("h.params", "h.trans_err_m", "h.rot_err_rad", "H.params", "H.rot_err_rad",
             "hH.trans_err_m", "hH.rot_err_rad", "n_trials")


def lookup(m, dotted):
    for key in dotted.split("."):
        m = m[key]
    return m


@pytest.fixture()
def workdir(tmp_path, smoke_dataset):
    shutil.copy(smoke_dataset, tmp_path / "dataset.h5")
    return tmp_path


def run(*args):
    return CliRunner().invoke(cli, ["fit-maps", "--study", "smoke", *args],
                              catch_exceptions=False)


def test_fit_maps_cli(workdir):
    res = run("--workdir", str(workdir), "--trials", "2", "--seed", "4")
    assert res.exit_code == 0, res.output
    m = json.loads((workdir / "maps" / "metrics.json").read_text())
    for key in SPEC_KEYS:
        value = lookup(m, key)
        assert isinstance(value, (int, float)) and value >= 0, key
    assert m["n_trials"] == 4 and m["budget"]["n_trials_per_network"] == 2 and m["seed"] == 4
    assert m["provenance"]["config"]["maps"]["n_trials"] == 2
    assert load_map(workdir / "maps" / "h.pt").n_params == m["h"]["params"]
    assert load_map(workdir / "maps" / "H.pt").n_params == m["H"]["params"]
    assert (workdir / "maps" / "trajectory.csv").read_text().startswith("t,x,y,theta,")
    # re-running continues the same study: one more trial per network, not a new study
    res = run("--workdir", str(workdir), "--trials", "3", "--seed", "4")
    assert res.exit_code == 0, res.output
    m2 = json.loads((workdir / "maps" / "metrics.json").read_text())
    assert m2["n_trials"] == 6 and m2["h"]["study"] == m["h"]["study"]


def test_missing_dataset_names_collect(tmp_path):
    res = run("--workdir", str(tmp_path))
    assert res.exit_code == 2
    assert "dataset not found" in res.output and "dlonid collect" in res.output


def test_dataset_without_state_refused(workdir):
    ds = read_dataset(workdir / "dataset.h5")
    write_dataset(workdir / "dataset.h5", replace(ds, x=None, state_names=None))
    res = run("--workdir", str(workdir))
    assert res.exit_code == 2
    assert "no /x" in res.output and "dlonid collect" in res.output
    assert not (workdir / "maps" / "metrics.json").exists()


def test_bad_budget_options_refused(workdir):
    assert run("--workdir", str(workdir), "--trials", "0").exit_code == 2
    assert run("--workdir", str(workdir), "--timeout", "0").exit_code == 2


def test_second_run_on_same_folder_refused(workdir):
    import fcntl

    (workdir / "maps").mkdir()
    with open(workdir / "maps" / ".lock", "w") as f:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as a running fit-maps holds it
        res = run("--workdir", str(workdir), "--trials", "1")
    assert res.exit_code == 2 and "another fit-maps is running" in res.output
