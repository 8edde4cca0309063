"""Sparse regression for SINDy: the paper's objective as a pysindy optimizer, STLSQ, and the
compressed least-squares problem that makes an Optuna trial cost milliseconds.

The paper (eq. ``sindy``) solves

    min_Ξ  Σ_k ‖ẏ_k − Θ(y_k, u_k) Ξ‖²  +  lam ‖Ξ‖₁   s.t.  |Ξ_ij| ≥ T for every non-zero Ξ_ij.

No pysindy 2.1 optimizer is "L1 + hard threshold" (docs/methods.md#sindy-optimizers), so
:class:`STLasso` does it
literally: a Lasso on the current support, then every |ξ| < T is dropped, until the support no
longer changes. Units of lam:

* ``stlasso``: lam weighs ‖Ξ‖₁ against the *sum* over the training samples of squared ẏ
  residuals, exactly as in the paper's equation (a per-sample Lasso weight such as sklearn's
  ``alpha`` is lam / (2 N_train)); so lam grows with the amount of data for the same effect.
* ``stlsq``: lam is pysindy's ``STLSQ(alpha=lam)``, a ridge weight on ‖Ξ‖₂² against the same
  sum of squares (sklearn's ``ridge_regression``).

T is in both cases the smallest kept |Ξ_ij|, in the raw (un-normalised) units of ẏ per unit of
feature.

Both optimizers depend on the data only through ΘᵀΘ, ΘᵀẎ and ẎᵀẎ: the "cached Gram matrix" of
docs/methods.md#sindy-optimizers, kept here as the R factor of a QR decomposition of [Θ Ẏ] (RᵀR =
[Θ Ẏ]ᵀ[Θ Ẏ], without
squaring the condition number as forming ΘᵀΘ would; cond(Θ) ≈ 1e10 on the paper's library).
Both fit on that (p + m) × p problem (:class:`CompressedFit`), inside pysindy's ``SINDy.fit``
as in an Optuna trial on the cached :class:`CompressedProblem`: the same arithmetic, so the
same coefficients bit for bit (tested), and a trial costs milliseconds instead of seconds.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from pysindy.optimizers import STLSQ, BaseOptimizer

OPTIMIZERS = ("stlasso", "stlsq")


def compress(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The least-squares problem (x (N, p), y (N, m)) reduced to (p + m) rows with the same
    sufficient statistics: with R the triangular factor of QR([x y]), ``[R₁₁; 0]`` and
    ``[R₁₂; R₂₂]`` have the same xᵀx, xᵀy and yᵀy (so ‖y − xΞ‖² is unchanged for every Ξ).
    A problem that already has at most p + m rows is returned as it is."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n, p = x.shape
    m = y.shape[1]
    if n <= p + m:
        return x, y
    # cast: numpy's stub gives qr a QRResult for every mode, but mode="r" returns R alone
    R = cast(np.ndarray, np.linalg.qr(np.hstack([x, y]), mode="r"))
    return (np.ascontiguousarray(np.vstack([R[:p, :p], np.zeros((m, p))])),
            np.ascontiguousarray(R[:, p:]))


def _objective(A: np.ndarray, y: np.ndarray, lam: float, x: np.ndarray) -> float:
    return float(np.sum((y - A @ x) ** 2) + lam * np.sum(np.abs(x)))


def _signed_solve(A: np.ndarray, y: np.ndarray, lam: float, theta: np.ndarray) -> np.ndarray:
    """argmin_x ‖y − Ax‖² + lam θᵀx: AᵀA x = Aᵀy − (lam/2) θ, through a QR of A (no squared
    condition number); the minimum-norm solution when A is (numerically) rank deficient."""
    Q, R = np.linalg.qr(A)
    d = np.abs(np.diag(R))
    if d.size and d.min() > 1e-12 * d.max():
        z = np.linalg.solve(R.T, 0.5 * lam * theta)
        return np.linalg.solve(R, Q.T @ y - z)
    return np.linalg.lstsq(A.T @ A, A.T @ y - 0.5 * lam * theta, rcond=1e-13)[0]


def lasso(x: np.ndarray, y: np.ndarray, lam: float, start: np.ndarray | None = None,
          max_steps: int = 2000, rtol: float = 1e-9) -> tuple[np.ndarray, bool]:
    """min_w ‖y − xw‖² + lam‖w‖₁, exactly, by feature-sign search (Lee et al., NIPS 2007).

    An active-set method: on the active set with signs θ the optimality conditions are
    linear (solved through a QR, see :func:`_signed_solve`); a discrete line search over the
    points where a coefficient changes sign keeps the objective decreasing; the coordinate
    that violates |∂/∂w_j ‖y − xw‖²| ≤ lam the most enters. It ends at an exact minimiser
    after finitely many steps, however collinear the library (coordinate descent needs
    thousands of sweeps there and still misses the support). Here p ≤ a few hundred, so each
    step costs one small QR.

    Parameters
    ----------
    x, y : (n, p) and (n,) the problem (compressed or not; only sums of squares matter).
    lam : L1 weight against the sum of squared residuals (the paper's λ), > 0.
    start : warm start (default zero).
    max_steps : cap on feature-sign steps (a guard; not reached in practice).
    rtol : relative slack of the optimality test on the inactive coordinates.

    Returns
    -------
    (w, exact): ``exact`` False only if ``max_steps`` ran out (w is then the best iterate).
    """
    n, p = x.shape
    w = np.zeros(p) if start is None else np.array(start, dtype=float)
    theta_ = np.sign(w)
    # The first thing to do from a warm start is a feature-sign step on its support.
    kkt_on_active = not w.any()
    slack = lam * rtol + 1e-14 * float(np.abs(x.T @ y).max(initial=0.0))
    for _ in range(max_steps):
        if kkt_on_active:
            g = -2.0 * (x.T @ (y - x @ w))
            viol = np.where(w == 0, np.abs(g) - lam, -np.inf)
            j = int(np.argmax(viol))
            if viol[j] <= slack:
                return w, True
            theta_[j] = -np.sign(g[j])
        S = np.flatnonzero(theta_)
        xs, ws = x[:, S], w[S]
        new = _signed_solve(xs, y, lam, theta_[S])
        d = new - ws
        # Candidate step lengths: the full step and every sign change of a current non-zero.
        with np.errstate(divide="ignore", invalid="ignore"):
            cross = np.where((ws != 0) & (d != 0), -ws / d, np.inf)
        taus = np.concatenate([[1.0], cross[(cross > 0) & (cross < 1)]])
        cand = ws[None, :] + taus[:, None] * d[None, :]
        hit = (cross[None, :] == taus[:, None])
        cand[hit] = 0.0  # the coordinate that crosses zero there is exactly zero
        r0, xd = y - xs @ ws, xs @ d
        obj = (r0 @ r0 - 2 * taus * (r0 @ xd) + taus ** 2 * (xd @ xd)
               + lam * np.abs(cand).sum(axis=1))
        k = int(np.argmin(obj))
        if obj[k] >= _objective(xs, y, lam, ws) and not kkt_on_active:
            # No descent from a point already solved on its active set: numerical floor.
            kkt_on_active = True
            continue
        w = np.zeros(p)
        w[S] = cand[k]
        theta_ = np.sign(w)
        kkt_on_active = k == 0 and not hit[0].any()
    return w, False


class CompressedFit(BaseOptimizer):
    """Mixin for a pysindy optimizer: fit on the compressed problem (:func:`compress`).

    Every step of the optimizers here (initial least-squares guess, ridge or Lasso solves,
    thresholding, unbiasing) depends on the data only through sums of squares, which the
    compression keeps; so the coefficients are those of the full problem, and a fit on an
    already-compressed problem (an Optuna trial) runs the very same arithmetic as pysindy's
    fit on all the rows: identical bits.
    """

    def fit(self, x_: np.ndarray, y: np.ndarray, sample_weight: Any = None, **reduce_kws: Any):
        if sample_weight is not None:
            raise ValueError("sample weights are not supported by the compressed fit")
        x_ = np.asarray(x_, dtype=float)
        y = np.asarray(y, dtype=float)
        xs, ys = compress(x_, y.reshape(x_.shape[0], -1))
        return super().fit(xs, ys, **reduce_kws)


class STLasso(CompressedFit, BaseOptimizer):
    """Sequentially thresholded Lasso: least squares + lam·‖Ξ‖₁ with minimum magnitude T.

    Each round solves, per target, the Lasso restricted to the current support exactly
    (:func:`lasso`), then drops every |ξ| < T; it stops when the support no longer changes, so
    the result is the Lasso minimiser on its own support with every coefficient ≥ T in
    magnitude: the paper's constrained objective. It fits on the compressed problem
    (:class:`CompressedFit`).

    Parameters
    ----------
    lam : float
        L1 weight against the sum of squared residuals over the samples (paper's λ), > 0.
    threshold : float
        Minimum magnitude T of a kept coefficient (raw feature units).
    max_iter : int
        Maximum Lasso-then-threshold rounds.
    max_steps : int
        Cap on feature-sign steps per Lasso solve (a guard).
    unbias : bool
        Refit the final support by plain least squares (pysindy's option). False by default:
        the minimiser of the paper's objective on a support is the Lasso solution itself.

    Attributes
    ----------
    coef_ : (n_targets, n_features) Ξᵀ.
    n_inexact_ : Lasso solves that hit ``max_steps`` (0 in every run measured here).
    n_rounds_ : Lasso-then-threshold rounds done.
    """

    def __init__(self, lam: float = 1.0, threshold: float = 0.1, max_iter: int = 20,
                 max_steps: int = 2000, unbias: bool = False, normalize_columns: bool = False,
                 copy_X: bool = True, initial_guess: np.ndarray | None = None):
        super().__init__(max_iter=max_iter, normalize_columns=normalize_columns, copy_X=copy_X,
                         initial_guess=initial_guess, unbias=unbias)
        self.lam = lam
        self.threshold = threshold
        self.max_steps = max_steps

    def _reduce(self, x: np.ndarray, y: np.ndarray) -> None:
        if self.lam <= 0 or self.threshold < 0:
            raise ValueError("lam must be positive and threshold non-negative")
        n_targets, n_features = y.shape[1], x.shape[1]
        ind = np.ones((n_targets, n_features), dtype=bool)
        # The first round starts from zero, not from BaseOptimizer's least-squares guess (on a
        # collinear library that guess is huge); later rounds from the previous round.
        coef = np.zeros((n_targets, n_features))
        self.n_inexact_ = 0
        self.n_rounds_ = 0
        for _ in range(self.max_iter):
            new = np.zeros_like(coef)
            for i in range(n_targets):
                if ind[i].any():
                    w, exact = lasso(x[:, ind[i]], y[:, i], self.lam, coef[i, ind[i]],
                                     self.max_steps)
                    new[i, ind[i]] = w
                    self.n_inexact_ += not exact
            new[np.abs(new) < self.threshold] = 0.0
            new_ind = new != 0
            self.history_.append(new)
            self.n_rounds_ += 1
            changed = not np.array_equal(new_ind, ind)
            coef, ind = new, new_ind
            if not changed:
                break
        self.coef_ = coef
        self.ind_ = ind


class CompressedSTLSQ(CompressedFit, STLSQ):
    """pysindy's STLSQ (ridge + threshold), fitted on the compressed problem: the same
    coefficients as ``STLSQ`` on all the rows, up to the rounding of its ridge systems."""


def make_optimizer(kind: str, lam: float, threshold: float, *, max_iter: int = 20,
                   unbias: bool = False, lasso_max_steps: int = 2000) -> BaseOptimizer:
    """A fresh optimizer: ``stlasso`` (the paper's objective) or ``stlsq`` (pysindy's STLSQ).

    ``lam`` and ``threshold`` are λ and T in the units stated in this module's docstring.
    """
    if kind == "stlasso":
        return STLasso(lam=lam, threshold=threshold, max_iter=max_iter, unbias=unbias,
                       max_steps=lasso_max_steps)
    if kind == "stlsq":
        return CompressedSTLSQ(threshold=threshold, alpha=lam, max_iter=max_iter,
                               unbias=unbias)
    raise ValueError(f"unknown optimizer {kind!r}; choose one of {', '.join(OPTIMIZERS)}")


@dataclass(frozen=True)
class CompressedProblem:
    """The least-squares problem ẏ ≈ ΘΞ reduced to its sufficient statistics.

    With R the upper-triangular factor of the QR decomposition of [Θ Ẏ] (N × (p + m)),
    ``x = [R₁₁; 0]`` ((p + m) × p) and ``y = [R₁₂; R₂₂]`` ((p + m) × m) satisfy xᵀx = ΘᵀΘ,
    xᵀy = ΘᵀẎ and yᵀy = ẎᵀẎ, so ‖y − xΞ‖² = ‖Ẏ − ΘΞ‖² for every Ξ: any optimizer whose
    objective is built from squared residuals gives the same coefficients on it.

    Attributes
    ----------
    x : ((p + m), p) compressed library.
    y : ((p + m), m) compressed targets.
    n_samples : N, the number of original rows (for the record; λ needs no rescaling).
    """

    x: np.ndarray
    y: np.ndarray
    n_samples: int

    @classmethod
    def from_arrays(cls, Theta: np.ndarray, ydot: np.ndarray) -> CompressedProblem:
        """Compress Θ (N, p) and Ẏ (N, m) with one QR decomposition (O(N (p + m)²))."""
        x, y = compress(Theta, ydot)
        n, p = np.shape(Theta)
        m = np.shape(ydot)[1]
        if x.shape[0] < p + m:
            # Fewer rows than columns: nothing to compress; zero rows keep the documented
            # shape and change no sum of squares.
            x = np.vstack([x, np.zeros((p + m - x.shape[0], p))])
            y = np.vstack([y, np.zeros((p + m - y.shape[0], m))])
        return cls(x=np.ascontiguousarray(x), y=np.ascontiguousarray(y), n_samples=n)

    def fit(self, optimizer: BaseOptimizer) -> np.ndarray:
        """Fit ``optimizer`` on the compressed problem and return Ξ, shape (p, m).

        λ needs no rescaling: both optimizers penalise against the *sum* of squared residuals,
        which the compression preserves, whatever the number of rows.
        """
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "eliminated all coefficients"
            optimizer.fit(self.x, self.y)
        return np.asarray(optimizer.coef_, dtype=float).T.copy()
