"""Persistence: the baseline that predicts no motion of the free terminals
(docs/methods.md#persistence).

Its input matrix is the part of B every model shares by physics and nothing else: the held
terminal's block is the identity (rho_dot_h = u, it follows its commanded input), the free
and the mated terminals' rows are zero. An open-loop prediction therefore keeps every free
terminal at the pose it was measured in at the window's start, y_{k0}.

It is there for Table II: on measured data the margins between models can be small (issue
#16), and a model earns its row only if it predicts the free terminals better than doing
nothing. It is an open-loop baseline only (``closed_loop=False`` in its spec): a controller
that believes the free terminals never move cannot steer them, so run-install refuses it
(:func:`dlonid.models.registry.check_installable`).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from dlonid.models.base import OutputModel, known_rows
from dlonid.models.registry import ModelSpec, register


class PersistenceModel(OutputModel):
    """ydot = B_0 u with B_0 the known rows only: free terminals at rest, the held one driven.

    Parameters
    ----------
    n_terminals : number of terminals.
    held : the held terminal (its block is the identity).
    mated : mated terminals (zero rows, as the free terminals').
    """

    def __init__(self, n_terminals: int, held: int, mated: Iterable[int] = ()) -> None:
        self._set_roles(n_terminals, held, mated)

    def B(self, y: np.ndarray) -> np.ndarray:
        """B_0, independent of y: y (..., 3 n_t) -> (..., 3 n_t, 3)."""
        y = self._check_y(y)
        B0 = known_rows(self.n_terminals, self.held, self.mated)
        return np.broadcast_to(B0, (*y.shape[:-1], *B0.shape)).copy()

    def B_casadi(self, y: Any, p: Any = None) -> Any:
        """B_0 as a structurally sparse CasADi matrix (3 n_t, 3) of y's kind; no parameters."""
        import casadi as ca

        kind = ca.MX if isinstance(y, ca.MX) else ca.SX
        B = kind(3 * self.n_terminals, 3)  # structurally zero: only the held block is stored
        for i in range(3):
            B[3 * self.held + i, i] = 1.0
        return B


register(ModelSpec(
    "persistence", "Persistence", lambda ctx: PersistenceModel(ctx.n_terminals, ctx.held),
    table_label="Persistence (free terminals at rest)", colour="0.55", closed_loop=False,
    description="baseline: the free terminals do not move (B = the held terminal's identity "
    "block only); open loop, Table II only"))
