"""The fit-sindy stage on data from known dynamics C·f_rb + f_res, and the tuning shortcut."""

from __future__ import annotations

import numpy as np
import pytest

from dlonid.config import SindyConfig
from dlonid.dataset import read_dataset
from dlonid.sindy.fit import fit_pysindy, fit_sindy, library_inputs
from dlonid.sindy.library import feature_index, polynomial_powers, theta
from dlonid.sindy.optimizer import CompressedProblem, make_optimizer
from dlonid.sindy.rigid import rigid_body_rates
from dlonid.sindy.synthetic import synthetic_dataset

# Exact rates and no noise: tiny λ, T below the smallest true coefficient (0.1).
TIGHT = {"stlasso": {"lam_range": (1e-7, 1e-5), "threshold_range": (1e-3, 1e-2)},
         "stlsq": {"lam_range": (1e-10, 1e-8), "threshold_range": (1e-3, 1e-2)}}


def _cfg(optimizer: str, **kw) -> SindyConfig:
    return SindyConfig(optimizer=optimizer, n_trials=kw.pop("n_trials", 4),
                       **{**TIGHT[optimizer], **kw})


def _r2_by_definition(ds, held: int) -> np.ndarray:
    """R² of f_rb against ẏ per output, written out from the paper's equation."""
    y, u, yd = ds.y.reshape(-1, ds.y.shape[-1]), ds.u.reshape(-1, 3), ds.ydot.reshape(
        -1, ds.y.shape[-1])
    vx, vy, wz = u.T
    out = []
    for t in range(ds.n_terminals):
        if t == held:
            f = [vx, vy, wz]
        else:
            f = [vx + (y[:, 3 * held + 1] - y[:, 3 * t + 1]) * wz,
                 vy + (y[:, 3 * t] - y[:, 3 * held]) * wz, wz]
        for c in range(3):
            d = yd[:, 3 * t + c]
            out.append(1 - np.sum((d - f[c]) ** 2) / np.sum((d - d.mean()) ** 2))
    return np.array(out)


CASES = [  # (n_terminals, held, C of the outputs, optimizer): 2 and 3 free terminals
    (3, 1, np.linspace(0.55, 0.95, 9), "stlasso"),
    (4, 2, np.linspace(1.2, 0.7, 12), "stlasso"),
    (3, 2, np.array([0.9, 0.8, 0.6, 0.7, 0.75, 0.5, 1, 1, 1]), "stlsq"),
    (4, 3, np.full(12, 0.85), "stlsq"),
]


@pytest.mark.parametrize(("n_t", "held", "C", "optimizer"), CASES)
def test_recovers_structure_and_C(n_t, held, C, optimizer):
    ds, truth = synthetic_dataset(n_t, held, C, seed=n_t + held)
    r = fit_sindy(ds, _cfg(optimizer), seed=0)
    assert np.array_equal(r.model.Xi != 0, truth.Xi != 0)
    assert np.allclose(r.model.Xi, truth.Xi, rtol=1e-3, atol=1e-6)
    free = [i for i in range(3 * n_t) if i // 3 != held]
    for name in ("input", "bilinear", "pattern"):
        est = r.rigid.C_estimates[name]
        ok = ~np.isnan(est)
        assert np.all(np.abs(est[ok] / truth.C[ok] - 1) < 0.01), name
    # The projection of f_s on f_rb is C plus the residual's share along f_rb.
    f_rb = rigid_body_rates(ds.y, ds.u, held).reshape(-1, 3 * n_t)
    f_res = (theta(library_inputs(ds), truth.powers) @ truth.Xi_res).reshape(-1, 3 * n_t)
    want_proj = truth.C + (f_res * f_rb).sum(0) / (f_rb * f_rb).sum(0)
    assert np.allclose(r.rigid.C_estimates["projection"], want_proj, rtol=1e-3)
    assert np.all(np.abs(r.rigid.C[free] / truth.C[free] - 1) < 0.01)
    assert np.allclose(r.rigid.Xi_res, truth.Xi_res, atol=1e-5)
    m = r.metrics["rigid_body"]
    want = _r2_by_definition(ds, held)
    assert np.allclose(m["r2_per_output"], want, rtol=1e-12, atol=1e-12)
    assert m["r2_trans"] == pytest.approx(np.mean([want[i] for i in free if i % 3 < 2]))
    assert m["r2_rot"] == pytest.approx(np.mean([want[i] for i in free if i % 3 == 2]))
    # One-step errors of the exact model are only the Euler step against the RK4 data.
    e = r.metrics["one_step"]
    assert e["trans_err_m"] < 1e-2 * e["persistence_trans_err_m"]


def test_degree_three_finds_the_same_model():
    ds, truth = synthetic_dataset(3, 1, np.linspace(0.6, 0.9, 9), seed=7)
    r = fit_sindy(ds, _cfg("stlasso", degree=3), seed=0)
    powers3 = polynomial_powers(12, 3)
    want = np.zeros((powers3.shape[0], 9))
    for j, row in enumerate(truth.powers):
        want[feature_index(powers3, dict(enumerate(row)))] = truth.Xi[j]
    assert np.array_equal(r.model.Xi != 0, want != 0)
    assert np.all(np.abs(r.rigid.C / truth.C - 1) < 0.01)


def test_degree_one_runs_without_bilinear_features():
    ds, truth = synthetic_dataset(3, 1, np.full(9, 0.8), seed=8)
    r1 = fit_sindy(ds, _cfg("stlsq", degree=1, threshold_range=(1e-4, 1e-3),
                            c_estimate="pattern"), seed=0)  # pattern = input at degree 1
    m = r1.metrics["rigid_body"]
    assert m["bilinear_features_in_library"] is False
    assert all(v is None for v in m["C_estimates"]["bilinear"])
    assert m["C"] == m["C_estimates"]["input"]
    assert r1.model.Xi.shape == (13, 9)  # 1 + 9 outputs + 3 inputs
    r2 = fit_sindy(ds, _cfg("stlsq"), seed=0)
    # R² is of f_rb itself: the same whatever the library.
    assert m["r2_trans"] == r2.metrics["rigid_body"]["r2_trans"]


@pytest.mark.parametrize("optimizer", ["stlasso", "stlsq"])
@pytest.mark.parametrize(("lam", "T"), [(0.957, 0.108), (0.01, 0.01)])
def test_compressed_trial_equals_pysindy_fit(optimizer, lam, T, smoke_dataset):
    ds = read_dataset(smoke_dataset).subset("train")
    Xi_ps, powers = fit_pysindy(ds, 2, make_optimizer(optimizer, lam, T))
    m = 3 * ds.n_terminals
    problem = CompressedProblem.from_arrays(
        theta(library_inputs(ds), powers).reshape(-1, powers.shape[0]), ds.ydot.reshape(-1, m))
    Xi_c = problem.fit(make_optimizer(optimizer, lam, T))
    # Both run the same arithmetic on the same QR factor: identical bits.
    assert np.array_equal(Xi_c, Xi_ps)


@pytest.mark.parametrize(("lam", "T"), [(0.957, 0.108), (0.01, 0.01)])
def test_compressed_stlsq_equals_plain_pysindy_stlsq(lam, T, smoke_dataset):
    import pysindy as ps

    ds = read_dataset(smoke_dataset).subset("train")
    Xi_c, _ = fit_pysindy(ds, 2, make_optimizer("stlsq", lam, T))
    Xi_plain, _ = fit_pysindy(ds, 2, ps.STLSQ(threshold=T, alpha=lam, unbias=False))
    assert np.array_equal(Xi_c != 0, Xi_plain != 0)
    # Ridge solved from the Gram of all rows vs of the compressed rows: equal up to the
    # rounding of ΘᵀΘ amplified by cond(ΘᵀΘ + λI) (measured: 1e-15 at λ = 0.957, 6e-9 at 0.01).
    assert np.allclose(Xi_c, Xi_plain, rtol=1e-7, atol=1e-10)


def test_same_seed_same_result_and_resume(tmp_path):
    ds, _ = synthetic_dataset(3, 1, np.full(9, 0.8), n_trajectories=40, seed=9)
    cfg = SindyConfig(n_trials=5)
    a = fit_sindy(ds, cfg, seed=3)
    b = fit_sindy(ds, cfg, seed=3)
    assert a.metrics["lambda"] == b.metrics["lambda"] and np.array_equal(a.model.Xi, b.model.Xi)
    assert a.trials[0]["lam"] == 0.957 and a.trials[0]["T"] == 0.108  # the paper's trial
    storage = f"sqlite:///{tmp_path / 'optuna.db'}"
    first = fit_sindy(ds, SindyConfig(n_trials=3), seed=3, storage=storage)
    resumed = fit_sindy(ds, SindyConfig(n_trials=5), seed=3, storage=storage)
    assert first.metrics["tuning"]["new_trials"] == 3
    assert resumed.metrics["tuning"]["new_trials"] == 2
    assert resumed.metrics["tuning"]["n_trials"] == 5
    assert [t["lam"] for t in resumed.trials[:3]] == [t["lam"] for t in first.trials]
    # ... and the resumed study is the uninterrupted one: trial k's sampler is seeded from
    # (seed, k), not once per process.
    assert [(t["lam"], t["T"]) for t in resumed.trials] == [(t["lam"], t["T"]) for t in a.trials]


def test_resumed_tuning_ends_where_the_uninterrupted_one_does(tmp_path):
    ds, _ = synthetic_dataset(3, 1, np.full(9, 0.8), n_trajectories=40, seed=9)
    once = fit_sindy(ds, SindyConfig(n_trials=5), seed=3)
    storage = f"sqlite:///{tmp_path / 'optuna.db'}"
    fit_sindy(ds, SindyConfig(n_trials=3), seed=3, storage=storage)
    resumed = fit_sindy(ds, SindyConfig(n_trials=5), seed=3, storage=storage)
    assert [(t["lam"], t["T"]) for t in resumed.trials] == [(t["lam"], t["T"])
                                                           for t in once.trials]
    assert (resumed.metrics["lambda"], resumed.metrics["threshold"]) == (
        once.metrics["lambda"], once.metrics["threshold"])
    assert np.array_equal(resumed.model.Xi, once.model.Xi)


def test_rollout_clipped_to_trajectory():
    ds, _ = synthetic_dataset(3, 1, np.full(9, 0.8), n_trajectories=40, n_steps=45, seed=10)
    r = fit_sindy(ds, _cfg("stlsq", n_trials=2), seed=0)
    ro = r.metrics["rollout"]
    assert ro["clipped_to_trajectory"] and ro["n_samples"] == 45
    assert ro["duration_s"] == pytest.approx(44 / 30)
    assert r.rollout_pred.shape == (45, 9) and ro["diverged_at_s"] is None
    # An exact model reproduces the recorded trajectory up to Euler vs RK4 integration.
    assert ro["max_trans_err_m"] < 2e-3
    r11 = fit_sindy(ds, _cfg("stlsq", n_trials=1, rollout_s=0.5), seed=0)
    assert r11.metrics["rollout"]["n_samples"] == 16
    assert not r11.metrics["rollout"]["clipped_to_trajectory"]
