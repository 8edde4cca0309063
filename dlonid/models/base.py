"""The interface every output-dynamics model offers (paper SIV-B, docs/methods.md#models).

An output-dynamics model predicts the terminal velocities from the terminal poses and the input:
ydot = f(y, u), with y = [rho_0, ..., rho_{n_t-1}] (rho = [x, y, theta], m and rad) and
u = [v_x, v_y, omega_z] the held terminal's world-frame velocity. Models that are affine in u
(rigid body, least squares, composite) have ydot = B(y) u with the input matrix B(y) of shape
(3 n_t, 3); their one-step prediction is the paper's zero-order-hold Euler step
y_{k+1} = y_k + dt * B(y_k) u_k.

Each model knows its DLON's roles: ``n_terminals``, the ``held`` terminal (driven by u, so its
block is the identity: rho_dot_h = u) and the ``mated`` terminals (held in their receptacles by
the insertion reaction, so their rows are zero). ``reset`` starts a new manipulation (possibly
with another held terminal and more mated ones); ``update(ydot, u, y)`` feeds one measured
sample (ydot_k, u_k, taken at y_k) to a model that learns online (a no-op for the others).

For the TM-MPC every model also offers its input matrix symbolically: ``B_casadi(y, p)`` with
``p`` its current parameter vector ``param_vector()`` (``n_params`` long: alpha and B_ls for the
composite, nothing for the rigid body), so a solver is built once per manipulation structure
and only ``p`` changes from step to step. ``B(y)`` and ``B_casadi(y, param_vector())`` are the
same function (tests/test_registry.py checks every registered model).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable
from typing import Any

import numpy as np


def check_roles(n_terminals: int, held: int, mated: Iterable[int] = ()) -> frozenset[int]:
    """Validate the terminal roles and return ``mated`` as a frozenset.

    Raises
    ------
    ValueError : ``n_terminals < 1``, ``held`` or a mated index out of range, or the held
        terminal listed as mated (a mated terminal is released before another is grasped).
    """
    if n_terminals < 1:
        raise ValueError(f"n_terminals must be >= 1, got {n_terminals}")
    if not 0 <= held < n_terminals:
        raise ValueError(f"held terminal {held} is not a terminal (0..{n_terminals - 1})")
    m = frozenset(int(t) for t in mated)
    bad = sorted(t for t in m if not 0 <= t < n_terminals)
    if bad:
        raise ValueError(f"mated terminals {bad} are not terminals (0..{n_terminals - 1})")
    if held in m:
        raise ValueError(f"terminal {held} cannot be both held and mated")
    return m


def free_terminals(n_terminals: int, held: int, mated: Iterable[int] = ()) -> list[int]:
    """Terminals that are neither held nor mated (subject to the DLON's dynamics)."""
    m = set(mated)
    return [t for t in range(n_terminals) if t != held and t not in m]


def known_rows(n_terminals: int, held: int, mated: Iterable[int] = ()) -> np.ndarray:
    """The part of B that is known exactly: identity block for the held terminal, zeros
    elsewhere, shape (3 n_t, 3). Used with :func:`known_mask` to impose it on a learned B."""
    B = np.zeros((3 * n_terminals, 3))
    B[3 * held:3 * held + 3] = np.eye(3)
    return B


def known_mask(n_terminals: int, held: int, mated: Iterable[int] = ()) -> np.ndarray:
    """Boolean (3 n_t,) mask of the rows fixed by physics (held and mated terminals)."""
    mask = np.zeros(3 * n_terminals, dtype=bool)
    for t in (held, *mated):
        mask[3 * t:3 * t + 3] = True
    return mask


class OutputModel(ABC):
    """An output-dynamics model ydot = f(y, u) of a DLON's terminals.

    Subclasses that are affine in u implement :meth:`B`; the defaults of :meth:`predict_ydot`
    and :meth:`step` then follow from it. Arrays may carry leading batch dimensions:
    y (..., 3 n_t), u (..., 3).

    Attributes
    ----------
    n_terminals : int
    held : int, the terminal driven by u.
    mated : frozenset of int, terminals fixed in their receptacles (zero rows).
    """

    n_terminals: int
    held: int
    mated: frozenset[int]
    #: weight of the rigid body B_rb in the current B (the paper's alpha; NaN for a model that
    #: is no blend with B_rb). Recorded by run-install.
    alpha_: float = float("nan")

    def _set_roles(self, n_terminals: int, held: int, mated: Iterable[int]) -> None:
        self.mated = check_roles(n_terminals, held, mated)
        self.n_terminals = int(n_terminals)
        self.held = int(held)

    @property
    def free(self) -> list[int]:
        """Free terminals (neither held nor mated), ascending."""
        return free_terminals(self.n_terminals, self.held, self.mated)

    @abstractmethod
    def B(self, y: np.ndarray) -> np.ndarray:
        """Input matrix at y: y (..., 3 n_t) -> (..., 3 n_t, 3), so that ydot = B(y) u."""

    def predict_ydot(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Terminal velocities: y (..., 3 n_t) m/rad, u (..., 3) m/s, rad/s -> (..., 3 n_t)."""
        y, u = np.asarray(y, float), np.asarray(u, float)
        return np.einsum("...ij,...j->...i", self.B(y), u)

    def step(self, y: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """One zero-order-hold Euler step y + dt * f(y, u), dt in s; shapes as predict_ydot."""
        return np.asarray(y, float) + dt * self.predict_ydot(y, u)

    def update(self, ydot: np.ndarray, u: np.ndarray, y: np.ndarray | None) -> OutputModel:
        """Feed one measured sample: ydot_k (3 n_t,), the input u_k (3,) applied over it and
        the output y_k (3 n_t,) it was taken at. Models that do not learn online ignore it.
        Returns self."""
        return self

    @property
    def n_params(self) -> int:
        """Length of :meth:`param_vector` (0: B depends on y only)."""
        return 0

    def param_vector(self) -> np.ndarray:
        """The current values of the parameters ``B_casadi`` takes, (n_params,)."""
        return np.zeros(0)

    def B_casadi(self, y: Any, p: Any = None) -> Any:
        """B(y) as a CasADi expression (3 n_t, 3) of a symbol y (3 n_t, 1) and the parameters
        p (n_params, 1; None: the current values). The TM-MPC needs it; a model without a
        symbolic form (e.g. :class:`~dlonid.models.adapters.PredictYdotModel`) cannot run in
        closed loop and says so."""
        raise TypeError(f"{type(self).__name__} has no CasADi input matrix B_casadi(y, p); "
                        "it cannot be used by the TM-MPC")

    def _p(self, p: Any) -> Any:
        """``p``, or the current parameter vector as a CasADi DM when None."""
        if p is not None:
            return p
        import casadi as ca

        return ca.DM(self.param_vector())

    def reset(self, held: int | None = None, mated: Iterable[int] | None = None) -> OutputModel:
        """Start a new manipulation: forget online data; optionally change the roles."""
        self._set_roles(self.n_terminals, self.held if held is None else held,
                        self.mated if mated is None else mated)
        return self

    def _check_y(self, y: np.ndarray) -> np.ndarray:
        y = np.asarray(y, float)
        if y.shape[-1:] != (3 * self.n_terminals,):
            raise ValueError(f"y must have shape (..., {3 * self.n_terminals}) for "
                             f"{self.n_terminals} terminals, got {y.shape}")
        return y

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(n_terminals={self.n_terminals}, held={self.held}, "
                f"mated={sorted(self.mated)})")
