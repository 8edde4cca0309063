"""The persistence baseline (docs/methods.md#persistence): its rollout keeps the free terminals
exactly where they started while the held one follows u; it passes the interface checker; its
Table II row is the independent computation on the smoke dataset; and it is an open-loop
baseline that run-install, ``--model`` and ``install.models`` refuse."""

from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.config import CompositeConfig, InstallConfig, StudyConfig, load_study
from dlonid.control.install import make_model
from dlonid.dataset import read_dataset
from dlonid.errors import ConfigError
from dlonid.evaluate.composite import evaluate_composite, rollout
from dlonid.models import PersistenceModel, registry
from dlonid.models.check import ModelCheckError, check_model
from dlonid.models.registry import NotInstallableError

from .conftest import CONFIGS

SMOKE = str(CONFIGS / "study" / "smoke.yaml")


# ----------------------------------------------------------------------------- the model
@pytest.mark.parametrize("n_t, held, mated", [(3, 0, ()), (4, 2, (0,)), (5, 1, (3, 4))])
def test_the_rollout_keeps_free_terminals_at_rest_and_the_held_one_follows_u(n_t, held, mated):
    rng = np.random.default_rng(n_t)
    m = PersistenceModel(n_t, held, mated)
    W, H, dt = 4, 40, 1 / 30
    y0 = rng.normal(0, 0.4, (W, 3 * n_t))
    U = rng.uniform(-0.05, 0.05, (W, H, 3))
    P = rollout(lambda k, y, u: m.predict_ydot(y, u), y0, U, dt)
    assert P.shape == (W, H + 1, 3 * n_t)
    for t in range(n_t):
        rows = slice(3 * t, 3 * t + 3)
        if t == held:  # rho_h(k) = rho_h(0) + dt sum_j<k u_j: the commanded motion, integrated
            want = y0[:, None, rows] + dt * np.concatenate(
                [np.zeros((W, 1, 3)), np.cumsum(U, axis=1)], axis=1)
            np.testing.assert_allclose(P[:, :, rows], want, rtol=0, atol=1e-14)
            assert np.ptp(P[:, :, rows], axis=1).min() > 0  # it did move
        else:  # free and mated terminals: bit for bit their start pose
            np.testing.assert_array_equal(P[:, :, rows],
                                          np.broadcast_to(y0[:, None, rows], (W, H + 1, 3)))
    # the model's own step is the same Euler step
    y = y0[0]
    for k in range(H):
        y = m.step(y, U[0, k], dt)
    np.testing.assert_array_equal(y, P[0, -1])


def test_its_input_matrix_is_the_held_identity_only():
    m = PersistenceModel(4, 1, mated=[3])
    y = np.random.default_rng(0).normal(size=(2, 5, 12))
    B = m.B(y)
    want = np.zeros((12, 3))
    want[3:6] = np.eye(3)
    assert B.shape == (2, 5, 12, 3)
    np.testing.assert_array_equal(B, np.broadcast_to(want, B.shape))
    B[0, 0, 0, 0] = 7.0  # a copy, not a view of one shared array
    np.testing.assert_array_equal(m.B(y[0, 0]), want)
    import casadi as ca

    Bc = m.B_casadi(ca.SX.sym("y", 12))
    assert Bc.nnz() == 3  # structurally sparse: the MPC's Jacobians stay small
    np.testing.assert_array_equal(np.array(ca.DM(Bc)), want)
    assert m.n_params == 0 and np.isnan(m.alpha_)


@pytest.mark.parametrize("n_t", [3, 4, 6])
def test_it_passes_the_interface_checker(n_t):
    check_model(lambda: PersistenceModel(n_t, n_t - 1), seed=n_t)


def test_the_checker_catches_a_persistence_that_freezes_the_held_terminal():
    class Frozen(PersistenceModel):
        def B(self, y):
            return 0.0 * super().B(y)

    with pytest.raises(ModelCheckError, match="held terminal"):
        check_model(lambda: Frozen(3, 0))


# ----------------------------------------------------------------------------- open loop only
def test_it_is_registered_as_an_open_loop_baseline():
    spec = registry.get("persistence")
    assert not spec.closed_loop and spec.needs == frozenset()
    assert registry.names()[-1] == "persistence"
    assert "persistence" not in registry.installable()
    assert set(registry.names()) - set(registry.installable()) == {"persistence"}
    assert registry.table_labels()["persistence"] == "Persistence (free terminals at rest)"
    assert registry.check_installable("rigid") == "rigid"
    with pytest.raises(NotInstallableError, match="open-loop baseline"):
        registry.check_installable("persistence")
    assert issubclass(NotInstallableError, ConfigError)


def test_install_models_refuses_it_with_a_clear_message(tmp_path):
    with pytest.raises(ValueError, match="'persistence' is an open-loop baseline of Table II"):
        InstallConfig(models=["rigid", "persistence"])
    with pytest.raises(ConfigError, match=r"install\.models.*open-loop baseline"):
        load_study(SMOKE, sets={"install.models": ["persistence"]})
    ok = StudyConfig(name="s", dlon="paper3", install={"models": list(registry.installable())})
    assert ok.install.models == list(registry.installable())
    with pytest.raises(NotInstallableError):
        make_model("persistence", 3, 0, InstallConfig(), 10)


def test_run_install_refuses_it_with_exit_2_and_writes_nothing(tmp_path):
    r = CliRunner().invoke(cli, ["-q", "run-install", "--study", "smoke", "--workdir",
                                 str(tmp_path), "--set", "install.models=[persistence]"])
    assert r.exit_code == 2, r.output
    assert "open-loop baseline" in r.output and "run-install runs: rigid" in r.output
    assert "Traceback" not in r.output
    r = CliRunner().invoke(cli, ["-q", "run-install", "--study", "smoke", "--workdir",
                                 str(tmp_path), "--model", "persistence"])
    assert r.exit_code == 2 and "persistence" in r.output, r.output
    assert not (tmp_path / "install").exists()


# ----------------------------------------------------------------------------- Table II row
def _independent_row(ds, N_e: int, H: int) -> dict[str, float]:
    """Persistence's Table II row from the dataset's arrays alone: per test trajectory, each
    free terminal's distance from its pose at k0 = N_e over k0 .. k0 + H, the worst terminal
    per step, the maximum over the horizon; mean and std (ddof 0) over windows."""
    free = [t for t in range(ds.n_terminals) if t != ds.held_terminal]
    tr, ro = [], []
    for i in ds.indices("test"):
        Y = ds.y[i, N_e:N_e + H + 1].reshape(H + 1, ds.n_terminals, 3)[:, free]
        d = Y - Y[:1]
        tr.append(np.hypot(d[..., 0], d[..., 1]).max())
        ro.append(np.abs(np.angle(np.exp(1j * d[..., 2]))).max())
    tr, ro = np.array(tr), np.array(ro)
    return {"trans_mean_m": tr.mean(), "trans_std_m": tr.std(), "rot_mean_rad": ro.mean(),
            "rot_std_rad": ro.std(), "n": tr.size}


def test_its_table2_row_is_the_independent_computation_on_the_smoke_dataset(smoke_dataset,
                                                                             tmp_path):
    shutil.copy(smoke_dataset, tmp_path / "dataset.h5")
    r = CliRunner().invoke(cli, ["-q", "eval-composite", "--study", "smoke", "--workdir",
                                 str(tmp_path)])
    assert r.exit_code == 0, r.output
    out = tmp_path / "composite"
    m = json.loads((out / "metrics.json").read_text())
    ds = read_dataset(tmp_path / "dataset.h5")
    want = _independent_row(ds, m["n_e"], m["horizon_steps"])
    assert want["n"] == m["n_windows"] >= 2 and want["trans_std_m"] > 0
    assert set(m["persistence"]) == {"trans_mean_m", "trans_std_m", "rot_mean_rad",
                                     "rot_std_rad"}
    for k in ("trans_mean_m", "trans_std_m", "rot_mean_rad", "rot_std_rad"):
        assert m["persistence"][k] == pytest.approx(want[k], rel=1e-12, abs=1e-15), k
    # on the simulated DLON every model beats doing nothing in translation
    for name in ("rigid", "least_squares", "composite"):
        assert m[name]["trans_mean_m"] < m["persistence"]["trans_mean_m"], name
    wins = [w for w in csv.DictReader((out / "windows.csv").open())
            if w["model"] == "persistence"]
    assert len(wins) == m["n_windows"]
    assert np.mean([float(w["trans_max_m"]) for w in wins]) == pytest.approx(
        want["trans_mean_m"], rel=1e-12)
    times = [t for t in csv.DictReader((out / "error_vs_time.csv").open())
             if t["model"] == "persistence"]
    assert len(times) == m["horizon_steps"] + 1 and float(times[0]["trans_mean_m"]) == 0.0


def test_its_row_is_last_with_either_alpha_schedule(smoke_dataset):
    ds = read_dataset(smoke_dataset)
    for schedule in ("fixed", "decay"):
        cfg = CompositeConfig(horizon_s=2.5, gamma_rule="fixed", alpha_schedule=schedule)
        ev = evaluate_composite(ds, cfg)
        assert list(ev.models)[-1] == "persistence"
        want = _independent_row(ds, ev.N_e, ev.H)
        assert ev.metrics()["persistence"]["rot_mean_rad"] == pytest.approx(
            want["rot_mean_rad"], rel=1e-12)
