"""SE(2) helpers against analytic values and as a group (hypothesis)."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from dlonid.se2 import compose, inverse, relative, wrap_angle

angles = st.floats(-20.0, 20.0, allow_nan=False)
coords = st.floats(-5.0, 5.0, allow_nan=False)
poses = st.tuples(coords, coords, angles).map(np.array)


def test_wrap_angle_analytic():
    np.testing.assert_allclose(wrap_angle([0.0, np.pi, -np.pi, 3 * np.pi, 2 * np.pi + 0.1]),
                               [0.0, np.pi, np.pi, np.pi, 0.1], atol=1e-12)


def test_compose_analytic():
    a = np.array([1.0, 2.0, np.pi / 2])
    b = np.array([1.0, 0.0, 0.3])
    np.testing.assert_allclose(compose(a, b), [1.0, 3.0, np.pi / 2 + 0.3], atol=1e-12)


def test_relative_analytic():
    a = np.array([1.0, 1.0, np.pi])
    b = np.array([0.0, 1.0, np.pi])
    np.testing.assert_allclose(relative(a, b), [1.0, 0.0, 0.0], atol=1e-12)


@given(poses)
def test_inverse_is_inverse(a):
    e = compose(inverse(a), a)
    np.testing.assert_allclose(e[:2], 0.0, atol=1e-9)
    assert abs(wrap_angle(e[2])) < 1e-9


@given(poses, poses)
def test_relative_then_compose_roundtrip(a, b):
    back = compose(a, relative(a, b))
    np.testing.assert_allclose(back[:2], b[:2], atol=1e-9)
    assert abs(wrap_angle(back[2] - b[2])) < 1e-9


@given(angles)
def test_wrap_range(a):
    w = float(wrap_angle(a))
    assert -np.pi < w <= np.pi
    assert abs(np.sin(w) - np.sin(a)) < 1e-9 and abs(np.cos(w) - np.cos(a)) < 1e-9
