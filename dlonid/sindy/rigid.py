"""The rigid-body term of the SINDy model: f_s = C·f_rb + f_res (paper eq. ``sindy_rb_residual``).

Planar rigid-body motion of terminal t with the held terminal h (paper eq. ``rigid body
dynamics``, docs/methods.md#rigid-body-extraction):

    ẋ_t = v_x + (y_h − y_t) ω_z,   ẏ_t = v_y + (x_t − x_h) ω_z,   θ̇_t = ω_z,

and ρ̇_h = u for the held terminal itself. In the polynomial library this is a fixed pattern
``P`` of ideal coefficients on the features v_x, v_y, ω_z, y_h·ω_z, y_t·ω_z, x_t·ω_z, x_h·ω_z,
so that Θ(y, u) P = f_rb(y, u) whenever the library has degree ≥ 2. A degree-1 library holds only
v_x, v_y, ω_z: the bilinear features are absent, the bilinear C estimate is then undefined
(None) and the pattern estimate uses the pure-input coefficient alone.

Three estimates of the diagonal C, one value per output i (docs/methods.md#rigid-body-extraction):

* ``input``: the coefficient of the pure-input feature (v_x for ẋ, v_y for ẏ, ω_z for θ̇);
* ``bilinear``: half the difference of the bilinear pair, (ξ[y_h ω_z] − ξ[y_t ω_z]) / 2 for ẋ_t,
  (ξ[x_t ω_z] − ξ[x_h ω_z]) / 2 for ẏ_t; undefined for θ̇ rows, for the held terminal (its pair
  cancels) and in a degree-1 library;
* ``pattern``: least squares of the row's rigid-body coefficients onto the pattern,
  C_i = P_iᵀ ξ_i / P_iᵀ P_i (the headline ``rigid_body.C``).

* ``centred``: the ``pattern`` estimate of the same model re-expanded about the data's mean
  pose, Θ(z) Ξ = Θ(z − z̄) (T Ξ) with z̄ = [mean y, 0] (:func:`~dlonid.sindy.library.
  recentre_matrix`; u is not shifted, f_rb has no offset in it): C_i = P̃_iᵀ ξ̃_i / P̃_iᵀ P̃_i
  with P̃ = T P, ξ̃ = T ξ. A substitute that differs from a rigid-body feature by a constant
  offset (θ_t ω_z for ω_z, with θ_t ≈ θ_h + φ_t on a stiff DLON) hands its share back to the
  rigid-body feature in this basis; the function is the same, only its coordinates change.

* ``per_terminal``: the ``centred`` reading of a refit in which each terminal's rows see only
  the features of [ρ_t, ρ_h, u] (:mod:`dlonid.sindy.per_terminal`): on a near-rigid DLON one
  free terminal's rigid-body features are otherwise carried by another's.

Their spread says how much of the residual lands on the rigid-body features themselves. A
sixth, ``projection``, is read off the model's rates rather than its coefficients: least
squares of f_s,i onto f_rb,i over the data, C_i = Σ f_s,i f_rb,i / Σ f_rb,i². On a collinear
library (absolute angles of a stiff DLON make (θ_h − θ_t)·v_x ≈ const·v_x) a sparse fit may
carry the rigid-body motion on substitute features; the coefficient estimates then fall while
the projection does not.
The residual f_res is everything else: Ξ_res = Ξ − P diag(C).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dlonid.models.base import free_terminals
from dlonid.sindy.library import feature_index, recentre_matrix, theta

ESTIMATES = ("input", "bilinear", "pattern", "centred", "per_terminal", "projection")


def rigid_body_rates(y: np.ndarray, u: np.ndarray, held: int) -> np.ndarray:
    """f_rb(y, u) = B_rb(y) u for every terminal, shape (..., 3 n_t).

    Parameters
    ----------
    y : (..., 3 n_t) terminal poses [x, y, θ] per terminal (m, rad).
    u : (..., 3) held-terminal velocity [v_x, v_y, ω_z] (m/s, rad/s), world frame.
    held : index h of the held terminal (its rows are u itself).
    """
    y, u = np.asarray(y, dtype=float), np.asarray(u, dtype=float)
    shape = np.broadcast_shapes(y.shape[:-1], u.shape[:-1])
    n_t = y.shape[-1] // 3
    yb = np.broadcast_to(y, (*shape, 3 * n_t)).reshape(*shape, n_t, 3)
    ub = np.broadcast_to(u, (*shape, 3))
    vx, vy, wz = ub[..., 0:1], ub[..., 1:2], ub[..., 2:3]
    xh, yh = yb[..., held, 0][..., None], yb[..., held, 1][..., None]
    out = np.stack([vx + (yh - yb[..., 1]) * wz,
                    vy + (yb[..., 0] - xh) * wz,
                    np.broadcast_to(wz, yb[..., 2].shape)], axis=-1)
    return out.reshape(*shape, 3 * n_t)


def rigid_body_pattern(powers: np.ndarray, n_terminals: int, held: int) -> np.ndarray:
    """Ideal coefficients P (n_features, 3 n_t) of f_rb in the library with these ``powers``.

    Features the library lacks (the bilinear ones at degree 1) are left out; with them present
    Θ(y, u) P equals :func:`rigid_body_rates` exactly.
    """
    m = 3 * n_terminals
    vx, vy, wz = m, m + 1, m + 2
    P = np.zeros((np.asarray(powers).shape[0], m))

    def put(out: int, exps: dict[int, int], value: float) -> None:
        j = feature_index(powers, exps)
        if j is not None:
            P[j, out] += value

    for t in range(n_terminals):
        ix, iy, ith = 3 * t, 3 * t + 1, 3 * t + 2
        put(ix, {vx: 1}, 1.0)
        put(iy, {vy: 1}, 1.0)
        put(ith, {wz: 1}, 1.0)
        if t != held:
            put(ix, {3 * held + 1: 1, wz: 1}, 1.0)   # + y_h ω_z
            put(ix, {iy: 1, wz: 1}, -1.0)             # − y_t ω_z
            put(iy, {ix: 1, wz: 1}, 1.0)              # + x_t ω_z
            put(iy, {3 * held: 1, wz: 1}, -1.0)       # − x_h ω_z
    return P


def _bilinear_pairs(powers: np.ndarray, n_terminals: int, held: int
                    ) -> list[tuple[int, int] | None]:
    """Per output, the (plus, minus) feature indices of its bilinear pair, or None."""
    m = 3 * n_terminals
    wz = m + 2
    pairs: list[tuple[int, int] | None] = [None] * m
    for t in range(n_terminals):
        if t == held:
            continue
        for out, plus, minus in ((3 * t, 3 * held + 1, 3 * t + 1),
                                 (3 * t + 1, 3 * t, 3 * held)):
            jp = feature_index(powers, {plus: 1, wz: 1})
            jm = feature_index(powers, {minus: 1, wz: 1})
            if jp is not None and jm is not None:
                pairs[out] = (jp, jm)
    return pairs


def r2_per_output(target: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """Coefficient of determination per column over all leading axes (scikit-learn's
    ``r2_score`` per output, ``multioutput="raw_values"``; not pooled over columns):
    R²_i = 1 − Σ(target_i − pred_i)² / Σ(target_i − mean target_i)². A constant column gives
    −inf (or NaN when predicted exactly), not scikit-learn's forced 0 / 1; fewer than two
    samples give NaN (undefined).

    Parameters
    ----------
    target, pred : (..., n) arrays of the same shape.

    Returns
    -------
    (n,) R² per column.
    """
    from sklearn.metrics import r2_score

    t = np.asarray(target, dtype=float).reshape(-1, np.shape(target)[-1])
    p = np.asarray(pred, dtype=float).reshape(t.shape)
    if t.shape[0] < 2:
        return np.full(t.shape[1], np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(r2_score(t, p, multioutput="raw_values", force_finite=False),
                          dtype=float)


def average_r2(r2: np.ndarray, n_terminals: int, held: int) -> tuple[float, float]:
    """(translational, rotational) R² averaged over the free terminals: translational is the
    mean of the x and y components' R², rotational the θ component's."""
    free = free_terminals(n_terminals, held)
    trans = float(np.mean([r2[3 * t + c] for t in free for c in (0, 1)]))
    rot = float(np.mean([r2[3 * t + 2] for t in free]))
    return trans, rot


@dataclass(frozen=True)
class RigidBodyTerm:
    """The rigid-body part of a fitted Ξ.

    Attributes
    ----------
    P : (n_features, 3 n_t) ideal rigid-body coefficients.
    C : (3 n_t,) the headline estimate of diag(C) (``headline`` of
        :func:`extract_rigid_body`: ``pattern`` or ``centred``).
    C_estimates : estimate name → (3 n_t,) array (NaN where undefined).
    Xi_res : (n_features, 3 n_t) residual coefficients Ξ − P diag(C).
    r2 : (3 n_t,) R² of f_rb (C = I, the paper's) against ẏ over the whole dataset.
    r2_scaled : (3 n_t,) R² of diag(C_projection)·f_rb against ẏ.
    r2_trans, r2_rot : ``r2`` averaged over the free terminals (paper: 0.972, 0.477).
    """

    P: np.ndarray
    C: np.ndarray
    C_estimates: dict[str, np.ndarray]
    Xi_res: np.ndarray
    r2: np.ndarray
    r2_scaled: np.ndarray
    r2_trans: float
    r2_rot: float
    r2_scaled_trans: float
    r2_scaled_rot: float

    @property
    def n_res_terms(self) -> int:
        """Non-zero coefficients of Ξ outside the rigid-body features of each row."""
        return int(np.count_nonzero(self.Xi_res[self.P == 0]))


def extract_rigid_body(Xi: np.ndarray, powers: np.ndarray, n_terminals: int, held: int,
                       y: np.ndarray, u: np.ndarray, ydot: np.ndarray,
                       headline: str = "pattern",
                       Xi_terminal: np.ndarray | None = None) -> RigidBodyTerm:
    """Read the rigid-body term off Ξ and score f_rb against the data.

    Parameters
    ----------
    Xi : (n_features, 3 n_t) fitted coefficients.
    powers : (n_features, 3 n_t + 3) exponent rows of the library.
    n_terminals, held : the DLON's terminal count and the held terminal h.
    y, u, ydot : (..., 3 n_t), (..., 3), (..., 3 n_t) the data the R² is computed on (the
        whole dataset in the stage).
    headline : the estimate that is ``C`` (and defines ``Xi_res``): ``pattern`` (read off Ξ
        as fitted), ``centred`` (off Ξ re-expanded about the data's mean pose) or
        ``per_terminal`` (the centred reading of ``Xi_terminal``).
    Xi_terminal : (n_features, 3 n_t) the per-terminal library's coefficients
        (:func:`dlonid.sindy.per_terminal.fit_per_terminal`), or None (its estimate NaN).
    """
    if headline not in ("pattern", "centred", "per_terminal"):
        raise ValueError(f"headline must be 'pattern', 'centred' or 'per_terminal', not "
                         f"{headline!r}")
    if headline == "per_terminal" and Xi_terminal is None:
        raise ValueError("the per_terminal headline needs Xi_terminal")
    Xi = np.asarray(Xi, dtype=float)
    P = rigid_body_pattern(powers, n_terminals, held)
    m = 3 * n_terminals
    c_input = np.full(m, np.nan)
    c_bilinear = np.full(m, np.nan)
    c_pattern = np.full(m, np.nan)
    for i, pair in enumerate(_bilinear_pairs(powers, n_terminals, held)):
        j_in = feature_index(powers, {m + i % 3: 1})
        c_input[i] = Xi[j_in, i]
        if pair is not None:
            c_bilinear[i] = 0.5 * (Xi[pair[0], i] - Xi[pair[1], i])
        p = P[:, i]
        c_pattern[i] = float(p @ Xi[:, i] / (p @ p))
    centre = np.concatenate([np.asarray(y, float).reshape(-1, m).mean(axis=0), np.zeros(3)])
    T = recentre_matrix(powers, centre)
    Xi_c, P_c = T @ Xi, T @ P
    c_terminal = np.full(m, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        c_centred = (P_c * Xi_c).sum(axis=0) / (P_c * P_c).sum(axis=0)
        if Xi_terminal is not None:
            c_terminal = (P_c * (T @ np.asarray(Xi_terminal, float))).sum(axis=0) \
                / (P_c * P_c).sum(axis=0)
    f_rb = rigid_body_rates(y, u, held)
    f_s = theta(np.concatenate([y, u], axis=-1), powers) @ Xi
    fr, fs = f_rb.reshape(-1, m), f_s.reshape(-1, m)
    with np.errstate(divide="ignore", invalid="ignore"):
        c_projection = (fs * fr).sum(axis=0) / (fr * fr).sum(axis=0)
    r2 = r2_per_output(ydot, f_rb)
    r2_scaled = r2_per_output(ydot, f_rb * c_projection)
    trans, rot = average_r2(r2, n_terminals, held)
    s_trans, s_rot = average_r2(r2_scaled, n_terminals, held)
    c_head = {"pattern": c_pattern, "centred": c_centred, "per_terminal": c_terminal}[headline]
    return RigidBodyTerm(P=P, C=c_head,
                         C_estimates={"input": c_input, "bilinear": c_bilinear,
                                      "pattern": c_pattern, "centred": c_centred,
                                      "per_terminal": c_terminal,
                                      "projection": c_projection},
                         Xi_res=Xi - P * c_head, r2=r2, r2_scaled=r2_scaled,
                         r2_trans=trans, r2_rot=rot, r2_scaled_trans=s_trans,
                         r2_scaled_rot=s_rot)
