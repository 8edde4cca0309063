"""The output-dynamics model library: B_rb, least squares, composite, adapters
(docs/methods.md#models)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dlonid.models import (
    B_rb,
    B_rb_casadi,
    CompositeModel,
    LeastSquaresModel,
    PredictYdotModel,
    RigidBodyModel,
    check_roles,
    fit_B_ls,
)
from dlonid.se2 import compose


# ----------------------------------------------------------------------------- B_rb
def test_B_rb_hand_computed_three_terminals_held_0():
    # terminals at (1, 2), (4, 6), (-1, 0.5); held 0
    y = np.array([1.0, 2.0, 0.3, 4.0, 6.0, -1.0, -1.0, 0.5, 2.0])
    B = B_rb(y, held=0)
    expect = np.array([
        [1, 0, 0], [0, 1, 0], [0, 0, 1],                      # held: identity
        [1, 0, 2.0 - 6.0], [0, 1, 4.0 - 1.0], [0, 0, 1],       # [[1,0,yh-yt],[0,1,xt-xh]]
        [1, 0, 2.0 - 0.5], [0, 1, -1.0 - 1.0], [0, 0, 1],
    ], dtype=float)
    np.testing.assert_array_equal(B, expect)


def test_B_rb_held_1_mated_2_of_four():
    y = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 2.0, 0.0, 0.0, 0.0, -3.0, 1.0])
    B = B_rb(y, held=1, mated=(2,), n_terminals=4)
    np.testing.assert_array_equal(B[0:3], [[1, 0, 1.0], [0, 1, -1.0], [0, 0, 1]])
    np.testing.assert_array_equal(B[3:6], np.eye(3))
    np.testing.assert_array_equal(B[6:9], np.zeros((3, 3)))
    np.testing.assert_array_equal(B[9:12], [[1, 0, 4.0], [0, 1, -1.0], [0, 0, 1]])
    # a translation moves every non-mated terminal by u, a mated one not at all
    u = np.array([0.1, -0.2, 0.0])
    ydot = B @ u
    np.testing.assert_allclose(ydot.reshape(4, 3)[:, :2], [[0.1, -0.2], [0.1, -0.2], [0, 0],
                                                           [0.1, -0.2]])


def test_B_rb_batched_matches_single():
    rng = np.random.default_rng(0)
    Y = rng.normal(size=(4, 5, 9))
    B = B_rb(Y, held=2)
    assert B.shape == (4, 5, 9, 3)
    np.testing.assert_array_equal(B[3, 1], B_rb(Y[3, 1], held=2))


def test_B_rb_rejects_bad_shapes_and_roles():
    with pytest.raises(ValueError, match="3 per terminal"):
        B_rb(np.zeros(8), held=0)
    with pytest.raises(ValueError, match="n_terminals"):
        B_rb(np.zeros(9), held=0, n_terminals=4)
    with pytest.raises(ValueError, match="not a terminal"):
        B_rb(np.zeros(9), held=3)
    with pytest.raises(ValueError, match="both held and mated"):
        B_rb(np.zeros(9), held=1, mated=(1,))
    with pytest.raises(ValueError, match="mated terminals"):
        check_roles(3, 0, (5,))


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 5).flatmap(lambda n: st.tuples(
    st.just(n), st.integers(0, n - 1), st.sets(st.integers(0, n - 1)),
    st.lists(st.floats(-2, 2), min_size=3 * n, max_size=3 * n))))
def test_B_rb_casadi_equals_numpy(case):
    n, held, mated, y = case
    mated = mated - {held}
    y = np.array(y)
    s = ca.SX.sym("y", 3 * n)
    f = ca.Function("B", [s], [B_rb_casadi(s, held, mated)])
    np.testing.assert_allclose(np.array(f(y)), B_rb(y, held, mated), atol=0)
    mx = ca.MX.sym("y", 3 * n)
    g = ca.Function("B", [mx], [B_rb_casadi(mx, held, mated)])
    np.testing.assert_allclose(np.array(g(y)), B_rb(y, held, mated), atol=0)


def test_B_rb_casadi_is_sparse():
    B = B_rb_casadi(ca.SX.sym("y", 9), held=0, mated=(2,))
    assert B.nnz() == 3 + 5  # held identity + one free block (3 ones, 2 lever terms)


# ----------------------------------------------------------------------------- rigid DLON
def _rigid_trajectory(offsets, rho0, u, t):
    """A rigid body: held pose rho_h(t) under constant world-frame u, terminal i at the fixed
    body-frame offset offsets[i] (offset 0 for the held one)."""
    rho_h = rho0 + t[:, None] * u
    return np.concatenate([compose(rho_h, o) for o in offsets], axis=-1)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3),
       st.lists(st.floats(-0.7, 0.7), min_size=6, max_size=6),
       st.integers(0, 2))
def test_rigid_dlon_velocities_are_predicted_exactly(u, offs, held):
    u = np.array(u)
    o = np.array(offs).reshape(2, 3)
    offsets = [np.zeros(3), o[0], o[1]]
    offsets[0], offsets[held] = offsets[held], offsets[0]  # the held one has offset 0
    rho0 = np.array([0.1, -0.2, 0.4])
    t = np.linspace(0, 3, 7)
    y = _rigid_trajectory(offsets, rho0, u, t)
    h = 1e-6  # analytic derivative by a central difference of the exact trajectory
    ydot = (_rigid_trajectory(offsets, rho0, u, t + h)
            - _rigid_trajectory(offsets, rho0, u, t - h)) / (2 * h)
    model = RigidBodyModel(3, held)
    np.testing.assert_allclose(model.predict_ydot(y, np.broadcast_to(u, (7, 3))), ydot,
                               atol=1e-8)


def test_rigid_dlon_euler_rollout_converges_first_order():
    u = np.array([0.03, -0.02, 0.25])
    offsets = [np.zeros(3), np.array([0.5, 0.1, 0.3]), np.array([-0.2, 0.35, -1.0])]
    rho0 = np.array([0.0, 0.0, 0.5])
    model = RigidBodyModel(3, 0)
    errs = []
    for n in (150, 300, 600):
        dt = 5.0 / n
        y = _rigid_trajectory(offsets, rho0, u, np.array([0.0]))[0]
        for _ in range(n):
            y = model.step(y, u, dt)
        errs.append(np.abs(y - _rigid_trajectory(offsets, rho0, u, np.array([5.0]))[0]).max())
    # zero-order-hold Euler: the error halves with the step (first order), and is small
    assert errs[0] < 5e-3
    np.testing.assert_allclose(errs[0] / errs[1], 2.0, rtol=0.05)
    np.testing.assert_allclose(errs[1] / errs[2], 2.0, rtol=0.05)


# ----------------------------------------------------------------------------- least squares
def test_ls_recovers_B_with_exciting_inputs():
    rng = np.random.default_rng(1)
    B_true = rng.normal(size=(9, 3))
    U = rng.uniform(-1, 1, size=(30, 3))
    ls = LeastSquaresModel(3, 0, N_e=30, known_rows=False).fit(U @ B_true.T, U)
    np.testing.assert_allclose(ls.B_ls_, B_true, atol=1e-12)
    assert ls.n_samples_ == 30


@pytest.mark.parametrize("n", [0, 1, 2])
def test_ls_few_samples_is_minimum_norm(n):
    rng = np.random.default_rng(2)
    U = rng.uniform(-1, 1, size=(n, 3))
    Ydot = rng.normal(size=(n, 9))
    ls = LeastSquaresModel(3, 0, N_e=30, known_rows=False).fit(Ydot, U)
    B = ls.B_ls_
    assert np.all(np.isfinite(B))
    if n == 0:
        np.testing.assert_array_equal(B, 0.0)
        return
    np.testing.assert_allclose(B @ U.T, Ydot.T, atol=1e-12)       # interpolates the samples
    np.testing.assert_allclose(B, Ydot.T @ np.linalg.pinv(U.T), atol=1e-12)
    null = np.linalg.svd(U)[2][n:]                                  # unexcited directions
    np.testing.assert_allclose(B @ null.T, 0.0, atol=1e-12)


def test_ls_rank_deficient_constant_u():
    # the dataset's case: u constant over the window, U has rank 1
    rng = np.random.default_rng(3)
    u = np.array([0.03, -0.04, 0.2])
    Ydot = rng.normal(size=(30, 9))
    ls = LeastSquaresModel(3, 0, N_e=30, known_rows=False).fit(Ydot, np.tile(u, (30, 1)))
    np.testing.assert_allclose(ls.B_ls_ @ u, Ydot.mean(axis=0), atol=1e-12)
    v = np.cross(u, [1.0, 0.0, 0.0])
    np.testing.assert_allclose(ls.B_ls_ @ v, 0.0, atol=1e-12)


def test_ls_near_rank_deficient_is_cut_off():
    # a 1e-9 wobble in a second direction must not blow B up (rcond drops it)
    u = np.array([0.03, -0.04, 0.2])
    U = np.tile(u, (30, 1))
    U[::2, 0] += 1e-9
    Ydot = np.random.default_rng(4).normal(size=(30, 9))
    B = fit_B_ls(Ydot, U)
    assert np.abs(B).max() < 10 * np.abs(Ydot).max() / np.linalg.norm(u)
    assert np.abs(fit_B_ls(Ydot, U, rcond=0.0)).max() > 1e3  # without the cut-off it does


def test_ls_ridge_is_defined_and_shrinks():
    u = np.array([0.03, -0.04, 0.2])
    ydot = np.arange(9.0)
    U, Ydot = np.tile(u, (5, 1)), np.tile(ydot, (5, 1))
    lam = 0.01
    B = fit_B_ls(Ydot, U, lam=lam)
    # constant u: B u = ydot |u|^2 / (|u|^2 + lam), orthogonal directions 0
    np.testing.assert_allclose(B @ u, ydot * (u @ u) / (u @ u + lam), rtol=1e-12)
    np.testing.assert_allclose(B @ np.cross(u, [0, 0, 1.0]), 0.0, atol=1e-12)
    # one sample, and no sample, are fine; lam -> 0 gives the minimum-norm solution
    assert np.all(np.isfinite(fit_B_ls(Ydot[:1], U[:1], lam=lam)))
    np.testing.assert_array_equal(fit_B_ls(np.zeros((0, 9)), np.zeros((0, 3)), lam=lam), 0.0)
    np.testing.assert_allclose(fit_B_ls(Ydot, U, lam=1e-8), fit_B_ls(Ydot, U), rtol=1e-5, atol=1e-9)


def test_ls_ring_buffer_keeps_last_N_e():
    rng = np.random.default_rng(5)
    U, Ydot = rng.uniform(-1, 1, (47, 3)), rng.normal(size=(47, 9))
    ls = LeastSquaresModel(3, 0, N_e=10, known_rows=False)
    for yd, u in zip(Ydot, U, strict=True):
        ls.update(yd, u, None)
        _ = ls.B_ls_  # interleaved reads (the MPC reads every step)
    np.testing.assert_allclose(ls.B_ls_, fit_B_ls(Ydot[-10:], U[-10:]), atol=1e-12)
    yb, ub = ls.samples()
    np.testing.assert_array_equal(ub, U[-10:])
    np.testing.assert_array_equal(yb, Ydot[-10:])
    ls.reset()
    assert ls.n_samples_ == 0
    np.testing.assert_array_equal(ls.B_ls_, 0.0)


def test_ls_known_rows_fix_held_and_mated():
    rng = np.random.default_rng(6)
    U, Ydot = rng.uniform(-1, 1, (30, 3)), rng.normal(size=(30, 12))
    ls = LeastSquaresModel(4, 2, mated=(0,), N_e=30).fit(Ydot, U)
    B = ls.B(np.zeros(12))
    np.testing.assert_array_equal(B[6:9], np.eye(3))
    np.testing.assert_array_equal(B[0:3], 0.0)
    np.testing.assert_allclose(B[[3, 4, 5, 9, 10, 11]], fit_B_ls(Ydot, U)[[3, 4, 5, 9, 10, 11]])
    assert ls.B(np.zeros((7, 12))).shape == (7, 12, 3)


def test_ls_rejects_bad_samples():
    ls = LeastSquaresModel(3, 0)
    with pytest.raises(ValueError, match="update needs"):
        ls.update(np.zeros(6), np.zeros(3), None)
    with pytest.raises(ValueError, match="N_e"):
        LeastSquaresModel(3, 0, N_e=0)


# ----------------------------------------------------------------------------- composite
def test_composite_alpha_schedule_and_formula():
    rng = np.random.default_rng(7)
    m = CompositeModel(3, 0, gamma=0.9, N_e=30)
    y = rng.normal(size=9)
    np.testing.assert_array_equal(m.B(y), B_rb(y, 0))  # alpha_0 = 1: the rigid body
    for k in range(1, 41):
        m.update(rng.normal(size=9), rng.uniform(-1, 1, 3), None)
        assert m.alpha_ == pytest.approx(0.9 ** k, rel=1e-12)
    a = 0.9 ** 40
    np.testing.assert_allclose(m.B(y), a * B_rb(y, 0) + (1 - a) * m.ls.B_ls_, atol=1e-15)
    assert m.ls.n_samples_ == 30
    m.decay(3)
    assert m.alpha_ == pytest.approx(0.9 ** 43)


def test_composite_reset_starts_a_new_manipulation():
    rng = np.random.default_rng(8)
    m = CompositeModel(3, 0, gamma=0.5)
    for _ in range(5):
        m.update(rng.normal(size=9), rng.uniform(-1, 1, 3), None)
    m.reset(held=2, mated=(0,))
    assert m.alpha_ == 1.0 and m.ls.n_samples_ == 0
    assert (m.held, m.mated, m.ls.held, m.ls.mated) == (2, {0}, 2, {0})
    y = rng.normal(size=9)
    np.testing.assert_array_equal(m.B(y), B_rb(y, 2, (0,)))
    np.testing.assert_array_equal(m.B(y)[0:3], 0.0)
    np.testing.assert_array_equal(m.B(y)[6:9], np.eye(3))


def test_composite_gamma_one_stays_rigid():
    rng = np.random.default_rng(9)
    m = CompositeModel(3, 1, gamma=1.0)
    for _ in range(50):
        m.update(rng.normal(size=9), rng.uniform(-1, 1, 3), None)
    y = rng.normal(size=9)
    np.testing.assert_array_equal(m.B(y), B_rb(y, 1))


def test_composite_residual_on_rigid_data_is_rigid():
    # ydot = B_rb(y) u exactly: the residual is zero, so B_hat = B_rb at any alpha
    rng = np.random.default_rng(10)
    m = CompositeModel(3, 0, gamma=0.8, form="residual")
    for _ in range(40):
        y, u = rng.normal(size=9), rng.uniform(-1, 1, 3)
        m.update(B_rb(y, 0) @ u, u, y=y)
    y = rng.normal(size=9)
    np.testing.assert_allclose(m.B(y), B_rb(y, 0), atol=1e-12)
    with pytest.raises(ValueError, match="needs y"):
        m.update(np.zeros(9), np.zeros(3), None)


def test_guarded_alpha_follows_the_paper_when_least_squares_predicts_better():
    # ydot = B_true u with a constant B_true the rigid body gets wrong and the least squares
    # fits exactly: E_ls -> 0, so alpha = gamma^k, the paper's rule
    rng = np.random.default_rng(11)
    B_true = np.vstack([np.eye(3), rng.normal(size=(6, 3))])
    m = CompositeModel(3, 0, gamma=0.9, N_e=30, alpha_rule="guarded")
    for k in range(1, 61):
        y, u = rng.normal(size=9), rng.uniform(-1, 1, 3)
        m.update(B_true @ u, u, y=y)
        assert m.alpha_ >= 0.9 ** k - 1e-12 and m.alpha_decay_ == pytest.approx(0.9 ** k)
    # what is left of E_ls is the first samples' (before 4 were buffered), decayed by 0.9^57
    assert m.err_ls_ < 0.01 * m.err_rb_
    w = m.err_ls_ / (m.err_rb_ + m.err_ls_)
    assert m.alpha_ == pytest.approx(max(0.9 ** 60, w)) and m.alpha_ < 0.01


def test_guarded_alpha_keeps_the_rigid_body_while_least_squares_predicts_worse():
    # rigid-body data plus noise in ydot: the rigid body's one-step error is the noise, the
    # least squares' out-of-sample error is larger (it fits the noise), so alpha stays > 1/2
    # while the paper's rule would be gamma^60 = 0.002
    rng = np.random.default_rng(12)
    m = CompositeModel(3, 0, gamma=0.9, N_e=10, alpha_rule="guarded")
    for _ in range(60):
        y, u = rng.normal(size=9), rng.uniform(-1, 1, 3)
        m.update(B_rb(y, 0) @ u + rng.normal(0, 0.3, 9), u, y=y)
    assert m.alpha_decay_ == pytest.approx(0.9 ** 60)
    assert m.err_ls_ > m.err_rb_ and m.alpha_ > 0.5
    m.reset()
    assert m.alpha_ == 1.0 and m.err_rb_ == m.err_ls_ == 0.0
    with pytest.raises(ValueError, match="needs y"):
        m.update(np.zeros(9), np.zeros(3), None)
    with pytest.raises(ValueError, match="guarded"):
        CompositeModel(3, 0, form="residual", alpha_rule="guarded")


def test_composite_casadi_matches_numpy():
    rng = np.random.default_rng(11)
    m = CompositeModel(3, 0, gamma=0.9)
    for _ in range(12):
        m.update(rng.normal(size=9), rng.uniform(-1, 1, 3), None)
    s = ca.SX.sym("y", 9)
    y = rng.normal(size=9)
    f = ca.Function("B", [s], [m.B_casadi(s)])
    np.testing.assert_allclose(np.array(f(y)), m.B(y), atol=1e-12)
    # alpha and B_ls as parameters: p = [alpha, B_ls column by column]
    p = ca.SX.sym("p", m.n_params)
    g = ca.Function("B", [s, p], [m.B_casadi(s, p)])
    np.testing.assert_allclose(np.array(g(y, m.param_vector())), m.B(y), atol=1e-12)
    np.testing.assert_array_equal(m.param_vector()[1:].reshape(3, 9).T, m.ls.B_ls_)


def test_mated_rows_are_zero_for_every_affine_model():
    rng = np.random.default_rng(12)
    y, u = rng.normal(size=(6, 12)), rng.uniform(-1, 1, (6, 3))
    models = [RigidBodyModel(4, 1, (3,)), LeastSquaresModel(4, 1, (3,)),
              CompositeModel(4, 1, (3,)), CompositeModel(4, 1, (3,), form="residual")]
    for m in models:
        for _ in range(10):
            m.update(rng.normal(size=12), rng.uniform(-1, 1, 3), rng.normal(size=12))
        yd = m.predict_ydot(y, u)
        np.testing.assert_array_equal(yd[:, 9:12], 0.0, err_msg=repr(m))
        np.testing.assert_allclose(yd[:, 3:6], u, atol=1e-12, err_msg=repr(m))  # held: u
        np.testing.assert_allclose(m.step(y, u, 0.1), y + 0.1 * yd)
        assert m.free == [0, 2]


# ----------------------------------------------------------------------------- adapter
class _Affine:
    def __init__(self, B0, c):
        self.B0, self.c = B0, c
        self.calls = []

    def predict_ydot(self, y, u):
        self.calls.append(y.shape)
        return 0.1 * y + self.c + u @ self.B0.T


def test_adapter_evaluates_predict_ydot_and_B_of_an_affine_model():
    rng = np.random.default_rng(13)
    f = _Affine(rng.normal(size=(9, 3)), rng.normal(size=9))
    m = PredictYdotModel(f, 3, 0)
    y, u = rng.normal(size=(4, 5, 9)), rng.normal(size=(4, 5, 3))
    np.testing.assert_allclose(m.predict_ydot(y, u), 0.1 * y + f.c + u @ f.B0.T)
    assert all(len(s) == 2 for s in f.calls)  # the wrapped model sees 2-D arrays
    np.testing.assert_allclose(m.B(y[0, 0]), f.B0, atol=1e-12)
    np.testing.assert_allclose(m.step(y, u, 0.5), y + 0.5 * m.predict_ydot(y, u))
    mk = PredictYdotModel(f, 3, 0, mated=(2,), known_rows=True)
    out = mk.predict_ydot(y, u)
    np.testing.assert_allclose(out[..., 0:3], u)
    np.testing.assert_array_equal(out[..., 6:9], 0.0)
    with pytest.raises(TypeError, match="predict_ydot"):
        PredictYdotModel(object(), 3, 0)
