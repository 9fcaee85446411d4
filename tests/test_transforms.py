"""Quaternion/matrix conversions and rigid inverses."""

import numpy as np
import pytest

from ecgrasp.transforms import (
    apply_transform,
    invert_transform,
    make_transform,
    matrix_to_quaternion,
    quaternion_to_matrix,
    rotation_z,
)


def _random_rotation(rng):
    q = rng.normal(size=4)
    return quaternion_to_matrix(*q)


def test_quaternion_round_trip_on_random_rotations():
    rng = np.random.default_rng(0)
    for _ in range(200):
        R = _random_rotation(rng)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(quaternion_to_matrix(*matrix_to_quaternion(R)), R, atol=1e-9)


def test_inverse_and_apply():
    rng = np.random.default_rng(1)
    T = make_transform(_random_rotation(rng), rng.normal(size=3) * 5)
    pts = rng.normal(size=(10, 3)) + 100.0
    back = apply_transform(invert_transform(T), apply_transform(T, pts))
    np.testing.assert_allclose(back, pts, atol=1e-9)
    np.testing.assert_allclose(rotation_z(np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_zero_quaternion_is_rejected():
    with pytest.raises(ValueError, match="zero or non-finite norm"):
        quaternion_to_matrix(0, 0, 0, 0)
