"""The estimation slot between the measured samples and an adaptive model's least squares
(docs/methods.md#estimators): how B is estimated from the buffered (ydot, u) samples.

- ``raw`` (the paper's): the minimum-norm least squares on raw finite differences
  (:func:`~dlonid.models.least_squares.fit_B_ls`).
- ``rigid_prior`` (ours): the posterior mean of a Bayesian linear regression whose prior mean
  is the rigid body B_rb (a principled replacement for leaning on B_rb through the gamma^k
  schedule alone). Row i of B (one output component) has

      b_i = argmin  sum_n (ydot_ni - u_n . b)^2 / s_i^2  +  || D (b - b_rb,i) ||^2 / tau_i^2

  where s_i^2 = 2 sigma_i^2 / dt^2 is the variance of a finite difference of poses measured
  with noise std sigma_i (install.noise), tau_i the prior std of the response to a full-scale
  input (``prior_frac`` times the held terminal's full-scale speed, m/s or rad/s) and D =
  diag(u_scale) expresses B in full-scale input units, so one tau fits columns in m/s and
  rad/s. The solution is (U^T U + k_i D^2) b_i = U^T ydot_i + k_i D^2 b_rb,i, k_i = s_i^2 /
  tau_i^2: where u excited a direction well the data win; where it did not (few samples, a
  constant u) the estimate stays at B_rb instead of the minimum-norm zero, and the weight of
  the prior grows with the noise. Without noise k_i = 0 and it *is* ``raw``.

- ``integral_prior`` (ours): the same posterior mean, fitted to *integrated* samples (the
  integral method of parameter estimation). The buffered differences are summed,
  z_n = dt sum_{j<=n} ydot_j (a pose displacement: consecutive differences telescope, so the
  pose noise enters z_n once, not as a difference) and w_n = dt sum_{j<=n} u_j, and
  z_n - mean(z) = B (w_n - mean(w)) is fitted (centring removes the unknown first pose's
  noise); the noise on z is sigma, not sqrt(2) sigma / dt, so k_i = sigma_i^2 / tau_i^2 with
  tau_i in displacement per full-scale input-second. A dropped sample is absent from both
  sums, so the relation still holds. Without noise it is ``raw`` (the noiseless runs equal
  the paper's).

Total least squares (errors in variables) was considered and left out: it assumes noise in u
as well, but u is the commanded input, known exactly; the noise is in ydot only.

An estimator is built once per model from the install section (:func:`make_estimator`). The
estimators are parts of a :class:`~dlonid.registry.Registry` like the models and the MPC
backends: adding one is a module that calls :func:`register` with an :class:`EstimatorSpec`
once, at import, and its path in :data:`ESTIMATOR_MODULES`; ``install.estimator``, the
robustness sweep's ``estimators`` and the CLI's ``--estimator`` help are validated against /
listed from :func:`names`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dlonid.models.lstsq import fit_B_ls
from dlonid.registry import Registry

if TYPE_CHECKING:
    from dlonid.config import InstallConfig
    from dlonid.control.sensing import StateFilter


class Estimator(ABC):
    """Estimates B (3 n_t, 3) from buffered samples and a prior mean."""

    @abstractmethod
    def fit(self, Ydot: np.ndarray, U: np.ndarray, prior: np.ndarray | None) -> np.ndarray:
        """Ydot (N, 3 n_t), U (N, 3), prior (3 n_t, 3) or None -> B (3 n_t, 3)."""


@dataclass(frozen=True)
class RawDifferences(Estimator):
    """The paper's least squares on the raw finite differences (the prior is not used)."""

    rcond: float = 1e-3
    lam: float = 0.0

    def fit(self, Ydot: np.ndarray, U: np.ndarray, prior: np.ndarray | None) -> np.ndarray:
        return fit_B_ls(Ydot, U, rcond=self.rcond, lam=self.lam)


@dataclass(frozen=True)
class RigidPrior(Estimator):
    """Posterior mean with prior mean ``prior`` (B_rb); see the module docstring.

    Parameters
    ----------
    pos_std, rot_std : measurement noise std of positions (m) and angles (rad).
    dt : control period, s.
    u_scale : (3,) full-scale input [m/s, m/s, rad/s].
    prior_frac : prior std of a response to a full-scale input, as a fraction of the held
        terminal's full-scale speed.
    rcond : the minimum-norm cut-off used when there is no noise (then it is ``raw``).
    """

    pos_std: float
    rot_std: float
    dt: float
    u_scale: tuple[float, float, float]
    prior_frac: float = 1.0
    rcond: float = 1e-3

    def fit(self, Ydot: np.ndarray, U: np.ndarray, prior: np.ndarray | None) -> np.ndarray:
        Ydot, U = np.asarray(Ydot, float), np.asarray(U, float)
        d = Ydot.shape[1]
        if prior is None or (self.pos_std == 0 and self.rot_std == 0):
            return fit_B_ls(Ydot, U, rcond=self.rcond)
        D2 = np.diag(np.square(self.u_scale))
        lin, rot = max(self.u_scale[:2]), self.u_scale[2]
        B = np.empty((d, 3))
        G, R = U.T @ U, U.T @ Ydot  # (3, 3), (3, d)
        for comp, sigma, tau in ((0, self.pos_std, lin), (1, self.pos_std, lin),
                                 (2, self.rot_std, rot)):
            rows = np.arange(comp, d, 3)
            k = 2 * sigma ** 2 / self.dt ** 2 / (self.prior_frac * tau) ** 2
            if k == 0:
                B[rows] = fit_B_ls(Ydot[:, rows], U, rcond=self.rcond)
                continue
            B[rows] = np.linalg.solve(G + k * D2, R[:, rows] + k * D2 @ prior[rows].T).T
        return B


@dataclass(frozen=True)
class IntegralPrior(RigidPrior):
    """:class:`RigidPrior`'s posterior mean on the integrated samples (module docstring)."""

    def fit(self, Ydot: np.ndarray, U: np.ndarray, prior: np.ndarray | None) -> np.ndarray:
        Ydot, U = np.asarray(Ydot, float), np.asarray(U, float)
        if prior is None or (self.pos_std == 0 and self.rot_std == 0) or len(U) < 2:
            return fit_B_ls(Ydot, U, rcond=self.rcond)
        Z, W = np.cumsum(Ydot, axis=0) * self.dt, np.cumsum(U, axis=0) * self.dt
        Z, W = Z - Z.mean(axis=0), W - W.mean(axis=0)
        d = Ydot.shape[1]
        D2 = np.diag(np.square(self.u_scale))
        lin, rot = max(self.u_scale[:2]), self.u_scale[2]
        G, R = W.T @ W, W.T @ Z
        B = np.empty((d, 3))
        for comp, sigma, tau in ((0, self.pos_std, lin), (1, self.pos_std, lin),
                                 (2, self.rot_std, rot)):
            rows = np.arange(comp, d, 3)
            k = sigma ** 2 / (self.prior_frac * tau) ** 2
            B[rows] = np.linalg.solve(G + k * D2 + 1e-12 * np.eye(3),
                                      R[:, rows] + k * D2 @ prior[rows].T).T
        return B


#: The modules that register the shipped estimators, in listing order.
ESTIMATOR_MODULES: tuple[str, ...] = ("dlonid.models.estimators", "dlonid.models.kalman")


@dataclass(frozen=True)
class EstimatorSpec:
    """One registered estimator.

    Attributes
    ----------
    name : the ``install.estimator`` value.
    build : ``build(install)`` -> the :class:`Estimator` of B the adaptive models fit with.
    description : one line for listings.
    state_filter : ``state_filter(install, n_terminals)`` -> a filter of the measured poses
        the pose tracker runs (:class:`~dlonid.control.sensing.StateFilter`; None from it: no
        filter for this run), or None: the estimator fits B only (the paper's measured poses
        are the controller's state).
    """

    name: str
    build: Callable[[InstallConfig], Estimator]
    description: str = ""
    state_filter: Callable[[InstallConfig, int], StateFilter | None] | None = None


_REGISTRY: Registry[EstimatorSpec] = Registry("estimator", ESTIMATOR_MODULES)
#: Add an EstimatorSpec (its module calls this once, at import); ValueError for a taken name.
register = _REGISTRY.register


def names() -> tuple[str, ...]:
    """The registered estimator names, in :data:`ESTIMATOR_MODULES` order."""
    return tuple(_REGISTRY.loaded())


def get(name: str) -> EstimatorSpec:
    """The spec of estimator ``name``; an unknown name is a ConfigError listing the others."""
    return _REGISTRY.get(name)


def raw_estimator(c: InstallConfig) -> Estimator:
    """The paper's least squares on finite differences, with the install section's settings."""
    return RawDifferences(c.ls_rcond, c.ls_lam)


def full_scale_input(c: InstallConfig) -> tuple[float, float, float]:
    """The held terminal's full-scale input [m/s, m/s, rad/s]: the larger bound of each of
    ``mpc.u_low`` / ``mpc.u_high`` in magnitude."""
    u = [max(abs(lo), abs(hi)) for lo, hi in zip(c.mpc.u_low, c.mpc.u_high, strict=True)]
    return (u[0], u[1], u[2])


def _rigid_prior(c: InstallConfig) -> Estimator:
    return _prior_estimator(c, RigidPrior)


def _prior_estimator(c: InstallConfig, cls: type[RigidPrior]) -> Estimator:
    return cls(c.noise.pos_std_m, c.noise.rot_std_rad, 1.0 / c.control_rate_hz,
               full_scale_input(c), c.estimator_prior_frac, c.ls_rcond)


def _integral_prior(c: InstallConfig) -> Estimator:
    return _prior_estimator(c, IntegralPrior)


register(EstimatorSpec("raw", raw_estimator, "the paper's least squares on raw finite differences"))
register(EstimatorSpec("rigid_prior", _rigid_prior, "posterior mean with B_rb as prior mean, "
                       "weighted by install.noise"))
register(EstimatorSpec("integral_prior", _integral_prior, "rigid_prior on the integrated "
                       "samples (pose displacements)"))


def make_estimator(c: InstallConfig) -> Estimator:
    """The estimator ``c.estimator`` names, built from the install section."""
    return get(c.estimator).build(c)


def make_state_filter(c: InstallConfig, n_terminals: int) -> StateFilter | None:
    """The pose filter of estimator ``c.estimator`` for a run (None: it has none)."""
    build = get(c.estimator).state_filter
    return None if build is None else build(c, n_terminals)
