"""The least-squares fit of an input matrix, B_ls = argmin_B sum_j ||ydot_j - B u_j||^2
(paper eq. LS): its minimum-norm and ridge forms are explained in
:mod:`dlonid.models.least_squares`. A module of its own so that the least-squares model and the
estimators (:mod:`dlonid.models.estimators`) share it without importing each other."""

from __future__ import annotations

import numpy as np


def fit_B_ls(Ydot: np.ndarray, U: np.ndarray, *, rcond: float = 1e-3,
             lam: float = 0.0) -> np.ndarray:
    """Least-squares input matrix from data.

    Parameters
    ----------
    Ydot : (N, 3 n_t) output velocities, m/s and rad/s.
    U : (N, 3) inputs [v_x, v_y, omega_z].
    rcond : relative singular-value cut-off of U for the minimum-norm solution.
    lam : ridge weight per sample (0: minimum-norm).

    Returns
    -------
    (3 n_t, 3) B_ls with Ydot ~ U B_ls^T.
    """
    Ydot, U = np.asarray(Ydot, float), np.asarray(U, float)
    if U.ndim != 2 or U.shape[1] != 3 or Ydot.ndim != 2 or Ydot.shape[0] != U.shape[0]:
        raise ValueError(f"need Ydot (N, 3 n_t) and U (N, 3), got {Ydot.shape} and {U.shape}")
    n = U.shape[0]
    if n == 0 or not np.any(U):
        return np.zeros((Ydot.shape[1], 3))
    if lam > 0:
        G = U.T @ U + n * lam * np.eye(3)
        return np.linalg.solve(G, U.T @ Ydot).T
    X, *_ = np.linalg.lstsq(U, Ydot, rcond=rcond)
    return X.T
