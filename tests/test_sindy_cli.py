"""`dlonid fit-sindy` on the smoke dataset, and its refusals of bad input (exit 2)."""

from __future__ import annotations

import csv
import json
import shutil
from dataclasses import replace

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.dataset import read_dataset, write_dataset
from dlonid.sindy import load_model
from dlonid.sindy.synthetic import synthetic_dataset

from .conftest import CONFIGS
from .test_sindy_stage import _r2_by_definition

SMOKE_STUDY = CONFIGS / "study" / "smoke.yaml"


def _run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def _workdir(tmp_path, smoke_dataset):
    w = tmp_path / "w"
    w.mkdir()
    shutil.copy(smoke_dataset, w / "dataset.h5")
    return w


def _one_step_error(pred: np.ndarray, true: np.ndarray, free: list[int]) -> tuple[float, float]:
    """Mean Euclidean position error and mean absolute wrapped angle error of the free
    terminals, over every sample of (..., 3 n_t) arrays."""
    p = pred.reshape(*pred.shape[:-1], -1, 3)[..., free, :]
    q = true.reshape(*true.shape[:-1], -1, 3)[..., free, :]
    trans = np.hypot(p[..., 0] - q[..., 0], p[..., 1] - q[..., 1]).mean()
    rot = np.abs(np.angle(np.exp(1j * (p[..., 2] - q[..., 2])))).mean()
    return float(trans), float(rot)


def test_fit_sindy_smoke_run(tmp_path, smoke_dataset):
    w = _workdir(tmp_path, smoke_dataset)
    # the smoke study's own budget and seed (what `make smoke` runs); with seed 4 the best of
    # 5 trials is the paper's lambda, T, which keeps no translational term (= persistence)
    r = _run("fit-sindy", "--study", SMOKE_STUDY, "--workdir", w, "--trials", 5, "--seed", 1)
    assert r.exit_code == 0, r.output
    s = w / "sindy"
    for name in ("metrics.json", "model.json", "coefficients.csv", "residual_coefficients.csv",
                 "rigid_body.csv", "equations.txt", "rollout.csv", "trials.csv", "optuna.db"):
        assert (s / name).is_file(), name
    m = json.loads((s / "metrics.json").read_text())
    assert m["degree"] == 2 and m["optimizer"] == "stlasso" and m["tuning"]["n_trials"] == 5
    for key in ("lambda", "threshold", "n_terms"):
        assert isinstance(m[key], int | float)
    assert len(m["rigid_body"]["C"]) == 9
    # Results, recomputed here from the dataset and the saved model. One-step test error:
    # the definition gives the stage's number (to rounding); persistence (y_{k+1} = y_k) is the
    # baseline to beat, by 10x (measured: 30x translational, 32x rotational).
    ds = read_dataset(w / "dataset.h5")
    model = load_model(s)
    te = np.flatnonzero(ds.split == 2)
    Y, U = ds.y[te], ds.u[te]
    dt = float(ds.t[1] - ds.t[0])
    pred = np.stack([Y[i, :-1] + dt * model.predict_ydot(Y[i, :-1], U[i, :-1])
                     for i in range(len(te))])
    free = [t for t in range(ds.n_terminals) if t != ds.held_terminal]
    trans, rot = _one_step_error(pred, Y[:, 1:], free)
    trans0, rot0 = _one_step_error(Y[:, :-1], Y[:, 1:], free)
    assert m["one_step"]["trans_err_m"] == pytest.approx(trans, rel=1e-9)
    assert m["one_step"]["rot_err_rad"] == pytest.approx(rot, rel=1e-9)
    assert m["one_step"]["persistence_trans_err_m"] == pytest.approx(trans0, rel=1e-9)
    assert trans < trans0 / 10 and rot < rot0 / 10
    # R² of f_rb: the paper's equation written out (tests/test_sindy_stage.py), averaged over
    # the free terminals' translational / rotational outputs
    r2 = _r2_by_definition(ds, ds.held_terminal)
    assert m["rigid_body"]["r2_trans"] == pytest.approx(
        np.mean([r2[3 * t + c] for t in free for c in (0, 1)]), rel=1e-9)
    assert m["rigid_body"]["r2_rot"] == pytest.approx(np.mean([r2[3 * t + 2] for t in free]),
                                                      rel=1e-9)
    # the fitted model explains the rates better than the rigid body alone (measured: 0.99 vs
    # 0.70 translational, 0.92 vs -2.4 rotational)
    assert m["model_r2"]["trans"] > m["rigid_body"]["r2_trans"]
    assert m["model_r2"]["rot"] > m["rigid_body"]["r2_rot"]
    assert m["provenance"]["seed"] == 1 and m["cache_check"]["max_abs_diff"] == 0.0
    # The 4 s smoke trajectories clip the 11 s rollout.
    assert m["rollout"]["clipped_to_trajectory"] and m["rollout"]["n_samples"] == 120
    # The saved model reproduces the coefficient table and is usable without refitting.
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
