"""Adapters: evaluate a fitted model that only offers ``predict_ydot(y, u)`` (the SINDy model of
``dlonid/sindy/``, or any other continuous-time model) through :class:`OutputModel`.

For such a model ``predict_ydot`` is the truth and the evaluation uses it directly
(y_{k+1} = y_k + dt * f(y_k, u_k)). Its input matrix is only defined if it is affine in u,
f(y, u) = f(y, 0) + B(y) u; :meth:`PredictYdotModel.B` returns the column-wise difference
B(y)[:, i] = f(y, e_i) - f(y, 0), which is exact for an affine model and, for a model with terms
nonlinear in u (a degree-2 SINDy library has u_i u_j terms), a secant linearisation between
u = 0 and u = e_i; the drift f(y, 0) is dropped. Do not use B of a nonlinear model for
prediction; use ``predict_ydot``.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, Protocol

import numpy as np

from dlonid.models.base import OutputModel, known_mask, known_rows


class PredictsYdot(Protocol):
    def predict_ydot(self, y: np.ndarray, u: np.ndarray) -> np.ndarray: ...


class PredictYdotModel(OutputModel):
    """An :class:`OutputModel` around any object with ``predict_ydot(y (n, 3 n_t), u (n, 3))``.

    Parameters
    ----------
    fitted : the wrapped model (it receives 2-D arrays; batches are flattened and restored).
    n_terminals, held, mated : terminal roles.
    known_rows : replace the held terminal's prediction by u and the mated ones' by 0 (physics
        fixes them). Off by default: the wrapped model is evaluated as fitted.
    """

    def __init__(self, fitted: PredictsYdot | Any, n_terminals: int, held: int,
                 mated: Iterable[int] = (), known_rows: bool = False) -> None:
        if not callable(getattr(fitted, "predict_ydot", None)):
            raise TypeError(f"{type(fitted).__name__} has no predict_ydot(y, u)")
        self._set_roles(n_terminals, held, mated)
        self.fitted = fitted
        self.known_rows = bool(known_rows)

    def predict_ydot(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """f(y, u) of the wrapped model: y (..., 3 n_t), u (..., 3) -> (..., 3 n_t)."""
        y, u = self._check_y(y), np.asarray(u, float)
        d = 3 * self.n_terminals
        lead = np.broadcast_shapes(y.shape[:-1], u.shape[:-1])
        y, u = np.broadcast_to(y, (*lead, d)), np.broadcast_to(u, (*lead, 3))
        out = np.asarray(self.fitted.predict_ydot(y.reshape(-1, d), u.reshape(-1, 3)), float)
        out = out.reshape(*lead, d)
        if self.known_rows:
            mask = known_mask(self.n_terminals, self.held, self.mated)
            out = out.copy()
            out[..., mask] = np.einsum("ij,...j->...i", known_rows(
                self.n_terminals, self.held, self.mated), u)[..., mask]
        return out

    def B(self, y: np.ndarray) -> np.ndarray:
        """Column-wise f(y, e_i) - f(y, 0): exact only for a model affine in u (see module)."""
        y = self._check_y(y)
        lead = y.shape[:-1]
        eye = np.eye(3)
        f0 = self.predict_ydot(y, np.zeros((*lead, 3)))
        cols = [self.predict_ydot(y, np.broadcast_to(eye[i], (*lead, 3))) - f0 for i in range(3)]
        return np.stack(cols, axis=-1)
