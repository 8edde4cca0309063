"""Datasets from known output dynamics ẏ = C·f_rb(y, u) + f_res(y, u), to test the stage.

The dynamics are a known coefficient matrix Ξ_true = P diag(C) + Ξ_res in a polynomial library
(P the rigid-body pattern of :mod:`dlonid.sindy.rigid`), so a correct fit recovers Ξ_true, C and
the residual exactly; ẏ is evaluated from the model at every sample (no differentiation
error). The default residual lies on features outside the rigid-body pattern: a rotational
spring of each free terminal toward a rest angle relative to the held one, and a small
cross-coupling of the inputs (ẋ_t gets a·v_y, ẏ_t gets −a·v_x).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dlonid.dataset import Dataset, assign_splits, output_names
from dlonid.sindy.library import feature_index, polynomial_powers, theta
from dlonid.sindy.rigid import free_terminals, rigid_body_pattern


@dataclass(frozen=True)
class SyntheticTruth:
    """What generated a synthetic dataset.

    Attributes
    ----------
    Xi : (n_features, 3 n_t) true coefficients in the degree-``degree`` library.
    powers : its exponent rows.
    C : (3 n_t,) true diagonal of C (1 for the held terminal's rows).
    Xi_res : (n_features, 3 n_t) the residual's coefficients.
    """

    Xi: np.ndarray
    powers: np.ndarray
    C: np.ndarray
    Xi_res: np.ndarray
    degree: int


def default_residual(powers: np.ndarray, n_terminals: int, held: int, k_theta: float = 0.4,
                     coupling: float = 0.1, rest: np.ndarray | None = None) -> np.ndarray:
    """Ξ_res: θ̇_t += −k (θ_t − θ_h − φ_t), ẋ_t += a v_y, ẏ_t += −a v_x for free terminals t.

    ``rest`` gives φ_t per terminal (default: 0.3 rad times the terminal's rank)."""
    m = 3 * n_terminals
    X = np.zeros((np.asarray(powers).shape[0], m))
    one = feature_index(powers, {})
    vx, vy = feature_index(powers, {m: 1}), feature_index(powers, {m + 1: 1})
    for rank, t in enumerate(free_terminals(n_terminals, held), start=1):
        phi = 0.3 * rank if rest is None else float(rest[t])
        X[feature_index(powers, {3 * t + 2: 1}), 3 * t + 2] -= k_theta
        X[feature_index(powers, {3 * held + 2: 1}), 3 * t + 2] += k_theta
        X[one, 3 * t + 2] += k_theta * phi
        X[vy, 3 * t] += coupling
        X[vx, 3 * t + 1] -= coupling
    return X


def synthetic_dataset(n_terminals: int = 3, held: int = 1, C: np.ndarray | None = None,
                      Xi_res: np.ndarray | None = None, *, degree: int = 2,
                      n_trajectories: int = 80, n_steps: int = 60, sample_rate_hz: float = 30.0,
                      u_high: tuple[float, float, float] = (0.05, 0.05, 0.3), substeps: int = 2,
                      same_start: bool = False, u_segments: int = 1,
                      seed: int = 0) -> tuple[Dataset, SyntheticTruth]:
    """Simulate ẏ = Θ(y, u) Ξ_true with Ξ_true = P diag(C) + Ξ_res, piecewise-constant u.

    Parameters
    ----------
    n_terminals, held : terminal count n_t ≥ 2 and the held terminal h.
    C : (3 n_t,) diagonal of C for every output (the held rows are forced to 1, so ρ̇_h = u);
        default 1.
    Xi_res : residual coefficients in the degree-``degree`` library (default
        :func:`default_residual`, zero on the held rows).
    n_trajectories, n_steps, sample_rate_hz : dataset size and rate; RK4 with ``substeps``
        steps per sample integrates between samples.
    u_high : half-widths of the uniform input box [v_x, v_y, ω_z] (m/s, rad/s).
    same_start : every trajectory starts from the first one's initial poses (the paper's
        protocol: one initial pose), instead of each from its own.
    u_segments : u is constant on this many equal segments of each trajectory (1: one u per
        trajectory, the paper's protocol).
    seed : every random draw (initial poses, inputs, split).

    Returns
    -------
    (Dataset, SyntheticTruth); ``ydot`` is the model's rate at each sample.
    """
    if degree < 2:
        raise ValueError("the rigid-body term needs a library of degree >= 2")
    m = 3 * n_terminals
    powers = polynomial_powers(m + 3, degree)
    P = rigid_body_pattern(powers, n_terminals, held)
    c = np.ones(m) if C is None else np.array(C, dtype=float)
    c[3 * held: 3 * held + 3] = 1.0
    res = default_residual(powers, n_terminals, held) if Xi_res is None else np.asarray(Xi_res)
    Xi = P * c + res

    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x51D7]))
    n = n_trajectories
    u_all = rng.uniform(-1, 1, (n, max(1, u_segments), 3)) * np.asarray(u_high)
    seg = np.minimum(np.arange(n_steps) * max(1, u_segments) // n_steps, u_all.shape[1] - 1)
    y0 = np.zeros((n, n_terminals, 3))
    y0[:, held, :2] = rng.uniform(-0.2, 0.2, (n, 2))
    y0[:, held, 2] = rng.uniform(-0.5, 0.5, n)
    for rank, t in enumerate(free_terminals(n_terminals, held), start=1):
        ang = y0[:, held, 2] + 2 * np.pi * rank / n_terminals + rng.uniform(-0.3, 0.3, n)
        r = rng.uniform(0.2, 0.4, n)
        y0[:, t, 0] = y0[:, held, 0] + r * np.cos(ang)
        y0[:, t, 1] = y0[:, held, 1] + r * np.sin(ang)
        y0[:, t, 2] = y0[:, held, 2] + 0.3 * rank + rng.uniform(-0.2, 0.2, n)
    if same_start:
        y0[:] = y0[0]

    def f(yk: np.ndarray, u: np.ndarray) -> np.ndarray:
        return theta(np.concatenate([yk, u], axis=-1), powers) @ Xi

    dt = 1.0 / sample_rate_hz
    h = dt / substeps
    y = np.empty((n, n_steps, m))
    y[:, 0] = y0.reshape(n, m)
    for k in range(n_steps - 1):
        yk, uk = y[:, k], u_all[:, seg[k]]  # u held over the step from sample k (ZOH)
        for _ in range(substeps):
            k1 = f(yk, uk)
            k2 = f(yk + 0.5 * h * k1, uk)
            k3 = f(yk + 0.5 * h * k2, uk)
            k4 = f(yk + h * k3, uk)
            yk = yk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        y[:, k + 1] = yk
    uu = u_all[:, seg]
    ydot = theta(np.concatenate([y, uu], axis=-1), powers) @ Xi
    ds = Dataset(y=y, ydot=ydot, u=uu, t=np.arange(n_steps) * dt,
                 split=assign_splits(n, (0.7, 0.15, 0.15), seed), n_terminals=n_terminals,
                 held_terminal=held, sample_rate_hz=sample_rate_hz,
                 output_names=output_names(n_terminals),
                 attrs={"synthetic": "ydot = C f_rb + f_res", "seed": seed})
    ds.validate("synthetic dataset")
    return ds, SyntheticTruth(Xi=Xi, powers=powers, C=c, Xi_res=res, degree=degree)
