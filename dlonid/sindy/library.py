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


def recentre_matrix(powers: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """T with Θ(z) = Θ(z − c) T: the library's features re-expanded about the point c.

    Each feature ∏ z_j^p_j = ∏ ((z_j − c_j) + c_j)^p_j is expanded binomially into features
    of z − c of the same or lower degree, all of which a full polynomial library holds. So a
    model Θ(z) Ξ equals Θ(z − c) (T Ξ): the same function, with its coefficients read as a
    Taylor expansion about c (for a constant offset, e.g. a stiff DLON's relative angle
    θ_t − θ_h ≈ φ_t, the coefficient of ω_z then carries what the fit put on θ_t ω_z).

    Parameters
    ----------
    powers : (n_features, n_inputs) exponent rows of a full polynomial library (bias
        included).
    centre : (n_inputs,) the point c (units of z).

    Returns
    -------
    (n_features, n_features) T; row k, column i: the coefficient of feature k of z − c in
    feature i of z.
    """
    from itertools import product
    from math import comb

    powers = np.asarray(powers, dtype=np.int64)
    c = np.asarray(centre, dtype=float)
    T = np.zeros((powers.shape[0], powers.shape[0]))
    for i, row in enumerate(powers):
        for q in product(*(range(e + 1) for e in row)):
            k = feature_index(powers, dict(enumerate(q)))
            if k is None:
                raise ValueError("recentre_matrix needs a full polynomial library")
            T[k, i] += float(np.prod([comb(int(e), int(qj)) * c[j] ** int(e - qj)
                                      for j, (e, qj) in enumerate(zip(row, q, strict=True))]))
    return T
