"""`dlonid fit-sindy` on the smoke dataset, and its refusals of bad input (exit 2)."""

from __future__ import annotations

import csv
import json
import shutil
from dataclasses import replace

import h5py
import numpy as np
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.dataset import write_dataset
from dlonid.sindy import load_model
from dlonid.sindy.synthetic import synthetic_dataset

from .conftest import CONFIGS

SMOKE_STUDY = CONFIGS / "study" / "smoke.yaml"


def _run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def _workdir(tmp_path, smoke_dataset):
    w = tmp_path / "w"
    w.mkdir()
    shutil.copy(smoke_dataset, w / "dataset.h5")
    return w


def test_fit_sindy_smoke_run(tmp_path, smoke_dataset):
    w = _workdir(tmp_path, smoke_dataset)
    r = _run("fit-sindy", "--study", SMOKE_STUDY, "--workdir", w, "--trials", 3, "--seed", 4)
    assert r.exit_code == 0, r.output
    s = w / "sindy"
    for name in ("metrics.json", "model.json", "coefficients.csv", "residual_coefficients.csv",
                 "rigid_body.csv", "equations.txt", "rollout.csv", "trials.csv", "optuna.db"):
        assert (s / name).is_file(), name
    m = json.loads((s / "metrics.json").read_text())
    assert m["degree"] == 2 and m["optimizer"] == "stlasso" and m["tuning"]["n_trials"] == 3
    for key in ("lambda", "threshold", "n_terms"):
        assert isinstance(m[key], int | float)
    assert m["one_step"]["trans_err_m"] > 0 and m["one_step"]["rot_err_rad"] > 0
    assert len(m["rigid_body"]["C"]) == 9
    assert 0 < m["rigid_body"]["r2_trans"] <= 1 and m["rigid_body"]["r2_rot"] <= 1
    assert m["provenance"]["seed"] == 4 and m["cache_check"]["max_abs_diff"] == 0.0
    # The 4 s smoke trajectories clip the 11 s rollout.
    assert m["rollout"]["clipped_to_trajectory"] and m["rollout"]["n_samples"] == 120
    # The saved model reproduces the coefficient table and is usable without refitting.
    model = load_model(s)
    with (s / "coefficients.csv").open() as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["feature", *model.output_names]
    assert [r[0] for r in rows[1:]] == model.feature_names
    assert np.array_equal(np.array([[float(v) for v in r[1:]] for r in rows[1:]]), model.Xi)
    assert model.n_terms == m["n_terms"]
    y, u = np.zeros((5, 9)), np.zeros((5, 3))
    assert model.predict_ydot(y, u).shape == (5, 9)
    assert "lambda" in (s / "equations.txt").read_text()


def test_fit_sindy_degree_and_optimizer_options(tmp_path, smoke_dataset):
    w = _workdir(tmp_path, smoke_dataset)
    r = _run("fit-sindy", "--study", SMOKE_STUDY, "--workdir", w, "--trials", 2,
             "--degree", 1, "--optimizer", "stlsq")
    assert r.exit_code == 0, r.output
    m = json.loads((w / "sindy" / "metrics.json").read_text())
    assert m["degree"] == 1 and m["optimizer"] == "stlsq" and m["n_features"] == 13
    assert m["rigid_body"]["C_estimates"]["bilinear"] == [None] * 9
    r = _run("fit-sindy", "--study", SMOKE_STUDY, "--workdir", w, "--trials", 1,
             "--degree", 3)
    assert r.exit_code == 0, r.output
    m = json.loads((w / "sindy" / "metrics.json").read_text())
    assert m["degree"] == 3 and m["n_features"] == 455 and m["tuning"]["n_trials"] == 1
    assert all(v is not None for v in m["rigid_body"]["C_estimates"]["bilinear"][3:5])


def test_missing_dataset_exit_2(tmp_path):
    r = _run("fit-sindy", "--study", SMOKE_STUDY, "--workdir", tmp_path / "empty")
    assert r.exit_code == 2 and "dlonid collect" in r.output and "Traceback" not in r.output


def test_truncated_dataset_exit_2(tmp_path, smoke_dataset):
    w = tmp_path / "w"
    w.mkdir()
    data = smoke_dataset.read_bytes()
    (w / "dataset.h5").write_bytes(data[: len(data) // 2])
    r = _run("fit-sindy", "--study", SMOKE_STUDY, "--workdir", w)
    assert r.exit_code == 2 and "dataset.h5" in r.output and "Traceback" not in r.output
    assert not (w / "sindy" / "metrics.json").exists()


def test_other_schema_version_exit_2(tmp_path, smoke_dataset):
    w = _workdir(tmp_path, smoke_dataset)
    with h5py.File(w / "dataset.h5", "r+") as f:
        f.attrs["schema_version"] = "2.0"
    r = _run("fit-sindy", "--study", SMOKE_STUDY, "--workdir", w)
    assert r.exit_code == 2 and "schema version 2.0" in r.output


def test_too_few_trajectories_exit_2(tmp_path):
    ds, _ = synthetic_dataset(3, 1, n_trajectories=3, n_steps=10)
    w = tmp_path / "w"
    write_dataset(w / "dataset.h5", replace(ds, split=np.array([0, 0, 2], dtype=np.int8)))
    r = _run("fit-sindy", "--study", SMOKE_STUDY, "--workdir", w)
    assert r.exit_code == 2
    assert "empty validation split" in r.output and "collect more" in r.output
