"""Least-squares output dynamics B_ls over the last N_e samples (paper eq. LS,
docs/methods.md#least-squares).

    B_ls = argmin_B  sum_{j=1}^{N_e} || ydot_{k-j} - B u_{k-j} ||^2

The samples sit in a ring buffer of length N_e: :meth:`LeastSquaresModel.update` is O(1) and the
MPC calls it every step; the fit is redone lazily (once per change) from the buffer, never from
running sums, so no round-off accumulates over a long manipulation. With N_e = 30 and 3 inputs a
refit is one small SVD (tens of microseconds).

Few samples or rank-deficient u. With fewer than 3 samples, or inputs that span fewer than 3
directions (the dataset's u is constant per trajectory, so U has rank 1), the problem has many
minimisers. The default is the **minimum-norm** solution (``lam = 0``): B_ls = Ydot^T (U^T)^+,
computed by an SVD of U that drops singular values below ``rcond`` times the largest. Why:

- along the directions u was applied in, it reproduces the observed mean response exactly
  (B_ls u = mean ydot for a constant u): no shrinkage of the very direction the next input is
  most likely to take;
- in directions never excited it predicts zero, rather than an arbitrary extrapolation; the
  composite model supplies B_rb there;
- it needs no scale: u mixes m/s and rad/s, so a ridge weight would have mixed units.

``lam > 0`` gives ridge (Tikhonov) instead: B_ls = Ydot^T U (U^T U + N lam I)^{-1}, N the number
of samples (so ``lam`` is per sample, in units of u^2); it is well defined with any data and
shrinks every direction toward zero. With no samples at all both give B_ls = 0.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

from dlonid.models.base import OutputModel, known_mask, known_rows
from dlonid.models.lstsq import fit_B_ls
from dlonid.models.registry import ModelContext, ModelSpec, register

if TYPE_CHECKING:
    from dlonid.models.estimators import Estimator


class LeastSquaresModel(OutputModel):
    """ydot = B_ls u, B_ls refitted on the last N_e samples (a ring buffer).

    Parameters
    ----------
    n_terminals, held, mated : terminal roles.
    N_e : buffer length, samples (the paper uses F_c: one second).
    rcond : singular-value cut-off of the minimum-norm solution (relative to the largest).
    lam : ridge weight per sample; 0 (default) selects the minimum-norm solution.
    known_rows : impose what physics fixes (held block = identity, mated rows = 0) on the fitted
        B_ls instead of learning it. The free rows are unaffected either way.
    estimator : how B_ls is estimated from the buffer (:mod:`dlonid.models.estimators`; None:
        the paper's :func:`fit_B_ls` with ``rcond``, ``lam``).
    prior : y (3 n_t,) -> the estimator's prior mean (3 n_t, 3) at the newest sample's output
        (None: no prior).

    Attributes
    ----------
    n_samples_ : samples in the buffer (<= N_e).
    B_ls_ : (3 n_t, 3) the current estimate (refitted when read after an update).
    alpha_ : 0 (no rigid-body part).
    """

    alpha_ = 0.0

    def __init__(self, n_terminals: int, held: int, mated: Iterable[int] = (), N_e: int = 30,
                 rcond: float = 1e-3, lam: float = 0.0, known_rows: bool = True,
                 estimator: Estimator | None = None,
                 prior: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        if N_e < 1:
            raise ValueError(f"N_e must be >= 1, got {N_e}")
        if rcond < 0 or lam < 0:
            raise ValueError("rcond and lam must be >= 0")
        self._set_roles(n_terminals, held, mated)
        self.N_e = int(N_e)
        self.rcond = float(rcond)
        self.lam = float(lam)
        self.known_rows = bool(known_rows)
        self.estimator = estimator
        self.prior = prior
        self._clear()

    def _clear(self) -> None:
        d = 3 * self.n_terminals
        self._Ydot = np.zeros((self.N_e, d))
        self._U = np.zeros((self.N_e, 3))
        self._head = 0  # next slot to write
        self.n_samples_ = 0
        self._y_last: np.ndarray | None = None  # the newest sample's output (for the prior)
        self._B: np.ndarray | None = None

    def reset(self, held: int | None = None,
              mated: Iterable[int] | None = None) -> LeastSquaresModel:
        """Forget all samples (a new manipulation); optionally change the roles."""
        super().reset(held, mated)
        self._clear()
        return self

    def update(self, ydot: np.ndarray, u: np.ndarray, y: np.ndarray | None
               ) -> LeastSquaresModel:
        """Add one sample (ydot (3 n_t,), u (3,)), dropping the oldest beyond N_e. B_ls does
        not depend on y, so the output ``y`` the sample was taken at is unused (None is
        accepted)."""
        ydot, u = np.asarray(ydot, float), np.asarray(u, float)
        if ydot.shape != (3 * self.n_terminals,) or u.shape != (3,):
            raise ValueError(f"update needs ydot ({3 * self.n_terminals},) and u (3,), got "
                             f"{ydot.shape} and {u.shape}")
        self._Ydot[self._head] = ydot
        self._U[self._head] = u
        self._head = (self._head + 1) % self.N_e
        self.n_samples_ = min(self.n_samples_ + 1, self.N_e)
        if y is not None:
            self._y_last = np.asarray(y, float)
        self._B = None
        return self

    def fit(self, Ydot: np.ndarray, U: np.ndarray) -> LeastSquaresModel:
        """Forget the buffer and fill it with the last N_e rows of Ydot (N, 3 n_t), U (N, 3)."""
        self._clear()
        for yd, u in zip(np.asarray(Ydot, float)[-self.N_e:], np.asarray(U, float)[-self.N_e:],
                         strict=True):
            self.update(yd, u, None)
        return self

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """The buffered (Ydot, U), oldest first: (n_samples_, 3 n_t), (n_samples_, 3)."""
        n = self.n_samples_
        order = (np.arange(n) + (self._head - n)) % self.N_e
        return self._Ydot[order], self._U[order]

    @property
    def B_ls_(self) -> np.ndarray:
        if self._B is None:
            if self.estimator is None:
                B = fit_B_ls(*self.samples(), rcond=self.rcond, lam=self.lam)
            else:
                prior = (None if self.prior is None or self._y_last is None
                         else self.prior(self._y_last))
                B = self.estimator.fit(*self.samples(), prior)
            if self.known_rows:
                mask = known_mask(self.n_terminals, self.held, self.mated)
                B[mask] = known_rows(self.n_terminals, self.held, self.mated)[mask]
            self._B = B
        return self._B

    def B(self, y: np.ndarray) -> np.ndarray:
        """B_ls (it does not depend on y), broadcast to y's batch shape (..., 3 n_t, 3)."""
        y = self._check_y(y)
        return np.broadcast_to(self.B_ls_, (*y.shape[:-1], *self.B_ls_.shape)).copy()

    @property
    def n_params(self) -> int:
        return 9 * self.n_terminals

    def param_vector(self) -> np.ndarray:
        """B_ls_ column by column (CasADi's reshape order), (9 n_t,)."""
        return self.B_ls_.ravel(order="F")

    def B_casadi(self, y: Any, p: Any = None) -> Any:
        """B_ls as a CasADi expression: ``p`` is B_ls column by column (:meth:`param_vector`)."""
        import casadi as ca

        return ca.reshape(self._p(p), 3 * self.n_terminals, 3)


def _build(ctx: ModelContext) -> LeastSquaresModel:
    c = ctx.install
    from dlonid.models.estimators import make_estimator
    from dlonid.models.rigid import B_rb

    model = LeastSquaresModel(ctx.n_terminals, ctx.held, N_e=ctx.N_e, rcond=c.ls_rcond,
                              lam=c.ls_lam, known_rows=True, estimator=make_estimator(c))
    model.prior = lambda y: B_rb(y, model.held, model.mated, model.n_terminals)
    return model


register(ModelSpec(
    "least_squares", "Least squares", _build, needs=frozenset({"N_e", "install"}),
    table_label="Least squares B_ls", colour="tab:blue",
    description="B_ls fitted online on the last N_e samples (alpha = 0)"))
