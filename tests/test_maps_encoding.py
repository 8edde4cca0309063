"""y_rel encoding (docs/methods.md#output-maps) and Table I metrics: analytic cases and properties
(hypothesis)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dlonid.dataset import output_names
from dlonid.errors import DataError
from dlonid.maps.encoding import (
    decode,
    decode_outputs,
    encode,
    encoded_names,
    free_terminals,
    joint_angles,
    relative_poses,
)
from dlonid.maps.metrics import joint_error_summary, joint_errors, pose_error_summary, pose_errors
from dlonid.se2 import wrap_angle

coords = st.floats(-3.0, 3.0, allow_nan=False)
angles = st.floats(-20.0, 20.0, allow_nan=False)


@st.composite
def outputs(draw):
    """(y (k, 3 n_t), held terminal) for 2..5 terminals and any held terminal."""
    n_t = draw(st.integers(2, 5))
    k = draw(st.integers(1, 3))
    flat = draw(st.lists(st.tuples(coords, coords, angles), min_size=n_t * k, max_size=n_t * k))
    return np.array(flat, dtype=float).reshape(k, 3 * n_t), draw(st.integers(0, n_t - 1))


def test_encode_analytic():
    # held at (1, 1, pi); terminal 1 one metre behind it in x; terminal 2 one metre above it
    y = np.array([1.0, 1.0, np.pi, 0.0, 1.0, np.pi, 1.0, 2.0, 1.5 * np.pi])
    np.testing.assert_allclose(encode(y, 0), [1, 0, 0, 1, 0, -1, 1, 0], atol=1e-12)


def test_encode_other_held_terminal_orders_free_terminals():
    y = np.array([2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 3.0, np.pi / 2])  # held: terminal 1
    np.testing.assert_allclose(encode(y, 1), [2, 0, 0, 1, 0, 3, 1, 0], atol=1e-12)
    assert free_terminals(3, 1) == (0, 2)
    assert encoded_names(output_names(3), 1) == (
        "x0_rel", "y0_rel", "sin_theta0_rel", "cos_theta0_rel",
        "x2_rel", "y2_rel", "sin_theta2_rel", "cos_theta2_rel")


def test_relative_poses_ignores_sin_cos_scale():
    rel = relative_poses(np.array([0.1, 0.2, 3.0 * np.sin(2.5), 3.0 * np.cos(2.5)]))
    np.testing.assert_allclose(rel, [[0.1, 0.2, 2.5]], atol=1e-12)


@given(outputs())
def test_decode_inverts_encode(case):
    y, held = case
    n_t = y.shape[1] // 3
    p = y.reshape(-1, n_t, 3)
    back = decode(encode(y, held), p[:, held])
    free = list(free_terminals(n_t, held))
    np.testing.assert_allclose(back[..., :2], p[:, free, :2], atol=1e-9)
    assert np.all(np.abs(wrap_angle(back[..., 2] - p[:, free, 2])) < 1e-9)
    full = decode_outputs(encode(y, held), p[:, held], held).reshape(-1, n_t, 3)
    np.testing.assert_allclose(full[..., :2], p[..., :2], atol=1e-9)


@given(outputs(), st.tuples(coords, coords, angles))
def test_encoding_is_invariant_to_moving_the_whole_dlon(case, g):
    # y_rel describes shape only: a rigid motion of everything leaves it unchanged
    from dlonid.se2 import compose

    y, held = case
    moved = compose(np.array(g), y.reshape(y.shape[0], -1, 3)).reshape(y.shape)
    np.testing.assert_allclose(encode(moved, held), encode(y, held), atol=1e-9)


def test_encoding_refuses_bad_widths():
    with pytest.raises(DataError):
        encode(np.zeros(8), 0)
    with pytest.raises(DataError):
        relative_poses(np.zeros(6))
    with pytest.raises(DataError):
        free_terminals(3, 3)
    with pytest.raises(DataError):
        joint_angles(np.zeros((2, 3)), ("x0", "y0", "theta0"))


def test_joint_angles_drop_the_held_pose():
    q, names = joint_angles(np.arange(10.0).reshape(2, 5), ("x0", "y0", "theta0", "q1", "q2"))
    np.testing.assert_array_equal(q, [[3, 4], [8, 9]])
    assert names == ("q1", "q2")


# ----------------------------------------------------------------------------- metrics
def sc(x, y, th):
    return [x, y, np.sin(th), np.cos(th)]


def test_translational_error_is_euclidean():
    trans, rot = pose_errors(np.array(sc(0.003, 0.004, 0.2) + sc(1, 1, 0)),
                             np.array(sc(0.0, 0.0, 0.2) + sc(1, 1, 0)))
    np.testing.assert_allclose(trans, [0.005, 0.0], atol=1e-12)
    np.testing.assert_allclose(rot, [0.0, 0.0], atol=1e-12)


def test_rotational_error_wraps():
    # across the +-pi seam the error is 0.02 rad, not 2 pi - 0.02
    _, rot = pose_errors(np.array(sc(0, 0, -np.pi + 0.01)), np.array(sc(0, 0, np.pi - 0.01)))
    np.testing.assert_allclose(rot, [0.02], atol=1e-9)
    np.testing.assert_allclose(joint_errors([np.pi - 0.01, 0.3], [-np.pi + 0.01, 0.1]),
                               [0.02, 0.2], atol=1e-9)


def test_summaries_average_over_samples_and_terminals():
    pred = np.array([sc(0.01, 0, 0) + sc(0, 0, 0.1), sc(0.03, 0, 0) + sc(0, 0, 0.3)])
    true = np.array([sc(0, 0, 0) + sc(0, 0, 0), sc(0, 0, 0) + sc(0, 0, 0)])
    s = pose_error_summary(pred, true)
    np.testing.assert_allclose(s["trans_err_m"], 0.01, atol=1e-12)
    np.testing.assert_allclose(s["rot_err_rad"], 0.1, atol=1e-12)
    np.testing.assert_allclose(s["trans_err_per_terminal_m"], [0.02, 0.0], atol=1e-12)
    np.testing.assert_allclose(s["rot_err_per_terminal_rad"], [0.0, 0.2], atol=1e-12)
    j = joint_error_summary([[0.1, -0.3]], [[0.0, 0.0]])
    np.testing.assert_allclose([j["rot_err_rad"], j["rot_err_worst_joint_rad"]], [0.2, 0.3])


@given(st.floats(-3, 3), st.floats(-3, 3), st.floats(0.01, 100.0))
def test_rotational_error_in_range_and_scale_free(a, b, scale):
    pred = np.array([0, 0, scale * np.sin(a), scale * np.cos(a)])
    _, rot = pose_errors(pred, np.array(sc(0, 0, b)))
    assert 0.0 <= rot[0] <= np.pi + 1e-12
    assert abs(rot[0] - abs(float(wrap_angle(a - b)))) < 1e-9
