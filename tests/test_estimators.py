"""The integral-prior estimator (dlonid/models/estimators.py): it is the paper's raw
differencing without noise, recovers a known B from noisy synthetic samples far better than
raw differencing, and a dropped sample (absent from the buffer) does not bias it."""

from __future__ import annotations

import numpy as np
import pytest

from dlonid.config import InstallConfig
from dlonid.errors import ConfigError
from dlonid.models.estimators import IntegralPrior, RawDifferences, make_estimator

from .test_sensing import _synthetic


def _ip(noise: float) -> IntegralPrior:
    return IntegralPrior(noise, 10 * noise, 1 / 30, (0.05, 0.05, 0.3))


def test_integral_prior_equals_raw_differences_without_noise():
    Ydot, U, prior, _ = _synthetic(0.0, 3)
    np.testing.assert_array_equal(_ip(0.0).fit(Ydot, U, prior),
                                  RawDifferences().fit(Ydot, U, prior))
    est = make_estimator(InstallConfig(estimator="integral_prior"))
    assert isinstance(est, IntegralPrior)


def test_integral_prior_recovers_B_better_than_raw_differences_from_noisy_samples():
    raw_err, int_err, gap_err = [], [], []
    free = slice(3, 6)  # the free terminal's rows (the held block is known)
    for seed in range(20):
        Ydot, U, prior, B = _synthetic(5e-4, seed)
        raw_err.append(np.linalg.norm((RawDifferences().fit(Ydot, U, prior) - B)[free]))
        int_err.append(np.linalg.norm((_ip(5e-4).fit(Ydot, U, prior) - B)[free]))
        keep = np.ones(len(U), bool)
        keep[10:13] = False  # a dropout burst: those differences never enter the buffer
        gap_err.append(np.linalg.norm((_ip(5e-4).fit(Ydot[keep], U[keep], prior) - B)[free]))
    # stated tolerance: at most a quarter of the raw error on average, better on every seed
    assert np.mean(int_err) < 0.25 * np.mean(raw_err)
    assert np.all(np.less(int_err, raw_err))
    assert np.mean(gap_err) < 0.25 * np.mean(raw_err) and np.all(np.isfinite(gap_err))


def test_estimators_and_sensing_stages_are_registry_parts():
    from dlonid.control import sensing
    from dlonid.models import estimators

    assert estimators.names()[:3] == ("raw", "rigid_prior", "integral_prior")
    assert list(sensing.stages()) == ["dropout", "latency"]  # the order the stages act in
    with pytest.raises(ValueError, match="already registered"):
        estimators.register(estimators.EstimatorSpec("raw", lambda c: None))
    with pytest.raises(ConfigError, match="registered: raw, rigid_prior"):
        estimators.get("nope")
    assert isinstance(make_estimator(InstallConfig(estimator="integral_prior")), IntegralPrior)
