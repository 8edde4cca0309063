"""Rigid-body output dynamics B_rb (paper eq. for B_rb, docs/methods.md#models).

If the DLON moved as one rigid body with its held terminal h, a terminal t would move as

    xdot_t = v_x + (y_h - y_t) omega_z,   ydot_t = v_y + (x_t - x_h) omega_z,   thetadot_t = omega_z

i.e. its 3x3 block of B is [[1, 0, y_h - y_t], [0, 1, x_t - x_h], [0, 0, 1]]. The held terminal's
block is the identity (it is that formula with t = h) and a mated terminal's block is zero.

The formula lives in :func:`rigid_body_terms`; :func:`B_rb` evaluates it with numpy (batched)
and :func:`B_rb_casadi` with CasADi symbols (for the MPC), so both share one definition.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from dlonid.models.base import OutputModel, check_roles
from dlonid.models.registry import ModelSpec, register


def rigid_body_terms(x_t: Any, y_t: Any, x_h: Any, y_h: Any) -> tuple[Any, Any]:
    """The two pose-dependent entries of a terminal's rigid-body block, (B[0, 2], B[1, 2]).

    They are the lever arm of terminal t about the held terminal h, rotated by 90 degrees:
    (y_h - y_t, x_t - x_h), m. Works on floats, numpy arrays and CasADi expressions.
    """
    return y_h - y_t, x_t - x_h


def _n_terminals(y_len: int, n_terminals: int | None) -> int:
    if y_len % 3:
        raise ValueError(f"y has {y_len} components; expected 3 per terminal")
    if n_terminals is not None and n_terminals * 3 != y_len:
        raise ValueError(f"y has {y_len} components but n_terminals={n_terminals}")
    return y_len // 3


def B_rb(y: np.ndarray, held: int, mated: Iterable[int] = (),
         n_terminals: int | None = None) -> np.ndarray:
    """Rigid-body input matrix, numpy.

    Parameters
    ----------
    y : (..., 3 n_t) terminal poses [x, y, theta] per terminal, m and rad.
    held : index of the held terminal.
    mated : indices of mated terminals (zero rows).
    n_terminals : optional check of y's width.

    Returns
    -------
    (..., 3 n_t, 3) array B with ydot = B u (u = [v_x, v_y, omega_z], world frame).
    """
    y = np.asarray(y, float)
    nt = _n_terminals(y.shape[-1], n_terminals)
    mated = check_roles(nt, held, mated)
    B = np.zeros((*y.shape[:-1], 3 * nt, 3))
    x_h, y_h = y[..., 3 * held], y[..., 3 * held + 1]
    for t in range(nt):
        if t in mated:
            continue
        r = 3 * t
        B[..., r, 0] = B[..., r + 1, 1] = B[..., r + 2, 2] = 1.0
        if t != held:  # for t = h the terms are exactly zero
            B[..., r, 2], B[..., r + 1, 2] = rigid_body_terms(y[..., r], y[..., r + 1], x_h, y_h)
    return B


def B_rb_casadi(y: Any, held: int, mated: Iterable[int] = (),
                n_terminals: int | None = None) -> Any:
    """Rigid-body input matrix as a CasADi expression (same formula as :func:`B_rb`).

    Parameters
    ----------
    y : CasADi SX/MX column of length 3 n_t (or a numpy vector).
    held, mated, n_terminals : as in :func:`B_rb`.

    Returns
    -------
    casadi SX or MX of shape (3 n_t, 3), sparse: only the structural non-zeros are stored.
    """
    import casadi as ca

    kind = ca.MX if isinstance(y, ca.MX) else ca.SX
    if not isinstance(y, (ca.SX, ca.MX)):
        y = ca.SX(ca.DM(np.asarray(y, float).reshape(-1, 1)))
    nt = _n_terminals(int(y.numel()), n_terminals)
    mated = check_roles(nt, held, mated)
    B = kind(3 * nt, 3)  # structurally zero, not SX.zeros (dense)
    x_h, y_h = y[3 * held], y[3 * held + 1]
    for t in range(nt):
        if t in mated:
            continue
        r = 3 * t
        B[r, 0] = B[r + 1, 1] = B[r + 2, 2] = 1.0
        if t != held:
            B[r, 2], B[r + 1, 2] = rigid_body_terms(y[r], y[r + 1], x_h, y_h)
    return B


class RigidBodyModel(OutputModel):
    """ydot = B_rb(y) u: the DLON-agnostic model, available before any data (alpha = 1).

    Parameters
    ----------
    n_terminals : number of terminals.
    held : the held terminal.
    mated : mated terminals (zero rows).
    """

    alpha_ = 1.0

    def __init__(self, n_terminals: int, held: int, mated: Iterable[int] = ()) -> None:
        self._set_roles(n_terminals, held, mated)

    def B(self, y: np.ndarray) -> np.ndarray:
        """B_rb(y): y (..., 3 n_t) -> (..., 3 n_t, 3)."""
        return B_rb(self._check_y(y), self.held, self.mated, self.n_terminals)

    def B_casadi(self, y: Any, p: Any = None) -> Any:
        """B_rb(y) for a CasADi symbol y (3 n_t, 1); it has no parameters (``p`` is unused)."""
        return B_rb_casadi(y, self.held, self.mated, self.n_terminals)


register(ModelSpec(
    "rigid", "Rigid body", lambda ctx: RigidBodyModel(ctx.n_terminals, ctx.held),
    table_label="Rigid body B_rb", colour="tab:red",
    description="B_rb(y): the DLON moves as one rigid body with its held terminal (alpha = 1)"))
