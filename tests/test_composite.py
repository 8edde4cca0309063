"""`eval-composite`: the open-loop protocol, the gamma rule, the artifacts and the CLI."""

from __future__ import annotations

import csv
import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.config import CompositeConfig
from dlonid.dataset import Dataset, assign_splits, output_names, read_dataset, write_dataset
from dlonid.errors import DataError
from dlonid.evaluate.composite import (
    composite_fn,
    evaluate_composite,
    make_windows,
    pose_errors,
    rollout,
)
from dlonid.models import B_rb
from dlonid.se2 import compose

from .conftest import CONFIGS

CFG = CompositeConfig(horizon_s=2.0, gamma_grid=[0.8, 0.9, 0.95, 0.99])


def synthetic(n_traj=20, n_steps=100, n_t=3, held=0, rate=30.0, seed=0, deform=0.0):
    """A DLON whose outputs follow y_{k+1} = y_k + dt (B_rb(y_k) + deform D) u exactly (D: a
    fixed input-proportional deformation of the free terminals); deform = 0 is a rigid DLON."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate
    d = 3 * n_t
    D = rng.normal(size=(d, 3))
    D[3 * held:3 * held + 3] = 0.0
    Y, Yd, U = np.zeros((n_traj, n_steps, d)), np.zeros((n_traj, n_steps, d)), np.zeros(
        (n_traj, n_steps, 3))
    for i in range(n_traj):
        u = rng.uniform([-0.05, -0.05, -0.3], [0.05, 0.05, 0.3])
        rho_h = np.array([*rng.uniform(-0.2, 0.2, 2), rng.uniform(-3, 3)])
        y = np.concatenate([rho_h if t == held else compose(rho_h, [*rng.uniform(-0.6, 0.6, 2),
                                                                  rng.uniform(-1, 1)])
                            for t in range(n_t)])
        for k in range(n_steps):
            yd = (B_rb(y, held) + deform * D) @ u
            Y[i, k], Yd[i, k], U[i, k] = y, yd, u
            y = y + dt * yd
    return Dataset(y=Y, ydot=Yd, u=U, t=np.arange(n_steps) * dt,
                   split=assign_splits(n_traj, (0.7, 0.15, 0.15), seed),
                   n_terminals=n_t, held_terminal=held, sample_rate_hz=rate,
                   output_names=output_names(n_t))


# ----------------------------------------------------------------------------- pieces
def test_pose_errors_euclidean_and_wrapped():
    Y = np.zeros((1, 2, 9))
    P = Y.copy()
    P[0, 1, 3:6] = [0.3, 0.4, 2 * np.pi - 0.1]   # terminal 1: 0.5 m, 0.1 rad after wrapping
    P[0, 1, 6:9] = [0.0, -0.1, -0.2]             # terminal 2
    tr, ro = pose_errors(P, Y, [1, 2])
    np.testing.assert_allclose(tr[0, 1], [0.5, 0.1])
    np.testing.assert_allclose(ro[0, 1], [0.1, 0.2])
    np.testing.assert_array_equal(tr[0, 0], 0.0)


def test_windows_fit_before_and_predict_after_k0():
    ds = synthetic(n_steps=100)
    w = make_windows(ds, "test", 30, 60)
    i = ds.indices("test")
    assert w.k0 == 30 and w.n == len(i)
    np.testing.assert_array_equal(w.fit_ydot, ds.ydot[i, :30])
    np.testing.assert_array_equal(w.Y, ds.y[i, 30:91])
    np.testing.assert_array_equal(w.U, ds.u[i, 30:90])
    with pytest.raises(DataError, match="composite.horizon_s"):
        make_windows(ds, "test", 30, 70)


def test_rollout_alpha_one_is_the_rigid_model_and_decay_schedule():
    ds = synthetic(deform=0.5)
    w = make_windows(ds, "test", 30, 60)
    B_ls = np.random.default_rng(0).normal(size=(w.n, 9, 3))
    P1 = rollout(composite_fn(B_ls, 0, 1.0), w.Y[:, 0], w.U, ds.dt)
    Prb = rollout(lambda k, y, u: np.einsum("wij,wj->wi", B_rb(y, 0), u), w.Y[:, 0], w.U, ds.dt)
    np.testing.assert_array_equal(P1, Prb)
    # a per-step alpha: step k uses alphas[k]
    alphas = 0.9 ** np.arange(60)
    Pd = rollout(composite_fn(B_ls, 0, alphas), w.Y[:, 0], w.U, ds.dt)
    y1 = w.Y[:, 0] + ds.dt * np.einsum("wij,wj->wi", B_rb(w.Y[:, 0], 0), w.U[:, 0])
    np.testing.assert_allclose(Pd[:, 1], y1)  # alpha_0 = 1 for the first step


# ----------------------------------------------------------------------------- protocol
def test_rigid_dlon_is_predicted_exactly():
    r = evaluate_composite(synthetic(deform=0.0), CFG)
    m = r.metrics()
    assert m["rigid"]["trans_mean_m"] < 1e-12 and m["rigid"]["rot_mean_rad"] < 1e-12
    assert m["composite_residual"]["trans_mean_m"] < 1e-12  # residual of rigid data is 0
    assert m["least_squares"]["trans_mean_m"] > 1e-3        # constant velocity cannot rotate
    assert m["n_windows"] == 3 and m["n_e"] == 30 and m["horizon_steps"] == 60
    # on rigid data the rule keeps as much rigid body as the grid allows
    assert m["gamma"] == 0.99


def test_deforming_dlon_residual_form_learns_the_deformation():
    r = evaluate_composite(synthetic(deform=0.3), CFG)
    m = r.metrics()
    assert m["rigid"]["trans_mean_m"] > 1e-3
    # input-proportional deformation is exactly B_rb + B_res: alpha -> 0 is exact
    assert m["gamma_residual"] == 0.8
    assert m["composite_residual"]["trans_mean_m"] < 0.1 * m["rigid"]["trans_mean_m"]


def test_gamma_is_chosen_without_the_test_split():
    ds = synthetic(deform=0.3, seed=4)
    r1 = evaluate_composite(ds, CFG)
    test = ds.split == 2
    y = ds.y.copy()
    y[test] = synthetic(deform=3.0, seed=9).y[test]  # other test trajectories
    r2 = evaluate_composite(replace(ds, y=y), CFG)
    assert (r1.gamma, r1.gamma_residual) == (r2.gamma, r2.gamma_residual)
    assert r1.metrics()["rigid"] != r2.metrics()["rigid"]
    val = [row for row in r1.sweep if row["split"] == "validation" and row["model"] ==
           "composite"]
    best = min(val, key=lambda row: row["score"])
    assert best["gamma"] == r1.gamma and best["chosen"]


def test_fixed_rule_and_schedules():
    cfg = CFG.model_copy(update={"gamma_rule": "fixed", "gamma": 0.97})
    r = evaluate_composite(synthetic(deform=0.3), cfg)
    m = r.metrics()
    assert m["gamma"] == 0.97 and m["alpha"] == pytest.approx(0.97 ** 30)
    assert "composite_decay" in m and m["composite_decay"] != m["composite"]
    cfg = cfg.model_copy(update={"alpha_schedule": "decay"})
    assert "composite_fixed" in evaluate_composite(synthetic(deform=0.3), cfg).metrics()


def test_terminal_reduce_mean_is_at_most_max():
    ds = synthetic(deform=0.3)
    mx = evaluate_composite(ds, CFG).metrics()
    mn = evaluate_composite(ds, CFG.model_copy(update={"terminal_reduce": "mean"})).metrics()
    for k in ("rigid", "least_squares"):
        assert mn[k]["trans_mean_m"] <= mx[k]["trans_mean_m"] + 1e-15
        assert mn[k]["trans_mean_m"] > 0.3 * mx[k]["trans_mean_m"]


def test_four_terminals_other_held_and_sindy_adapter():
    ds = synthetic(n_t=4, held=2, deform=0.0, seed=2)

    class Exact:  # a fitted model with predict_ydot only: here the rigid body itself
        def predict_ydot(self, y, u):
            return np.einsum("nij,nj->ni", B_rb(y, 2), u)

    r = evaluate_composite(ds, CFG, sindy=Exact())
    m = r.metrics()
    assert m["free_terminals"] == [0, 1, 3]
    assert m["sindy"]["trans_mean_m"] < 1e-12 and m["rigid"]["trans_mean_m"] < 1e-12
    assert {"trans_max_m_t0", "trans_max_m_t1", "trans_max_m_t3"} <= set(r.window_rows()[0])


def test_deterministic():
    ds = synthetic(deform=0.2)
    a, b = evaluate_composite(ds, CFG).metrics(), evaluate_composite(ds, CFG).metrics()
    assert a == b


# ----------------------------------------------------------------------------- CLI
def _work(tmp_path: Path, ds: Dataset | Path) -> Path:
    work = tmp_path / "work"
    work.mkdir()
    if isinstance(ds, Path):
        shutil.copy(ds, work / "dataset.h5")
    else:
        write_dataset(work / "dataset.h5", ds)
    return work


def test_cli_on_smoke_dataset(tmp_path, smoke_dataset):
    work = _work(tmp_path, smoke_dataset)
    res = CliRunner().invoke(cli, ["eval-composite", "--study", "smoke", "--workdir", str(work)])
    assert res.exit_code == 0, res.output
    out = work / "composite"
    m = json.loads((out / "metrics.json").read_text())
    for model in ("rigid", "least_squares", "composite"):
        assert set(m[model]) >= {"trans_mean_m", "trans_std_m", "rot_mean_rad", "rot_std_rad"}
    # The rigid body's row recomputed here: each window (trajectory, k0 from windows.csv)
    # rolled out with B_rb and the recorded u; per window the max over the horizon of the
    # worst free terminal's error; mean over windows.
    ds = read_dataset(work / "dataset.h5")
    wins = [r for r in csv.DictReader((out / "windows.csv").open()) if r["model"] == "rigid"]
    free = [t for t in range(ds.n_terminals) if t != ds.held_terminal]
    errs = []
    for r in wins:
        i, k0 = int(r["trajectory"]), int(r["k0"])
        y = ds.y[i, k0].copy()
        worst_t = worst_r = 0.0
        for j in range(m["horizon_steps"]):
            y = y + ds.dt * B_rb(y, ds.held_terminal) @ ds.u[i, k0 + j]
            d = (y - ds.y[i, k0 + j + 1]).reshape(-1, 3)[free]
            worst_t = max(worst_t, np.hypot(d[:, 0], d[:, 1]).max())
            worst_r = max(worst_r, np.abs(np.angle(np.exp(1j * d[:, 2]))).max())
        errs.append((worst_t, worst_r))
    errs = np.array(errs)
    assert m["rigid"]["trans_mean_m"] == pytest.approx(errs[:, 0].mean(), rel=1e-9)
    assert m["rigid"]["rot_mean_rad"] == pytest.approx(errs[:, 1].mean(), rel=1e-9)
    # On the deforming DLON the composite must beat the rigid body in both components (a
    # baseline it must beat; measured 3.4x translational and 3.8x rotational): by 2x.
    assert m["composite"]["trans_mean_m"] < m["rigid"]["trans_mean_m"] / 2
    assert m["composite"]["rot_mean_rad"] < m["rigid"]["rot_mean_rad"] / 2
    assert {"gamma", "n_e", "horizon_steps", "n_windows"} <= set(m)
    assert m["n_e"] == 30 and m["horizon_steps"] == 75 and m["n_windows"] == 2
    assert "sindy" not in m and m["provenance"]["config_sha256"]
    rows = list(csv.DictReader((out / "windows.csv").open()))
    assert len(rows) == m["n_windows"] * 6  # 5 models and the persistence baseline
    times = list(csv.DictReader((out / "error_vs_time.csv").open()))
    assert len(times) == 6 * 76 and float(times[0]["trans_mean_m"]) == 0.0
    sweep = list(csv.DictReader((out / "gamma_sweep.csv").open()))
    assert {r["split"] for r in sweep} == {"validation", "test"}
    assert sum(r["chosen"] == "True" for r in sweep if r["model"] == "composite") == 2

    res = CliRunner().invoke(cli, ["eval-composite", "--study", "smoke", "--workdir",
                                   str(work), "--gamma", "0.9"])
    assert res.exit_code == 0, res.output
    m = json.loads((out / "metrics.json").read_text())
    assert m["gamma"] == 0.9 and m["gamma_rule"] == "fixed"


def test_cli_four_terminal_dataset(tmp_path):
    work = _work(tmp_path, synthetic(n_t=4, held=1, n_steps=110, seed=3, deform=0.1))
    res = CliRunner().invoke(cli, ["eval-composite", "--study", "smoke", "--workdir", str(work)])
    assert res.exit_code == 0, res.output
    assert json.loads((work / "composite" / "metrics.json").read_text())["free_terminals"] == \
        [0, 2, 3]


def test_cli_missing_dataset_names_collect(tmp_path):
    res = CliRunner().invoke(cli, ["eval-composite", "--study", "smoke", "--workdir",
                                   str(tmp_path / "nothing")])
    assert res.exit_code == 2
    assert "dlonid collect" in res.output
    assert not (tmp_path / "nothing" / "composite").exists()


def test_cli_too_short_for_the_horizon(tmp_path):
    work = _work(tmp_path, synthetic(n_steps=60))
    res = CliRunner().invoke(cli, ["eval-composite", "--study", "smoke", "--workdir", str(work)])
    assert res.exit_code == 2
    assert "composite.horizon_s" in res.output and "Traceback" not in res.output


def test_cli_bad_config_value(tmp_path, smoke_dataset):
    study = tmp_path / "s.yaml"
    data = yaml.safe_load((CONFIGS / "study" / "smoke.yaml").read_text())
    data.setdefault("composite", {})["gamma_grid"] = [0.5, 1.5]
    study.write_text(yaml.safe_dump(data))
    work = _work(tmp_path, smoke_dataset)
    res = CliRunner().invoke(cli, ["eval-composite", "--study", str(study), "--workdir",
                                   str(work)])
    assert res.exit_code == 2
    assert "composite.gamma_grid" in res.output


def _rigid_sindy(n_t: int, held: int, dt: float):
    """A degree-2 SINDy model whose Xi is exactly the rigid body (features vx, vy, wz and the
    products of wz with the held and free positions)."""
    from dlonid.sindy.library import feature_index, polynomial_powers
    from dlonid.sindy.model import SindyModel

    d = 3 * n_t
    powers = polynomial_powers(d + 3, 2)
    Xi = np.zeros((powers.shape[0], d))
    vx, vy, wz = d, d + 1, d + 2

    def put(col, exps, v):
        Xi[feature_index(powers, exps), col] += v

    for t in range(n_t):
        put(3 * t, {vx: 1}, 1.0)
        put(3 * t + 1, {vy: 1}, 1.0)
        put(3 * t + 2, {wz: 1}, 1.0)
        if t != held:
            put(3 * t, {3 * held + 1: 1, wz: 1}, 1.0)
            put(3 * t, {3 * t + 1: 1, wz: 1}, -1.0)
            put(3 * t + 1, {3 * t: 1, wz: 1}, 1.0)
            put(3 * t + 1, {3 * held: 1, wz: 1}, -1.0)
    return SindyModel(Xi=Xi, powers=powers, output_names=output_names(n_t),
                      input_names=("vx", "vy", "wz"), held_terminal=held, dt=dt)


def test_cli_adds_the_sindy_row_from_sindy_dir(tmp_path):
    ds = synthetic(n_steps=110, held=1, seed=5)
    work = _work(tmp_path, ds)
    model = _rigid_sindy(3, 1, ds.dt)
    model.save(work / "sindy" / "model.json")
    run = ["eval-composite", "--study", "smoke", "--workdir", str(work)]
    # no metrics.json yet: an unfinished fit is skipped
    res = CliRunner().invoke(cli, run)
    assert res.exit_code == 0, res.output
    assert "sindy" not in json.loads((work / "composite" / "metrics.json").read_text())
    (work / "sindy" / "metrics.json").write_text("{}")
    res = CliRunner().invoke(cli, run)
    assert res.exit_code == 0, res.output
    m = json.loads((work / "composite" / "metrics.json").read_text())
    assert m["sindy"]["trans_mean_m"] < 1e-12 and m["sindy"]["rot_mean_rad"] < 1e-12
    # a model fitted with another held terminal is a stale artifact: refused, exit 2
    _rigid_sindy(3, 0, ds.dt).save(work / "sindy" / "model.json")
    res = CliRunner().invoke(cli, run)
    assert res.exit_code == 2 and "dlonid fit-sindy" in res.output


def test_diverging_model_is_counted_not_averaged():
    ds = synthetic(deform=0.0)

    class Blows:  # diverges on the first test window only
        def predict_ydot(self, y, u):
            out = np.einsum("nij,nj->ni", B_rb(y, 0), u)
            out[0] = 1e300 * (1 + np.abs(y[0]))
            return out

    r = evaluate_composite(ds, CFG, sindy=Blows())
    s = r.metrics()["sindy"]
    assert s["n_diverged"] == 1 and s["trans_mean_m"] < 1e-12
    assert "n_diverged" not in r.metrics()["rigid"]
