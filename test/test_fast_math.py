"""The hand-written per-step helpers agree with the libraries they stand in for (scipy, numpy)."""
import numpy as np
from scipy.spatial.transform import Rotation

from cinecopter_ros.quaternion import matrix_from_xyzw, xyzw_from_matrix
from cinecopter_ros.vec3 import all_finite, cross3


def test_quaternion_conversions_match_scipy_on_random_and_half_turn_rotations():
    rotations = list(Rotation.random(2000, random_state=7))
    rotations += [Rotation.from_rotvec(np.pi * a) for a in np.eye(3)]  # w = 0: the pivot cases of Shepperd
    rotations += [Rotation.from_rotvec(np.pi * np.array([1.0, 1.0, 0.0]) / np.sqrt(2))]
    for r in rotations:
        R = r.as_matrix()
        q = xyzw_from_matrix(R)
        assert abs(np.linalg.norm(q) - 1.0) < 1e-12 and q[3] >= 0.0
        assert np.abs(Rotation.from_quat(q).as_matrix() - R).max() < 1e-12
        assert np.abs(matrix_from_xyzw(r.as_quat()) - R).max() < 1e-12
    # a message quaternion that is not exactly unit is normalised, as scipy does
    q = np.array([0.1, -0.2, 0.3, 0.9]) * 3.0
    assert np.abs(matrix_from_xyzw(q) - Rotation.from_quat(q).as_matrix()).max() < 1e-12


def test_quaternion_without_direction_is_refused():
    import pytest
    with pytest.raises(ValueError, match="no direction"):
        matrix_from_xyzw([0.0, 0.0, 0.0, 0.0])


def test_cross3_and_all_finite_match_numpy():
    rng = np.random.default_rng(3)
    for _ in range(200):
        a, b = rng.normal(size=3), rng.normal(size=3)
        assert np.allclose(cross3(a, b), np.cross(a, b), atol=1e-15)
    assert all_finite(np.ones(4)) and not all_finite(np.array([1.0, np.nan])) and not all_finite([np.inf])
