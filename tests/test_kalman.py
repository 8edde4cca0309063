"""The kalman estimator (dlonid/models/kalman.py): the filter's steady state is the Riccati
solution, a missing measurement is a prediction, it recovers a known B from noisy samples
better than raw differencing, it is the raw run without noise, and a dropout burst during a TM
feeds the loop finite values."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from dlonid.config import InstallConfig, SimConfig
from dlonid.config.install import SensingConfig
from dlonid.control.install import _Loop, install_dlon
from dlonid.control.sensing import PoseTracker
from dlonid.models.estimators import RawDifferences, make_state_filter
from dlonid.models.kalman import PoseKalman, covariances
from dlonid.models.rigid import B_rb, RigidBodyModel

from .test_sensing import _digest, tiny  # noqa: F401  (tiny: the fixture)

DT = 1 / 30


def test_a_scalar_random_walks_steady_state_gain_is_the_riccati_solutions():
    q, r = 2e-8, 2.5e-7  # (0.14 mm)^2 per period, (0.5 mm)^2
    kf = PoseKalman(np.array([r]), np.array([q]))
    kf.start(np.zeros(1))
    rng = np.random.default_rng(0)
    for _ in range(300):
        kf.predict(lambda x: x)
        kf.update(rng.normal(0, np.sqrt(r), 1), np.ones(1, bool))
    # predicted covariance P of x_{k+1} = x_k + w, z = x + v: the filtering DARE (a = h = 1)
    P = solve_discrete_are(np.eye(1), np.eye(1), np.array([[q]]), np.array([[r]]))[0, 0]
    assert kf.K_[0, 0] == pytest.approx(P / (P + r), rel=1e-9)
    assert kf.P_[0, 0] == pytest.approx(P * r / (P + r), rel=1e-9)  # the posterior


def test_a_missing_measurement_is_a_prediction_and_widens_the_covariance():
    kf = PoseKalman(np.full(3, 1e-6), np.full(3, 1e-8))
    kf.start(np.zeros(3))
    P0 = kf.P_.copy()
    kf.predict(lambda x: x + [0.01, 0.0, 0.0])
    kf.update(np.array([9.0, 9.0, 9.0]), np.zeros(3, bool))  # nothing seen
    np.testing.assert_array_equal(kf.x_, [0.01, 0.0, 0.0])
    np.testing.assert_allclose(kf.P_, P0 + 1e-8 * np.eye(3))
    kf.update(np.array([0.02, 9.0, 9.0]), np.array([True, False, False]))  # one seen
    assert 0.01 < kf.x_[0] < 0.02 and kf.x_[1] == 0.0 and kf.x_[2] == 0.0


def test_without_measurement_noise_the_filtered_pose_is_the_measurement():
    # the gain tends to the identity as R -> 0; at R = 0 no filter is built (the raw run)
    kf = PoseKalman(np.full(6, 1e-30), np.full(6, 1e-10))
    kf.start(np.zeros(6))
    z = np.linspace(0.1, 0.6, 6)
    kf.predict(lambda x: x + 0.05)
    kf.update(z, np.ones(6, bool))
    np.testing.assert_allclose(kf.x_, z, rtol=0, atol=1e-15)
    assert make_state_filter(InstallConfig(estimator="kalman"), 3) is None
    noisy = InstallConfig(estimator="kalman", noise={"pos_std_m": 5e-4, "rot_std_rad": 5e-3})
    assert isinstance(make_state_filter(noisy, 3), PoseKalman)
    assert make_state_filter(noisy.model_copy(update={"estimator": "raw"}), 3) is None


def test_covariances_come_from_the_noise_and_the_full_scale_input():
    c = InstallConfig(noise={"pos_std_m": 5e-4, "rot_std_rad": 5e-3}, kalman_q_frac=0.2)
    r, q = covariances(c, 2)
    np.testing.assert_allclose(r, np.tile([2.5e-7, 2.5e-7, 2.5e-5], 2))
    np.testing.assert_allclose(np.sqrt(q), np.tile([0.2 * 0.05 / 30, 0.2 * 0.05 / 30,
                                                    0.2 * 0.3 / 30], 2))


def _synthetic(noise: float, seed: int, n: int):
    """A known B = B_rb + a DLON-specific part, MPC-like inputs (one direction, small
    jitter), poses integrated and measured with noise (as tests/test_sensing.py's)."""
    rng = np.random.default_rng(seed)
    y0 = np.array([0.0, 0.0, 0.0, 0.2, 0.05, 0.3])
    B = B_rb(y0, 0, (), 2)
    B[3:] += rng.normal(0, 0.3, (3, 3)) * [1, 1, 0.1]
    U = np.array([0.04, 0.02, 0.05]) + rng.normal(0, 0.003, (n, 3))
    Y = y0 + np.vstack([np.zeros(6), np.cumsum(DT * U @ B.T, axis=0)])
    return Y + rng.normal(0, 1, Y.shape) * np.tile([noise, noise, 10 * noise], 2), U, B


def _filtered_samples(Z: np.ndarray, U: np.ndarray, noise: float) -> np.ndarray:
    """The tracker's samples with the Kalman filter; the process model is the rigid body
    (what the composite predicts with at the start of a TM), not the true B."""
    c = InstallConfig(noise={"pos_std_m": noise, "rot_std_rad": 10 * noise})
    tr = PoseTracker(SensingConfig(), 2, DT, 0, PoseKalman(*covariances(c, 2)))
    tr.start(Z[0].reshape(2, 3))
    model, out = RigidBodyModel(2, held=0), []
    for z, u in zip(Z[1:], U, strict=True):
        tr.ingest(z.reshape(2, 3), u, model)
        assert tr.sample_ is not None
        out.append(tr.sample_[0])
    return np.array(out)


def test_the_filter_recovers_B_better_than_raw_differences_from_noisy_samples():
    raw_err, kf_err = [], []
    free = slice(3, 6)  # the free terminal's rows (the held block is known)
    for seed in range(20):
        Z, U, B = _synthetic(5e-4, seed, 60)
        raw = RawDifferences().fit(np.diff(Z, axis=0) / DT, U, None)
        kf = RawDifferences().fit(_filtered_samples(Z, U, 5e-4), U, None)
        raw_err.append(np.linalg.norm((raw - B)[free]))
        kf_err.append(np.linalg.norm((kf - B)[free]))
    # stated tolerance: at most half the raw error on average, and better on most seeds
    assert np.mean(kf_err) < 0.5 * np.mean(raw_err)
    assert np.mean(np.less(kf_err, raw_err)) >= 0.8


def test_kalman_without_noise_is_the_raw_run(tiny):  # noqa: F811
    cfg = InstallConfig(N_bar=600, max_tms=6, sensing={"latency_periods": 1,
                                                       "dropout_rate": 0.02})
    runs = [install_dlon(*tiny, SimConfig(), cfg.model_copy(update={"estimator": e}),
                         "composite", seed=1) for e in ("raw", "kalman")]
    assert _digest(runs[0]) == _digest(runs[1])


def test_a_dropout_burst_during_a_tm_feeds_the_kalman_loop_finite_values(tiny):  # noqa: F811
    problem, dlon = tiny
    cfg = InstallConfig(N_bar=600, max_tms=6, estimator="kalman",
                        noise={"pos_std_m": 5e-4, "rot_std_rad": 5e-3},
                        sensing={"dropout_rate": 0.3, "dropout_burst": 10,
                                 "latency_periods": 1})
    loop = _Loop(problem, dlon, SimConfig(), cfg, "composite", 0, None, {})
    assert isinstance(loop.tracker.filter, PoseKalman)
    run = loop.run()
    ctl = run.phase == 1
    assert loop.tracker.n_incomplete_ > 20 and ctl.sum() > 20  # bursts while controlling
    assert np.all(np.isfinite(run.u)) and np.all(np.isfinite(run.y))
    assert np.all(np.isfinite(run.alpha[ctl]))
    assert np.all(np.isfinite(loop.tracker.filter.P_))
    assert run.reason in ("installed", "") or "TM limit" in run.reason, run.reason


@pytest.mark.parametrize("feeds", ["both", "state", "samples"])
def test_feeds_gives_the_filtered_poses_to_the_state_or_the_samples_or_both(feeds):
    Z, U, _ = _synthetic(5e-4, 0, 20)
    c = InstallConfig(noise={"pos_std_m": 5e-4, "rot_std_rad": 5e-3})
    tr = PoseTracker(SensingConfig(), 2, DT, 0, PoseKalman(*covariances(c, 2), feeds=feeds))
    tr.start(Z[0].reshape(2, 3))
    for k, (z, u) in enumerate(zip(Z[1:], U, strict=True)):
        x_prev = tr.filter.x_.copy()
        est = tr.ingest(z.reshape(2, 3), u, RigidBodyModel(2, held=0))
        raw_diff, kf_diff = (z - Z[k]) / DT, (tr.filter.x_ - x_prev) / DT
        assert tr.sample_ is not None
        np.testing.assert_array_equal(tr.sample_[0], raw_diff if feeds == "state" else kf_diff)
        np.testing.assert_array_equal(est.ravel(), z if feeds == "samples" else tr.filter.x_)
    assert not np.array_equal(tr.filter.x_, Z[-1])  # the filter did filter
    with pytest.raises(ValueError, match="feeds"):
        PoseKalman(np.ones(3), np.ones(3), feeds="mpc")
