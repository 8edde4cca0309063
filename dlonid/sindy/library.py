"""The polynomial candidate library Θ(y, u) of SINDy, and lookups of its features by exponents.

Features are identified by their exponent rows (``powers``, shape (n_features, n_inputs), the
layout of pysindy's ``PolynomialLibrary.powers_``), never by parsing names, so the rigid-body
features are found in a library of any degree, any number of terminals and any channel names.
The inputs of the library are z = [y, u]: the 3·n_t outputs (schema order x, y, θ per terminal)
followed by the 3 inputs [v_x, v_y, ω_z].
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np


def polynomial_powers(n_inputs: int, degree: int) -> np.ndarray:
    """Exponent rows of pysindy's ``PolynomialLibrary(degree)`` (bias included), in its order.

    Returns
    -------
    (n_features, n_inputs) int array; row i holds the exponent of each input in feature i.
    """
    import pysindy as ps

    lib = ps.PolynomialLibrary(degree=degree, include_bias=True)
    lib.fit(np.zeros((2, n_inputs)))
    return np.asarray(lib.powers_, dtype=np.int64)


def feature_names(powers: np.ndarray, input_names: Sequence[str]) -> list[str]:
    """Feature names in pysindy's style: ``1``, ``vx``, ``y0 wz``, ``x1^2``."""
    names = []
    for row in np.asarray(powers):
        parts = [n if e == 1 else f"{n}^{e}" for n, e in zip(input_names, row, strict=True)
                 if e]
        names.append(" ".join(parts) if parts else "1")
    return names


def feature_index(powers: np.ndarray, exponents: Mapping[int, int]) -> int | None:
    """Index of the feature ∏ z_j^e_j for ``exponents`` {input column j: e_j}, or None if the
    library does not hold it (e.g. a product in a degree-1 library)."""
    want = np.zeros(np.asarray(powers).shape[1], dtype=np.int64)
    for j, e in exponents.items():
        want[j] = e
    hit = np.flatnonzero((np.asarray(powers) == want).all(axis=1))
    return int(hit[0]) if hit.size else None


def theta(z: np.ndarray, powers: np.ndarray) -> np.ndarray:
    """Evaluate the library, Θ(z) with z = [y, u].

    Each feature is the product of the input columns its exponents select, multiplied in
    increasing column order: the same operations as pysindy's ``PolynomialLibrary.transform``,
    so the values agree with it bit for bit.

    Parameters
    ----------
    z : (..., n_inputs) library inputs [y, u] (m, rad, m/s, rad/s).
    powers : (n_features, n_inputs) exponent rows.

    Returns
    -------
    (..., n_features) feature values.
    """
    z = np.asarray(z, dtype=float)
    powers = np.asarray(powers)
    out = np.empty((*z.shape[:-1], powers.shape[0]), dtype=float)
    for i, row in enumerate(powers):
        combo = np.repeat(np.arange(row.size), row)
        out[..., i] = z[..., combo].prod(-1)
    return out
