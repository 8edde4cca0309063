"""The ``kalman`` estimator (ours): a Kalman filter on the terminal poses between the sensing
and everything that reads them (docs/methods.md#estimators, issue #12 item 2).

**State**: the terminal poses x = y (3 n_t,) at the time of the latest delivered capture.

**Process model**: the current output model, x_{k+1} = x_k + dt B(x_k) u_k (the model in use,
the adaptive model's current B; nothing held: x_{k+1} = x_k) plus a process noise
w ~ N(0, Q) that stands for what the model does not predict (a wrong B, the free terminals'
relaxation with nothing held). The covariance is propagated with F = I: the y-dependence of
B(y) u over one period (dt |dB/dy u|, a rotation of the lever arms by at most dt times the
full-scale turn rate, 1 % at 30 Hz) is left out of P; the mean uses the full step.

**Measurement**: the delivered poses z = x + v, v ~ N(0, R), on the terminals whose marker was
seen (a missing terminal: no row of H; every marker missing: predict only).

**Covariances** (from the install config):

- R = diag(pos_std^2, pos_std^2, rot_std^2) per terminal, ``install.noise`` (the noise the
  sensing model draws; on a real harness: the tracker's stated accuracy);
- Q = diag((f v dt)^2, (f v dt)^2, (f w dt)^2) per terminal, v, w the held terminal's
  full-scale speed and turn rate (``mpc.u_high``/``u_low``) and f = ``install.kalman_q_frac``:
  the model may be wrong by f of a full-scale displacement per period.
- P_0 = R (the first measurement, all markers seen).

**Latency**: the filter runs at capture time. Each period it predicts over the input that was
applied between the previous delivered capture and this one (the tracker's input buffer) and
updates with the delivered capture; the controller's current pose is the filtered capture
predicted forward over the inputs applied since (``latency_compensation = "model"``) or the
filtered capture itself (``"none"``).

**What it feeds** (``install.kalman_feeds``): by default (``samples``) the adaptive least
squares only: the model's online sample is ydot = (x_k - x_{k-1}) / dt of two filtered
captures, fitted by the paper's least squares (``raw``), because the least squares is where the
noise hurts (a raw difference has noise sqrt(2) sigma / dt, 21 mm/s at 0.5 mm and 30 Hz against
full-scale inputs of 50 mm/s), while the controller's state (the MPC, SELECT, the stall and
settle tests) reads the measurements as with ``raw``. ``both`` also gives the filtered poses to
the controller and ``state`` to the controller only: measured on the paper study
(docs/notes/2026-12-24-kalman.md), a filtered state lags the free terminals whenever the model
mispredicts them (the steady error of a constant misprediction e per period is (1 - K) e / K,
several periods' worth at K of about 0.3), and that lag cost more clearance than the 0.5 mm of
noise it removes. A sample whose captures missed a terminal is skipped as with ``raw`` (the
filtered pose of a missing terminal is a prediction; the model does not learn from it). For a
slowly varying input the filtered differences are unbiased after about 1 / K periods (the
filter's error settles to a constant); faster input changes are smoothed towards the model's
own prediction.

**Without noise** (R = 0) the optimal gain is the identity and the filtered pose is the
measurement: no filter is built and the runs are the ``raw`` runs, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from dlonid.models.estimators import EstimatorSpec, full_scale_input, raw_estimator, register

if TYPE_CHECKING:
    from dlonid.config import InstallConfig


class PoseKalman:
    """A Kalman filter on the stacked terminal poses (module docstring).

    Parameters
    ----------
    r : (d,) measurement noise variances, m^2 / rad^2 (d = 3 n_t, pose order x, y, theta).
    q : (d,) process noise variances per control period, m^2 / rad^2; > 0.
    feeds : ``both``, ``state`` or ``samples``: what the pose tracker gives the filtered poses
        to (:class:`~dlonid.control.sensing.StateFilter`).

    Attributes
    ----------
    x_ : (d,) the state estimate.
    P_ : (d, d) its covariance.
    K_ : (d, m) the gain of the last update (m the measured components), for inspection.
    """

    def __init__(self, r: np.ndarray, q: np.ndarray, feeds: str = "samples") -> None:
        if feeds not in ("both", "state", "samples"):
            raise ValueError(f"feeds must be both, state or samples, got {feeds!r}")
        self.feeds = feeds
        self.r, self.q = np.asarray(r, float), np.asarray(q, float)
        if self.r.shape != self.q.shape or self.r.ndim != 1:
            raise ValueError(f"r and q must be (d,), got {self.r.shape}, {self.q.shape}")
        if np.any(self.r < 0) or np.any(self.q <= 0):
            raise ValueError("the filter needs r >= 0 and q > 0")
        d = len(self.r)
        self.x_, self.P_ = np.zeros(d), np.diag(self.r)
        self.K_ = np.zeros((d, 0))

    def start(self, z: np.ndarray) -> None:
        """Initialise on a complete measurement z (d,): x = z, P = R."""
        self.x_, self.P_ = np.asarray(z, float).copy(), np.diag(self.r)

    def predict(self, step: Callable[[np.ndarray], np.ndarray]) -> None:
        """x <- step(x) (the process model's mean), P <- P + Q (F = I)."""
        self.x_ = np.asarray(step(self.x_), float)
        self.P_ = self.P_ + np.diag(self.q)

    def update(self, z: np.ndarray, seen: np.ndarray) -> None:
        """Correct with the components ``seen`` (d,) bool of z (d,); none seen: no change.
        Joseph form, so P stays symmetric positive semi-definite."""
        idx = np.flatnonzero(seen)
        if idx.size == 0:
            self.K_ = np.zeros((len(self.x_), 0))
            return
        PHt = self.P_[:, idx]  # P H^T
        S = self.P_[np.ix_(idx, idx)] + np.diag(self.r[idx])
        # here, not at the top: this module is registered (imported) by every dlonid command,
        # and scipy.linalg costs ~0.2 s CPU at each start-up
        from scipy.linalg import cho_factor, cho_solve

        K = cho_solve(cho_factor(S), PHt.T).T  # P H^T S^-1 (S symmetric)
        self.x_ = self.x_ + K @ (np.asarray(z, float)[idx] - self.x_[idx])
        IKH = np.eye(len(self.x_))
        IKH[:, idx] -= K
        self.P_ = IKH @ self.P_ @ IKH.T + (K * self.r[idx]) @ K.T
        self.K_ = K


def covariances(c: InstallConfig, n_terminals: int) -> tuple[np.ndarray, np.ndarray]:
    """(r, q), each (3 n_t,), of the filter for install section ``c`` (module docstring)."""
    dt = 1.0 / c.control_rate_hz
    u = full_scale_input(c)
    v = max(u[:2])
    f = c.kalman_q_frac
    r = np.tile([c.noise.pos_std_m ** 2, c.noise.pos_std_m ** 2, c.noise.rot_std_rad ** 2],
                n_terminals)
    q = np.tile(np.square([f * v * dt, f * v * dt, f * u[2] * dt]), n_terminals)
    return r, q


def state_filter(c: InstallConfig, n_terminals: int) -> PoseKalman | None:
    """The filter of a run, None without noise (then the measurement is the estimate)."""
    if c.noise.pos_std_m == 0 and c.noise.rot_std_rad == 0:
        return None
    return PoseKalman(*covariances(c, n_terminals), feeds=c.kalman_feeds)


# the paper's least squares, on the differences of filtered captures (the tracker's samples)
register(EstimatorSpec("kalman", raw_estimator, "Kalman filter on the terminal poses "
                       "(process model: the current output model); the paper's least squares "
                       "on the filtered differences (install.kalman_feeds: also the state)",
                       state_filter=state_filter))

__all__ = ["PoseKalman", "covariances", "state_filter"]
