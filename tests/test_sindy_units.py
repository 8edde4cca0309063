"""fit-sindy building blocks against analytic values: library, optimizers, rigid body, model."""

from __future__ import annotations

import json

import numpy as np
import pysindy as ps
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dlonid.errors import DataError, MissingArtifactError
from dlonid.sindy.fit import one_step_errors
from dlonid.sindy.library import feature_index, feature_names, polynomial_powers, theta
from dlonid.sindy.model import SindyModel, load_model
from dlonid.sindy.optimizer import STLasso, compress, lasso
from dlonid.sindy.rigid import (
    extract_rigid_body,
    r2_per_output,
    rigid_body_pattern,
    rigid_body_rates,
)

NAMES3 = ["x0", "y0", "theta0", "x1", "y1", "theta1", "x2", "y2", "theta2", "vx", "vy", "wz"]


# ----------------------------------------------------------------------------- library
@pytest.mark.parametrize("degree", [1, 2, 3])
def test_library_matches_pysindy_bit_for_bit(degree):
    rng = np.random.default_rng(0)
    z = rng.normal(size=(50, 12))
    lib = ps.PolynomialLibrary(degree=degree).fit(z)
    powers = polynomial_powers(12, degree)
    assert np.array_equal(powers, lib.powers_)
    assert feature_names(powers, NAMES3) == lib.get_feature_names(NAMES3)
    assert np.array_equal(theta(z, powers), np.asarray(lib.transform(z)))


@pytest.mark.parametrize("degree", [1, 2, 3])
def test_rigid_body_features_found_in_any_degree(degree):
    powers = polynomial_powers(12, degree)
    names = feature_names(powers, NAMES3)
    for j, name in ((9, "vx"), (10, "vy"), (11, "wz")):
        assert names[feature_index(powers, {j: 1})] == name
    bilinear = feature_index(powers, {1: 1, 11: 1})  # y0 wz
    if degree == 1:
        assert bilinear is None
    else:
        assert names[bilinear] == "y0 wz"


# ----------------------------------------------------------------------------- rigid body
def test_rigid_body_rates_by_hand_held_1():
    # Three terminals, terminal 1 held: t = 0 and t = 2 are free.
    y = np.array([0.1, 0.2, 0.3, -0.4, 0.5, 0.6, 0.7, -0.8, 0.9])
    u = np.array([0.01, -0.02, 0.3])
    vx, vy, wz = u
    xh, yh = -0.4, 0.5
    want = [vx + (yh - 0.2) * wz, vy + (0.1 - xh) * wz, wz, vx, vy, wz,
            vx + (yh + 0.8) * wz, vy + (0.7 - xh) * wz, wz]
    assert np.allclose(rigid_body_rates(y, u, held=1), want, rtol=0, atol=1e-15)


@settings(max_examples=40, deadline=None)
@given(n_t=st.integers(2, 4), data=st.data(), degree=st.sampled_from([2, 3]),
       seed=st.integers(0, 2**31))
def test_pattern_times_library_is_f_rb(n_t, data, degree, seed):
    held = data.draw(st.integers(0, n_t - 1))
    rng = np.random.default_rng(seed)
    y, u = rng.normal(size=(20, 3 * n_t)), rng.normal(size=(20, 3))
    powers = polynomial_powers(3 * n_t + 3, degree)
    P = rigid_body_pattern(powers, n_t, held)
    lhs = theta(np.hstack([y, u]), powers) @ P
    assert np.allclose(lhs, rigid_body_rates(y, u, held), rtol=1e-12, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(c=st.floats(0.2, 2.0), seed=st.integers(0, 2**31))
def test_r2_of_scaled_rates_closed_form(c, seed):
    # ydot = c f: R² of f against ydot is 1 - (1 - c)² Σf² / (c² Σ(f - f̄)²).
    f = np.random.default_rng(seed).normal(0.3, 1.0, size=(200, 1))
    want = 1 - (1 - c) ** 2 * np.sum(f**2) / (c**2 * np.sum((f - f.mean()) ** 2))
    assert r2_per_output(c * f, f)[0] == pytest.approx(want, rel=1e-10, abs=1e-12)


def test_three_c_estimates_analytic():
    n_t, held = 3, 2
    powers = polynomial_powers(12, 2)
    P = rigid_body_pattern(powers, n_t, held)
    C = np.linspace(0.5, 0.9, 9)
    Xi = P * C
    # Residual on a rigid-body feature of x0's row: +0.06 on vx moves the input estimate by
    # 0.06, the pattern estimate by 0.06/3 and leaves the bilinear one alone.
    Xi[feature_index(powers, {9: 1}), 0] += 0.06
    rng = np.random.default_rng(1)
    y, u = rng.normal(size=(30, 9)), rng.normal(size=(30, 3))
    rb = extract_rigid_body(Xi, powers, n_t, held, y, u, theta(np.hstack([y, u]), powers) @ Xi)
    est = rb.C_estimates
    assert est["input"][0] == pytest.approx(C[0] + 0.06)
    assert est["bilinear"][0] == pytest.approx(C[0])
    assert est["pattern"][0] == pytest.approx(C[0] + 0.02)
    assert np.allclose(est["pattern"][1:], C[1:])
    # θ rows and the held terminal's rows have no bilinear pair.
    assert np.isnan(est["bilinear"][[2, 5, 6, 7, 8]]).all()
    assert np.allclose(rb.Xi_res[P == 0], 0) and rb.n_res_terms == 0


def test_projection_estimate_sees_through_a_substitute_feature():
    # θ0 ≡ 2 in the data, so 0.5·C·θ0·vx carries the same rate as C·vx: the coefficient
    # estimates of x1's row lose the input term, the projection of the rates does not.
    n_t, held, c = 3, 0, 0.8
    powers = polynomial_powers(12, 2)
    P = rigid_body_pattern(powers, n_t, held)
    Xi = P * c
    vx, th0vx = feature_index(powers, {9: 1}), feature_index(powers, {2: 1, 9: 1})
    Xi[vx, 3], Xi[th0vx, 3] = 0.0, 0.5 * c
    rng = np.random.default_rng(6)
    y, u = rng.normal(size=(200, 9)), rng.normal(size=(200, 3))
    y[:, 2] = 2.0
    ydot = theta(np.hstack([y, u]), powers) @ Xi
    rb = extract_rigid_body(Xi, powers, n_t, held, y, u, ydot)
    assert rb.C_estimates["input"][3] == 0.0
    assert rb.C_estimates["pattern"][3] == pytest.approx(2 * c / 3)
    assert rb.C_estimates["projection"][3] == pytest.approx(c, rel=1e-12)
    assert np.allclose(rb.C_estimates["projection"], rb.C_estimates["projection"][3])


def test_degree_one_reports_no_bilinear_estimate():
    powers = polynomial_powers(12, 1)
    P = rigid_body_pattern(powers, 3, 0)
    assert np.count_nonzero(P) == 9  # only vx, vy, wz, one per output
    Xi = 0.8 * P
    rng = np.random.default_rng(2)
    y, u = rng.normal(size=(30, 9)), rng.normal(size=(30, 3))
    ydot = rigid_body_rates(y, u, 0)
    rb = extract_rigid_body(Xi, powers, 3, 0, y, u, ydot)
    assert np.isnan(rb.C_estimates["bilinear"]).all()
    assert np.allclose(rb.C, 0.8) and np.allclose(rb.C_estimates["input"], 0.8)
    assert rb.r2_trans == 1.0 and rb.r2_rot == 1.0  # R² is of f_rb itself, any library


# ----------------------------------------------------------------------------- optimizers
def test_compress_keeps_sufficient_statistics():
    rng = np.random.default_rng(3)
    x, y = rng.normal(size=(500, 12)), rng.normal(size=(500, 4))
    xs, ys = compress(x, y)
    assert xs.shape == (16, 12) and ys.shape == (16, 4)
    assert np.allclose(xs.T @ xs, x.T @ x) and np.allclose(xs.T @ ys, x.T @ y)
    assert np.allclose(ys.T @ ys, y.T @ y)


def test_stlasso_orthogonal_design_is_soft_then_hard_threshold():
    # With orthonormal columns the Lasso decouples: w = sign(b) max(|b| - lam/2, 0), b = Xᵀy;
    # the threshold then drops |w| < T, and the next round on the support changes nothing.
    rng = np.random.default_rng(4)
    X = np.linalg.qr(rng.normal(size=(200, 10)))[0]
    b = np.array([2.0, -1.5, 0.9, -0.6, 0.45, 0.3, -0.2, 0.1, 0.05, -0.02])
    y = X @ b
    lam, T = 0.3, 0.4
    soft = np.sign(b) * np.maximum(np.abs(b) - lam / 2, 0)
    want = np.where(np.abs(soft) >= T, soft, 0.0)
    opt = STLasso(lam=lam, threshold=T).fit(X, y[:, None])
    assert np.allclose(opt.coef_[0], want, rtol=0, atol=1e-12)
    assert opt.n_inexact_ == 0


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31), log_lam=st.floats(-3, 1.5))
def test_lasso_meets_the_optimality_conditions(seed, log_lam):
    rng = np.random.default_rng(seed)
    # A collinear design (the SINDy libraries are): column 5 is nearly column 0.
    x = rng.normal(size=(40, 8))
    x[:, 5] = x[:, 0] + 1e-4 * rng.normal(size=40)
    y = x @ rng.normal(size=8) + 0.1 * rng.normal(size=40)
    lam = 10.0**log_lam
    w, exact = lasso(x, y, lam)
    assert exact
    g = -2 * x.T @ (y - x @ w)
    on = w != 0
    assert np.allclose(g[on], -lam * np.sign(w[on]), rtol=0, atol=1e-6 * max(lam, 1))
    assert np.all(np.abs(g[~on]) <= lam * (1 + 1e-6) + 1e-9)


def test_one_step_errors_analytic():
    # Held terminal 2 of 3 carries huge errors that must be ignored.
    n_t, held, dt = 3, 2, 0.1
    y = np.zeros((2, 5, 9))
    v = np.zeros(9)
    v[[0, 1, 2]] = [3.0, 4.0, 0.5]     # terminal 0: |dp| = 0.5 m, dθ = 0.05 rad
    v[[3, 4, 5]] = [0.0, 1.0, -1.0]    # terminal 1: 0.1 m, 0.1 rad
    v[[6, 7, 8]] = [1e3, 1e3, 1e3]     # held
    trans, rot = one_step_errors(y, np.broadcast_to(v, y.shape), dt, n_t, held)
    assert trans == pytest.approx((0.5 + 0.1) / 2)
    assert rot == pytest.approx((0.05 + 0.1) / 2)


# ----------------------------------------------------------------------------- model
def _rigid_model(held: int = 0, c: float = 1.0) -> SindyModel:
    powers = polynomial_powers(12, 2)
    P = rigid_body_pattern(powers, 3, held)
    return SindyModel(Xi=c * P, powers=powers, output_names=tuple(NAMES3[:9]),
                      input_names=("vx", "vy", "wz"), held_terminal=held, dt=0.05,
                      info={"degree": 2})


def test_predict_ydot_shapes_and_values():
    model = _rigid_model(held=1)
    rng = np.random.default_rng(5)
    y, u = rng.normal(size=(4, 7, 9)), rng.normal(size=(4, 7, 3))
    out = model.predict_ydot(y, u)
    assert out.shape == (4, 7, 9)
    assert np.allclose(out, rigid_body_rates(y, u, 1), atol=1e-14)
    assert model.predict_ydot(y[0, 0], u[0]).shape == (7, 9)  # broadcasting over u


def test_rollout_is_euler_and_stops_at_divergence():
    model = _rigid_model()
    y0 = np.array([0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.3, 0.0])
    u = np.tile([0.1, 0.0, 0.2], (3, 1))
    out = model.rollout(y0, u)
    y1 = y0 + 0.05 * rigid_body_rates(y0, u[0], 0)
    assert np.allclose(out[1], y1) and np.allclose(out[2], y1 + 0.05 *
                                                   rigid_body_rates(y1, u[1], 0))
    bad = SindyModel(Xi=np.full_like(model.Xi, 1e200), powers=model.powers,
                     output_names=model.output_names, input_names=model.input_names,
                     held_terminal=0, dt=0.05)
    out = bad.rollout(np.ones(9), np.ones((6, 3)))
    assert np.isfinite(out[0]).all() and np.isnan(out[-1]).all()


def test_save_load_roundtrip_and_refusals(tmp_path):
    model = _rigid_model(held=2, c=0.7)
    model.save(tmp_path / "sindy" / "model.json")
    for where in (tmp_path / "sindy", tmp_path / "sindy" / "model.json"):
        loaded = load_model(where)
        assert np.array_equal(loaded.Xi, model.Xi) and loaded.held_terminal == 2
        assert loaded.feature_names == model.feature_names
    with pytest.raises(MissingArtifactError, match="dlonid fit-sindy"):
        load_model(tmp_path / "nothing")
    d = json.loads((tmp_path / "sindy" / "model.json").read_text())
    d["schema_version"] = "2.0"
    (tmp_path / "v2.json").write_text(json.dumps(d))
    with pytest.raises(DataError, match="version 2.0"):
        load_model(tmp_path / "v2.json")
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(DataError, match="re-fit"):
        load_model(tmp_path / "junk.json")


@settings(max_examples=60, deadline=None)
@given(st.integers(2, 60), st.integers(1, 5), st.integers(0, 2**31 - 1))
def test_r2_per_output_is_the_per_column_formula_exactly(n, cols, seed):
    """scikit-learn's r2_score computes the same per-column R² to the last bit as the formula
    the stage used before (so no number changed), constant columns included."""
    rng = np.random.default_rng(seed)
    t = rng.normal(size=(n, cols)) * rng.uniform(1e-6, 1e3)
    p = t + rng.normal(size=t.shape) * rng.uniform(1e-6, 1.0)
    t[:, 0] = 2.0
    ss_res = ((t - p) ** 2).sum(axis=0)
    ss_tot = ((t - t.mean(axis=0)) ** 2).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        want = 1.0 - ss_res / ss_tot
    assert np.array_equal(r2_per_output(t, p), want, equal_nan=True)
    assert np.isnan(r2_per_output(t[:1], p[:1])).all()
