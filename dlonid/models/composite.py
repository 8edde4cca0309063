"""The composite model B_hat = alpha B_rb(y) + (1 - alpha) B_ls (paper eq. composite,
docs/methods.md#composite).

At the start of a manipulation there is no data: alpha_0 = 1 and the model is the rigid body.
Every control step discounts alpha_{k+1} = gamma alpha_k and adds the measured sample to the
least-squares buffer, so the model hands over to the local estimate as data arrive
(Algorithm 1, lines 8-16). ``reset`` starts a new manipulation.

Two forms (``form``):

- ``"convex"`` (the paper's): B_hat = alpha B_rb(y) + (1 - alpha) B_ls, B_ls fitted to ydot.
- ``"residual"`` (ours, an option): B_hat = B_rb(y) + (1 - alpha) B_res, B_res fitted to the
  residual ydot - B_rb(y) u. It keeps the rigid-body motion at every alpha and learns only the
  DLON-specific part, which is what the paper's SINDy decomposition f_s = C f_rb + f_res
  suggests. It needs y with each sample (``update(ydot, u, y)``).

Two rules for alpha (``alpha_rule``):

- ``"decay"`` (the paper's): alpha_k = gamma^k.
- ``"guarded"`` (ours, convex form only): alpha_k = max(gamma^k, E_ls / (E_rb + E_ls)), with
  E_rb, E_ls exponentially weighted (factor gamma) one-step errors of the rigid body and of
  the least-squares part on the free terminals' rows, each measured on a sample *before* it
  enters the buffer. It never trusts the least squares more than the paper's rule does, and
  trusts it less while it predicts worse than the rigid body (too few or too noisy samples).

:func:`composite_B` is the formula, shared by the numpy model, the evaluation and CasADi.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from dlonid.models.base import OutputModel, known_mask
from dlonid.models.least_squares import LeastSquaresModel
from dlonid.models.registry import ModelContext, ModelSpec, register
from dlonid.models.rigid import B_rb, B_rb_casadi

if TYPE_CHECKING:
    from dlonid.models.estimators import Estimator

Form = Literal["convex", "residual"]
FORMS = ("convex", "residual")
AlphaRule = Literal["decay", "guarded"]
ALPHA_RULES = ("decay", "guarded")
_GUARD_MIN_SAMPLES = 4  # below this the least squares has no out-of-sample error yet


def composite_B(B_rb_y: Any, B_ls: Any, alpha: Any, form: Form = "convex") -> Any:
    """B_hat from its parts; numpy (broadcasting) or CasADi.

    Parameters
    ----------
    B_rb_y : (..., 3 n_t, 3) B_rb evaluated at y.
    B_ls : (..., 3 n_t, 3) least-squares estimate (of ydot, or of the residual for
        ``form="residual"``).
    alpha : weight of the rigid body in [0, 1], scalar or broadcastable (e.g. (W, 1, 1)).
    form : ``"convex"`` (paper) or ``"residual"``.
    """
    if form == "convex":
        return alpha * B_rb_y + (1 - alpha) * B_ls
    if form == "residual":
        return B_rb_y + (1 - alpha) * B_ls
    raise ValueError(f"form must be one of {FORMS}, got {form!r}")


class CompositeModel(OutputModel):
    """Adaptive composite model; ``alpha_`` starts at 1 and decays by ``gamma`` per update.

    Parameters
    ----------
    n_terminals, held, mated : terminal roles.
    gamma : discount per control step, in (0, 1] (1 keeps the rigid body forever).
    N_e, rcond, lam, known_rows : of the least-squares part (see :class:`LeastSquaresModel`).
    form : ``"convex"`` (the paper's) or ``"residual"``.
    alpha_rule : ``"decay"`` (the paper's) or ``"guarded"`` (convex form only; see above).
    estimator : how the least-squares part is estimated (:mod:`dlonid.models.estimators`;
        None: the paper's). Its prior mean is B_rb(y) for the convex form, 0 for the residual.

    Attributes
    ----------
    alpha_ : current weight of the rigid body.
    alpha_decay_ : gamma^k, the paper's alpha.
    err_rb_, err_ls_ : with ``"guarded"``: the weighted one-step errors, (m/s)^2 + (rad/s)^2.
    ls : the least-squares part (its ``B_ls_`` is the current estimate).
    """

    def __init__(self, n_terminals: int, held: int, mated: Iterable[int] = (),
                 gamma: float = 0.9, N_e: int = 30, rcond: float = 1e-3, lam: float = 0.0,
                 known_rows: bool = True, form: Form = "convex",
                 alpha_rule: AlphaRule = "decay", estimator: Estimator | None = None) -> None:
        if not 0 < gamma <= 1:
            raise ValueError(f"gamma must lie in (0, 1], got {gamma}")
        if form not in FORMS:
            raise ValueError(f"form must be one of {FORMS}, got {form!r}")
        if alpha_rule not in ALPHA_RULES or (alpha_rule == "guarded" and form != "convex"):
            raise ValueError(f"alpha_rule must be one of {ALPHA_RULES} ('guarded' with the "
                             f"convex form only), got {alpha_rule!r} with form {form!r}")
        self.alpha_rule = alpha_rule
        self._set_roles(n_terminals, held, mated)
        self.gamma = float(gamma)
        self.form = form
        # The residual form learns ydot - B_rb u, whose known rows are zero (not the identity).
        self.ls = LeastSquaresModel(n_terminals, held, self.mated, N_e=N_e, rcond=rcond,
                                    lam=lam, known_rows=known_rows and form == "convex",
                                    estimator=estimator, prior=self._prior)
        self._zero_known = known_rows and form == "residual"
        self._restart()

    def _prior(self, y: np.ndarray) -> np.ndarray:
        """Prior mean of the least-squares part: B_rb(y) (convex), 0 (residual)."""
        if self.form == "residual":
            return np.zeros((3 * self.n_terminals, 3))
        return B_rb(y, self.held, self.mated, self.n_terminals)

    def _restart(self) -> None:
        self.alpha_ = self.alpha_decay_ = 1.0
        self.err_rb_ = self.err_ls_ = 0.0

    @property
    def N_e(self) -> int:
        return self.ls.N_e

    def reset(self, held: int | None = None,
              mated: Iterable[int] | None = None) -> CompositeModel:
        """New manipulation: alpha = 1, empty least-squares buffer; optionally new roles."""
        super().reset(held, mated)
        self.ls.reset(self.held, self.mated)
        self._restart()
        return self

    def decay(self, n: int = 1) -> CompositeModel:
        """alpha <- gamma^n alpha without new data (the guarded floor is kept)."""
        self.alpha_decay_ *= self.gamma ** n
        self.alpha_ = self.alpha_decay_ if self.alpha_rule == "decay" else max(
            self.alpha_decay_, self._guard())
        return self

    def _guard(self) -> float:
        total = self.err_rb_ + self.err_ls_
        return 1.0 if total <= 0 else self.err_ls_ / total

    def update(self, ydot: np.ndarray, u: np.ndarray, y: np.ndarray | None
               ) -> CompositeModel:
        """One control step: add (ydot_k, u_k) to the buffer and discount alpha.

        ``y`` (3 n_t,), the output the sample was taken at, is required by the residual form
        and the guarded rule (the paper's form ignores it and accepts None).
        """
        if self.alpha_rule == "guarded":
            if y is None:
                raise ValueError("the guarded composite needs y with each sample")
            ydot_, u_ = np.asarray(ydot, float), np.asarray(u, float)
            free = ~known_mask(self.n_terminals, self.held, self.mated)
            e_rb = float(np.sum((ydot_ - B_rb(y, self.held, self.mated) @ u_)[free] ** 2))
            e_ls = (float(np.sum((ydot_ - self.B_ls_ @ u_)[free] ** 2))
                    if self.ls.n_samples_ >= _GUARD_MIN_SAMPLES else e_rb)
            g = self.gamma
            self.err_rb_ = g * self.err_rb_ + (1 - g) * e_rb
            self.err_ls_ = g * self.err_ls_ + (1 - g) * e_ls
        if self.form == "residual":
            if y is None:
                raise ValueError("the residual composite needs y with each sample")
            ydot = np.asarray(ydot, float) - B_rb(y, self.held, self.mated) @ np.asarray(u)
        self.ls.update(ydot, u, y)
        return self.decay()

    @property
    def B_ls_(self) -> np.ndarray:
        """The least-squares part (of ydot, or of the residual), (3 n_t, 3)."""
        B = self.ls.B_ls_
        if self._zero_known:
            B = B.copy()
            B[known_mask(self.n_terminals, self.held, self.mated)] = 0.0
        return B

    def B(self, y: np.ndarray) -> np.ndarray:
        """B_hat(y) = composite of B_rb(y) and B_ls with the current alpha: (..., 3 n_t, 3)."""
        y = self._check_y(y)
        return composite_B(B_rb(y, self.held, self.mated, self.n_terminals), self.B_ls_,
                           self.alpha_, self.form)

    @property
    def n_params(self) -> int:
        return 1 + 9 * self.n_terminals

    def param_vector(self) -> np.ndarray:
        """[alpha_, B_ls_ column by column], (1 + 9 n_t,): what changes from step to step."""
        return np.concatenate([[self.alpha_], self.B_ls_.ravel(order="F")])

    def B_casadi(self, y: Any, p: Any = None) -> Any:
        """B_hat(y) for a CasADi symbol y (3 n_t, 1) and parameters p = [alpha, B_ls column by
        column] (:meth:`param_vector`; None: the current values), so that a solver need not
        be rebuilt every step."""
        import casadi as ca

        p = self._p(p)
        B_ls = ca.reshape(p[1:], 3 * self.n_terminals, 3)
        return composite_B(B_rb_casadi(y, self.held, self.mated, self.n_terminals), B_ls,
                           p[0], self.form)


def _spec(name: str, label: str, colour: str, description: str, table_label: str = "",
          variants: tuple[tuple[str, str], ...] = (), **kw: Any) -> ModelSpec:
    """Register one composite variant; ``kw`` are its :class:`CompositeModel` options."""
    res = kw.get("form") == "residual"

    def build(ctx: ModelContext) -> CompositeModel:
        from dlonid.models.estimators import make_estimator

        c = ctx.install
        return CompositeModel(ctx.n_terminals, ctx.held, gamma=c.gamma_residual if res
                              else c.gamma, N_e=ctx.N_e, rcond=c.ls_rcond, lam=c.ls_lam,
                              known_rows=True, estimator=make_estimator(c), **kw)

    return register(ModelSpec(name, label, build, needs=frozenset({"N_e", "install"}),
                              colour=colour, description=description,
                              table_label=table_label, variants=variants))


# eval-composite reports the composite with the other alpha schedule as well (Table II)
_spec("composite", "Composite", "k", "the paper's alpha B_rb + (1 - alpha) B_ls, alpha = "
      "gamma^k", table_label="Composite B̂ (paper: α = γ^N_e fixed)",
      variants=(("composite_decay", "Composite, α decaying over the window"),
                ("composite_fixed", "Composite, α = γ^N_e fixed over the window")))
_spec("composite_residual", "Composite, residual form (ours)", "tab:green",
      "ours: B_rb + (1 - alpha) B_res, B_res fitted to ydot - B_rb u", form="residual")
_spec("composite_guarded", "Composite, guarded α (ours)", "tab:brown",
      "ours: the paper's form, alpha kept up while the least squares predicts worse than the "
      "rigid body", alpha_rule="guarded")
