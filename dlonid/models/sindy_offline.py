"""The offline SINDy model as a closed-loop output model: B(y) = the input Jacobian of the
f_s that ``dlonid fit-sindy`` identified (docs/methods.md#sindy-closed-loop).

f_s(y, u) = Θ(y, u) Ξ is a polynomial in z = [y, u] (``dlonid/sindy/library.py``); with the
paper's degree 2 it has u_i u_j and y_j u_i terms, so it is not control-affine. The MPC's
model form is ydot = B(y) u (every registered model), so this baseline linearises in the input
at rest:

    B(y)[:, i] = d f_s / d u_i (y, u = 0) = sum over features prod_j y_j^e_j * u_i  of
                 (prod_j y_j^e_j) Xi[feature, :]

exactly (a feature with another power of u has zero derivative at u = 0). What it drops: the
drift f_s(y, 0) (a DLON at rest does not move; the fitted drift is regression residue) and the
u-quadratic terms (second order in |u| <= 0.05 m/s). The held terminal's block is the identity
and a mated terminal's rows are zero, as for every model (physics, not the fit).

The fit is for one grasp: the held terminal of the dataset (``SindyModel.held_terminal``). A
manipulation that holds another terminal has no identified model; there this model is the
rigid body B_rb (alpha_ = 1, recorded in the run), while alpha_ = 0 marks the manipulations
that used the SINDy B. It does not learn online (``update`` ignores samples).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from dlonid.errors import DataError, MissingArtifactError
from dlonid.models.base import OutputModel, known_mask, known_rows
from dlonid.models.registry import ModelContext, ModelSpec, register
from dlonid.models.rigid import B_rb, B_rb_casadi


def input_jacobian_terms(powers: np.ndarray, Xi: np.ndarray, n_outputs: int
                         ) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """The features linear in one input and free of the others: (input i, y-exponents
    (n_outputs,), coefficients Xi[feature] (n_outputs,)), one per such feature with a
    non-zero coefficient."""
    out = []
    for row, xi in zip(np.asarray(powers), np.asarray(Xi), strict=True):
        ue = row[n_outputs:]
        if ue.sum() == 1 and np.any(xi):
            out.append((int(np.argmax(ue)), row[:n_outputs], xi))
    return out


def _monomial(y: Any, exps: np.ndarray) -> Any:
    """prod_j y_j^e_j, multiplied in increasing column order (numpy (..., d) or CasADi)."""
    val: Any = 1.0
    for j, e in enumerate(exps):
        for _ in range(int(e)):
            val = val * y[..., j] if isinstance(y, np.ndarray) else val * y[j]
    return val


class SindyOfflineModel(OutputModel):
    """ydot = B(y) u with B the input Jacobian at u = 0 of a fitted SINDy model.

    Parameters
    ----------
    fitted : a :class:`~dlonid.sindy.model.SindyModel` (``Xi``, ``powers``, ``held_terminal``,
        ``n_terminals``).
    n_terminals, held, mated : terminal roles.

    Attributes
    ----------
    alpha_ : 0 while the held terminal is the fitted one (SINDy B), 1 otherwise (B_rb).
    """

    def __init__(self, fitted: Any, n_terminals: int, held: int,
                 mated: Iterable[int] = ()) -> None:
        if fitted.n_terminals != n_terminals:
            raise DataError(f"the SINDy model has {fitted.n_terminals} terminals, the DLON "
                            f"{n_terminals}; re-fit it with `dlonid fit-sindy`")
        self.fitted = fitted
        self._terms = input_jacobian_terms(fitted.powers, fitted.Xi, 3 * n_terminals)
        self._set_roles(n_terminals, held, mated)

    @property
    def alpha_(self) -> float:  # type: ignore[override]
        return 0.0 if self.held == self.fitted.held_terminal else 1.0

    def B(self, y: np.ndarray) -> np.ndarray:
        """d f_s / d u at (y, 0) with the known rows imposed: y (..., 3 n_t) -> (..., 3 n_t, 3)."""
        y = self._check_y(y)
        if self.alpha_ == 1.0:
            return B_rb(y, self.held, self.mated, self.n_terminals)
        B = np.zeros((*y.shape[:-1], 3 * self.n_terminals, 3))
        for i, exps, xi in self._terms:
            B[..., :, i] += np.multiply.outer(_monomial(y, exps), xi)
        mask = known_mask(self.n_terminals, self.held, self.mated)
        B[..., mask, :] = known_rows(self.n_terminals, self.held, self.mated)[mask]
        return B

    def B_casadi(self, y: Any, p: Any = None) -> Any:
        """The same B for a CasADi symbol y (3 n_t, 1); no parameters (Ξ is fixed)."""
        import casadi as ca

        nt = self.n_terminals
        if self.alpha_ == 1.0:
            return B_rb_casadi(y, self.held, self.mated, nt)
        cols: list[Any] = [ca.SX.zeros(3 * nt, 1) for _ in range(3)]
        for i, exps, xi in self._terms:
            cols[i] = cols[i] + _monomial(y, exps) * ca.DM(xi)
        B = ca.horzcat(*cols)
        fixed = known_rows(nt, self.held, self.mated)
        for r in np.flatnonzero(known_mask(nt, self.held, self.mated)):
            B[int(r), :] = ca.DM(fixed[r]).T
        return B


def _load(workdir: Path) -> Any:
    from dlonid.sindy.model import load_model  # the fit-sindy artifact reader, read once

    if not (workdir / "sindy" / "metrics.json").is_file():
        raise MissingArtifactError(f"model 'sindy' reads the fitted SINDy model, but "
                                   f"{workdir / 'sindy'} has no finished fit; make it with "
                                   "`dlonid fit-sindy` (same --study and --workdir)")
    return load_model(workdir / "sindy", made_by="dlonid fit-sindy")


def _example(n_terminals: int, held: int, rng: np.random.Generator) -> Any:
    """A random degree-2 SINDy model (for the interface checker)."""
    from dlonid.sindy.library import polynomial_powers
    from dlonid.sindy.model import SindyModel

    d = 3 * n_terminals
    powers = polynomial_powers(d + 3, 2)
    Xi = rng.normal(0, 1, (powers.shape[0], d)) * (rng.random((powers.shape[0], d)) < 0.3)
    return SindyModel(Xi=Xi, powers=powers, output_names=tuple(f"o{k}" for k in range(d)),
                      input_names=("vx", "vy", "wz"), held_terminal=held, dt=1 / 30)


def _build(ctx: ModelContext) -> SindyOfflineModel:
    return SindyOfflineModel(ctx.artifact, ctx.n_terminals, ctx.held)


register(ModelSpec(
    "sindy", "SINDy f_s (offline)", _build, needs=frozenset({"artifact"}),
    table_label="SINDy f_s (fitted)", colour="tab:purple", load=_load, example=_example,
    files=("sindy/model.json",), stage="fit-sindy",
    description="baseline: B(y) = d f_s/du at u = 0 of fit-sindy's model, fixed (no online "
    "data); B_rb while a terminal other than the fitted one is held"))
