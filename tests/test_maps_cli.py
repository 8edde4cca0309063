"""`dlonid fit-maps` on the smoke dataset, and its refusals of bad input (exit 2)."""

import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.dataset import read_dataset, write_dataset
from dlonid.maps.fit import prepare
from dlonid.maps.mlp import load_map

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
        assert isinstance(lookup(m, key), (int, float)), key
    _check_results(workdir, m)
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


def _rel_errors(pred: np.ndarray, true: np.ndarray) -> tuple[float, float]:
    """Mean position error (m) and mean absolute angle error (rad, from atan2 of sin, cos) of
    y_rel rows [x, y, sin, cos] per free terminal."""
    p, q = pred.reshape(len(pred), -1, 4), true.reshape(len(true), -1, 4)
    trans = np.hypot(p[..., 0] - q[..., 0], p[..., 1] - q[..., 1]).mean()
    d = np.arctan2(p[..., 2], p[..., 3]) - np.arctan2(q[..., 2], q[..., 3])
    return float(trans), float(np.abs(np.angle(np.exp(1j * d))).mean())


def _check_results(workdir: Path, m: dict) -> None:
    """Table I's numbers recomputed from the saved networks on the test split, and ĥ against
    the baselines computed here: the training mean and affine least squares q -> y_rel."""
    data = prepare(read_dataset(workdir / "dataset.h5"))
    q_tr, y_tr = data.rows(0)
    q_te, y_te = data.rows(2)
    h = load_map(workdir / "maps" / "h.pt")
    H = load_map(workdir / "maps" / "H.pt")
    trans, rot = _rel_errors(h.predict(q_te), y_te)
    assert m["h"]["trans_err_m"] == pytest.approx(trans, rel=1e-6)  # float32 networks
    assert m["h"]["rot_err_rad"] == pytest.approx(rot, rel=1e-6)
    assert m["H"]["rot_err_rad"] == pytest.approx(np.abs(H.predict(y_te) - q_te).mean(),
                                                  rel=1e-6)
    A = np.c_[q_tr, np.ones(len(q_tr))]
    W = np.linalg.lstsq(A, y_tr, rcond=None)[0]
    aff_trans, _ = _rel_errors(np.c_[q_te, np.ones(len(q_te))] @ W, y_te)
    mean_trans, mean_rot = _rel_errors(np.broadcast_to(y_tr.mean(0), y_te.shape), y_te)
    assert m["baselines"]["affine"]["h"]["trans_err_m"] == pytest.approx(aff_trans, rel=1e-6)
    # ĥ must beat the mean map by far (0.073 m). Against the affine map it depends on the
    # simulator: with the velocity-motor friction (before 2026-12-15) ĥ beat it (0.0127 vs
    # 0.0198 m with this budget); with the torque friction the joint angles are nearly collinear
    # (no stiction dead band decorrelates them, docs/notes/2026-12-15-sim-speed.md) and the
    # affine map fits better (0.0092 m) than ĥ at 2 trials of 15 epochs (0.0108 m). Nor does
    # ĥ beat the affine map's rotation, nor Ĥ affine least squares, at this budget.
    assert trans < 1.5 * aff_trans and trans < mean_trans / 3 and rot < mean_rot / 3
    assert m["H"]["rot_err_rad"] < m["baselines"]["mean"]["H"]["rot_err_rad"]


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
