"""A per-terminal SINDy library for reading the rigid-body gains (docs/methods.md).

On a near-rigid DLON with two or more free terminals, p_t − p_h of one free terminal is a fixed
rotation-and-scaling of another's, so in the full library one terminal's rigid-body features
(y_h ω_z − y_t ω_z, ...) can be carried exactly by another terminal's, and the gains read off
Ξ are not identifiable whatever the collection protocol. Here the rows of terminal t see only
the features built from [ρ_t, ρ_h, u] (ρ_h the held terminal's pose): f_rb's terms for t are
all there, and the other terminals' substitutes are not. The model is refitted with the same
optimizer at the same (λ, T) on the training split, one compressed problem per terminal; it is
used to read C (the ``per_terminal`` estimate), not reported as the SINDy model.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from dlonid.dataset import Dataset
from dlonid.sindy.library import theta
from dlonid.sindy.optimizer import CompressedProblem
from dlonid.sindy.score import library_inputs


def terminal_features(powers: np.ndarray, n_terminals: int, held: int, t: int) -> np.ndarray:
    """Indices of the features of [y, u] that involve no terminal other than t and ``held``."""
    powers = np.asarray(powers)
    other = [j for j in range(n_terminals) if j not in (t, held)]
    keep = [i for i, row in enumerate(powers)
            if all(row[3 * j:3 * j + 3].sum() == 0 for j in other)]
    return np.array(keep, dtype=np.int64)


def fit_per_terminal(train: Dataset, powers: np.ndarray,
                     make_optimizer: Callable[[], Any]) -> np.ndarray:
    """Ξ (n_features, 3 n_t) of the per-terminal library on ``train``; zero outside each
    terminal's features.

    Parameters
    ----------
    train : the training split (any schema-v1 dataset).
    powers : (n_features, 3 n_t + 3) exponent rows of the full library.
    make_optimizer : a new optimizer (the stage's, at its chosen λ, T) per terminal.
    """
    n_t, h = train.n_terminals, train.held_terminal
    Th = theta(library_inputs(train), powers).reshape(-1, np.asarray(powers).shape[0])
    yd = train.ydot.reshape(-1, 3 * n_t)
    Xi = np.zeros((np.asarray(powers).shape[0], 3 * n_t))
    for t in range(n_t):
        cols = terminal_features(powers, n_t, h, t)
        outs = np.arange(3 * t, 3 * t + 3)
        problem = CompressedProblem.from_arrays(Th[:, cols], yd[:, outs])
        Xi[np.ix_(cols, outs)] = problem.fit(make_optimizer())
    return Xi


__all__ = ["fit_per_terminal", "terminal_features"]
