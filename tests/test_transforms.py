"""Section 2.1: skew map, SE(3)/SE(2), and the twist/wrench transforms (2.1-13), (2.1-18)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from planner.transforms import (
    planar_rotation,
    planar_twist_transform,
    planar_wrench_transform,
    rotation_about,
    se2,
    se3,
    se3_inverse,
    skew,
    twist_transform,
    unskew,
    wrench_transform,
)
from tests.conftest import rotations, vectors3


@given(vectors3, vectors3)
def test_skew_is_the_cross_product_2_1_8(w, f):
    assert np.allclose(skew(w) @ f, np.cross(w, f))
    assert np.allclose(skew(w), -skew(w).T)
    assert np.allclose(unskew(skew(w)), w)


@given(rotations(), vectors3)
def test_skew_conjugation_2_1_9(R, w):
    assert np.allclose(R @ skew(w) @ R.T, skew(R @ w), atol=1e-9)


@given(rotations())
def test_rotation_about_is_in_SO3(R):
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)


def test_rotation_about_closed_form_and_errors():
    assert np.allclose(rotation_about([0, 0, 2.0], np.pi / 2), [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
    with pytest.raises(ValueError, match="axis must be non-zero"):
        rotation_about([0, 0, 0], 1.0)
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\)"):
        skew([1.0, 2.0])


@given(rotations(), vectors3, rotations(), vectors3)
def test_se3_composition_and_inverse_2_1_3(R1, p1, R2, p2):
    g12, g23 = se3(R1, p1), se3(R2, p2)
    g13 = g12 @ g23
    assert np.allclose(g13[:3, :3], R1 @ R2)
    assert np.allclose(g13[:3, 3], R1 @ p2 + p1)  # (2.1-14)
    assert np.allclose(se3_inverse(g12) @ g12, np.eye(4), atol=1e-9)


@given(rotations(), vectors3, vectors3, vectors3)
def test_virtual_work_is_frame_independent_2_1_17(R, p, f, m):
    """(2.1-18) is the dual of (2.1-13): the power of a wrench on a twist does not depend
    on the frame both are written in."""
    wrench3 = np.concatenate([f, m])
    twist2 = np.concatenate([m, f])[::-1]  # any twist
    assert np.isclose(
        (wrench_transform(R, p) @ wrench3) @ twist2,
        wrench3 @ (twist_transform(R, p) @ twist2),
        rtol=1e-9,
        atol=1e-9,
    )


def test_twist_transform_matches_differentiated_motion_2_1_13(rng):
    """Differentiate g13(t) = g12(t) g23 numerically and compare body twists."""
    from tests.conftest import random_rotation

    R23, r23 = random_rotation(rng), rng.normal(size=3)
    axis, v = rng.normal(size=3), rng.normal(size=3)

    def g12(t):
        return se3(
            rotation_about(axis, 0.7 * t) @ random_rotation(np.random.default_rng(1)),
            v * t + np.sin(t),
        )

    def body_twist(g, t, h=1e-6):
        gdot = (g(t + h) - g(t - h)) / (2 * h)
        xi = se3_inverse(g(t)) @ gdot  # (2.1-10)
        return np.concatenate([xi[:3, 3], unskew(xi[:3, :3])])

    g23 = se3(R23, r23)
    twist12 = body_twist(g12, 0.3)
    twist13 = body_twist(lambda t: g12(t) @ g23, 0.3)
    assert np.allclose(twist_transform(R23, r23) @ twist12, twist13, atol=1e-7)


@given(st.floats(-np.pi, np.pi), st.floats(-5, 5), st.floats(-5, 5))
def test_planar_transforms_are_the_spatial_ones_restricted(theta, x, y):
    R2, p2 = planar_rotation(theta), np.array([x, y])
    R3, p3 = rotation_about([0, 0, 1.0], theta), np.array([x, y, 0.0])
    rows = [0, 1, 5]  # (f_x, f_y, m_z)
    assert np.allclose(
        planar_wrench_transform(R2, p2), wrench_transform(R3, p3)[np.ix_(rows, rows)]
    )
    assert np.allclose(planar_twist_transform(R2, p2), twist_transform(R3, p3)[np.ix_(rows, rows)])
    g = se2(theta, p2)
    assert np.allclose(g[:2, :2], R2) and np.allclose(g[:2, 2], p2)


def test_transforms_broadcast_over_batches(rng):
    from tests.conftest import random_rotation

    R = np.stack([random_rotation(rng) for _ in range(5)])
    p = rng.normal(size=(5, 3))
    T = wrench_transform(R, p)
    assert T.shape == (5, 6, 6)
    for i in range(5):
        assert np.allclose(T[i], wrench_transform(R[i], p[i]))


def test_cross_is_numpys_cross_to_the_bit_and_s_a_b():
    """planner.transforms.cross: the same bits as numpy.cross, broadcast over leading axes,
    and a x b = S(a) b (2.1-8)."""
    from planner.transforms import cross, skew

    rng = np.random.default_rng(7)
    a, b = rng.normal(size=(4, 5, 3)), rng.normal(size=(5, 3))
    assert np.array_equal(cross(a, b), np.cross(a, b))
    assert np.array_equal(cross(b[0], a), np.cross(b[0], a))
    np.testing.assert_allclose(cross(a, b), np.einsum("...ij,...j->...i", skew(a), b), atol=1e-15)
