"""Sensing (noise, latency, dropout), the estimator slot and the settled release of run-install
(issue 12 items 1-3)."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from pydantic import ValidationError

from dlonid.config import InstallConfig, SimConfig
from dlonid.config.install import SensingConfig
from dlonid.control.install import _Loop, install_dlon
from dlonid.control.release import ReleaseGate
from dlonid.control.run import load_problem
from dlonid.control.sensing import GilbertDropout, Latency, PoseTracker
from dlonid.models.estimators import RawDifferences, RigidPrior
from dlonid.models.rigid import B_rb, RigidBodyModel
from dlonid.sim.model import build_model
from dlonid.sim.simulator import DlonSim

from .conftest import ROOT

TINY = ROOT / "dlonid" / "configs" / "problems" / "tiny.yaml"


@pytest.fixture(scope="module")
def tiny():
    problem, dlon, _ = load_problem(str(TINY))
    return problem, dlon


def _cfg(**kw) -> InstallConfig:
    return InstallConfig(**{"N_bar": 600, "max_tms": 6, **kw})


# ----------------------------------------------------------------------------- sensing models
def test_pose_noise_has_its_stated_std_on_a_simulated_run(tiny):
    _, dlon = tiny
    sim = DlonSim(build_model(dlon, 1 / 240), SimConfig())
    rng = np.random.default_rng(0)
    with sim:
        sim.reset(base_pose=np.zeros(3))
        truth = sim.observe()
        err = np.array([sim.observe(rng, 5e-4, 5e-3) - truth for _ in range(2000)])
    std = err.reshape(-1, 3).std(axis=0)
    np.testing.assert_allclose(std, [5e-4, 5e-4, 5e-3], rtol=0.05)  # 6000 draws each: ~1 %


def test_dropout_has_its_stated_rate_and_burst_length():
    d = GilbertDropout(4, rate=0.1, burst=5.0, rng=np.random.default_rng(1))
    y, ok = np.zeros((4, 3)), np.ones(4, bool)
    missing = np.array([~d.apply(y, ok)[1] for _ in range(40000)])  # (periods, terminals)
    assert missing.mean() == pytest.approx(0.1, abs=0.01)
    bursts = []
    for col in missing.T:  # lengths of the runs of True
        edges = np.flatnonzero(np.diff(np.r_[0, col.astype(int), 0]))
        bursts += list(edges[1::2] - edges[::2])
    assert np.mean(bursts) == pytest.approx(5.0, rel=0.1)
    never = GilbertDropout(4, 0.0, 3.0, np.random.default_rng(0))
    assert all(never.apply(y, ok)[1].all() for _ in range(1000))  # rate 0: nothing missing


def test_latency_delivers_the_measurement_k_periods_old():
    tr = PoseTracker(SensingConfig(latency_periods=2, latency_compensation="none"), 2, 1 / 30, 0)
    ys = [np.full((2, 3), float(i)) for i in range(8)]
    got = [tr.start(ys[0])] + [tr.ingest(y, np.zeros(3), None) for y in ys[1:]]
    assert [g[0, 0] for g in got] == [0, 0, 0, 1, 2, 3, 4, 5]
    lat = Latency(0)
    assert lat.apply(ys[3], np.ones(2, bool))[0] is ys[3]


def test_latency_compensation_predicts_the_held_terminal_exactly():
    model = RigidBodyModel(2, held=0)
    tr = PoseTracker(SensingConfig(latency_periods=3), 2, 0.1, 0)
    y, u = np.zeros((2, 3)), np.array([0.01, -0.02, 0.0])
    tr.start(y)
    for _ in range(6):
        y = y.copy()
        y[0] += 0.1 * u  # the held terminal follows u exactly
        est = tr.ingest(y, u, model)
    np.testing.assert_allclose(est[0], y[0], atol=1e-12)


# ----------------------------------------------------------------------------- estimators
def _synthetic(noise: float, seed: int, n: int = 30, dt: float = 1 / 30):
    """A known B = B_rb + a DLON-specific part; MPC-like inputs (one direction, small
    jitter); poses integrated and measured with noise."""
    rng = np.random.default_rng(seed)
    y0 = np.array([0.0, 0.0, 0.0, 0.2, 0.05, 0.3])
    prior = B_rb(y0, 0, (), 2)
    B = prior.copy()
    B[3:] += rng.normal(0, 0.3, (3, 3)) * [1, 1, 0.1]
    U = np.array([0.04, 0.02, 0.05]) + rng.normal(0, 0.003, (n, 3))
    Y = y0 + np.vstack([np.zeros(6), np.cumsum(dt * U @ B.T, axis=0)])
    Y = Y + rng.normal(0, 1, Y.shape) * np.tile([noise, noise, 10 * noise], 2)
    return np.diff(Y, axis=0) / dt, U, prior, B


def _est(noise: float) -> tuple[RawDifferences, RigidPrior]:
    return RawDifferences(), RigidPrior(noise, 10 * noise, 1 / 30, (0.05, 0.05, 0.3))


def test_rigid_prior_recovers_B_better_than_raw_differences_from_noisy_samples():
    raw_err, post_err = [], []
    for seed in range(20):
        Ydot, U, prior, B = _synthetic(5e-4, seed)
        raw, post = _est(5e-4)
        free = slice(3, 6)  # the free terminal's rows (the held block is known)
        raw_err.append(np.linalg.norm((raw.fit(Ydot, U, prior) - B)[free]))
        post_err.append(np.linalg.norm((post.fit(Ydot, U, prior) - B)[free]))
    # stated tolerance: at most half the raw error on average, and better on most seeds
    assert np.mean(post_err) < 0.5 * np.mean(raw_err)
    assert np.mean(np.less(post_err, raw_err)) >= 0.8


def test_rigid_prior_equals_raw_differences_without_noise():
    Ydot, U, prior, B = _synthetic(0.0, 3)
    raw, post = _est(0.0)
    np.testing.assert_array_equal(post.fit(Ydot, U, prior), raw.fit(Ydot, U, prior))


# ----------------------------------------------------------------------------- the loop
def test_a_dropout_burst_during_a_tm_does_not_crash_or_feed_a_non_finite_input(tiny):
    problem, dlon = tiny
    cfg = _cfg(sensing={"dropout_rate": 0.3, "dropout_burst": 10, "latency_periods": 1})
    loop = _Loop(problem, dlon, SimConfig(), cfg, "composite", 0, None, {})
    run = loop.run()
    ctl = run.phase == 1
    assert loop.tracker.n_incomplete_ > 20 and ctl.sum() > 20  # bursts while controlling
    assert np.all(np.isfinite(run.u)) and np.all(np.isfinite(run.y))
    assert np.all(np.isfinite(run.alpha[ctl]))
    assert run.reason in ("installed", "") or "TM limit" in run.reason, run.reason


def _digest(run) -> str:
    h = hashlib.sha256()
    for k in ("t", "y", "u", "held", "tm", "phase", "alpha", "c", "c_terminal", "ws_excess",
              "base_pose", "q"):
        h.update(np.ascontiguousarray(getattr(run, k)).tobytes())
    h.update(repr([(e.k, e.kind, e.terminal, e.detail) for e in run.events]).encode())
    return h.hexdigest()[:16]


# Sensing that is off must be the identity: settings that cannot act (a burst length with no
# dropout, a compensation rule with no latency) must not change a byte of the run, which they
# would if the off path drew random numbers or touched the measurement. Compared within one run
# of the tests: a digest recorded on another machine is not a stable reference, because
# OpenBLAS picks its kernels by CPU (the noisy composite run's digest differs between
# OPENBLAS_CORETYPE=SkylakeX and Zen on the same wheels).
OFF_VARIANTS = [
    {"dropout_burst": 40.0},
    {"latency_compensation": "none"},
    {"dropout_burst": 1.0, "latency_compensation": "none"},
]


@pytest.mark.parametrize("off", OFF_VARIANTS, ids=lambda d: ",".join(d))
def test_sensing_off_is_byte_identical_to_no_sensing(tiny, off):
    noise = {"pos_std_m": 5e-4, "rot_std_rad": 5e-3}
    sim = SimConfig()
    base = install_dlon(*tiny, sim, _cfg(noise=noise), "composite", seed=3)
    run = install_dlon(*tiny, sim, _cfg(noise=noise, sensing=off), "composite", seed=3)
    assert _digest(run) == _digest(base)
    # and the run is a real one: the seed reaches the noise (another seed, other bytes)
    other = install_dlon(*tiny, sim, _cfg(noise=noise), "composite", seed=4)
    assert _digest(other) != _digest(base)


def test_the_settled_release_leaves_no_drift_to_the_cable(tiny):
    now = install_dlon(*tiny, SimConfig(), _cfg(), "composite")
    settled = install_dlon(*tiny, SimConfig(), _cfg(release="settled"), "composite")
    assert settled.finished and now.finished
    d_now, d_settled = now.release_drift().max(), settled.release_drift().max()
    assert d_settled < 0.2 * d_now and d_settled < 0.005, (d_now, d_settled)


@pytest.mark.parametrize("bad", [{"dropout_rate": 0.6}, {"dropout_burst": 0.5},
                                 {"latency_periods": -1}, {"latency_compensation": "magic"}])
def test_sensing_settings_are_bounded(bad):
    with pytest.raises(ValidationError):
        InstallConfig(sensing=bad)


def test_an_unknown_estimator_is_refused_with_the_registered_names():
    with pytest.raises(ValidationError, match="rigid_prior"):
        InstallConfig(estimator="kalman9")


def test_the_predicted_release_waits_while_a_free_terminal_would_drift_into_a_clearance():
    gate = ReleaseGate("predicted", settle_tol=2e-5, max_periods=100, dt=0.1, tau=4.0,
                       margin=0.001, window=5)
    free, valid = np.array([False, True]), np.ones(2, bool)

    def clearance(y):  # an obstacle edge at x = 0.1: c = x - 0.1 (inside when > 0)
        return y[:, 0] - 0.1

    def feed(v):  # terminal 1 at x = 0 moving at v m/s
        gate.start()
        for i in range(6):
            y = np.array([[0.0, 0.0, 0.0], [v * 0.1 * (i - 5), 0.0, 0.0]])
            gate.observe(y, valid)
        return gate.ready(y, free, clearance)

    assert not feed(0.03)  # 0.03 m/s x 4 s = 0.12 m: would cross x = 0.1
    assert feed(0.02)      # 0.08 m: stays 2 cm clear
    assert feed(-0.05)     # moving away
    assert ReleaseGate("immediate", 2e-5, 10).ready(np.zeros((2, 3)), free, clearance)
