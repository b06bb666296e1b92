"""Attitude fusion (thesis §5.4), methods 1 (projected yaw) and 2 (fixed yaw), in ENU/FLU."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cinecopter_ros import frames
from cinecopter_ros.attitude_fusion import (FIXED_YAW, PROJECTED_YAW, FusionError, fuse_attitude, fused_quaternion,
                                            ground_angle, zyx_angles)

F_NED = np.array([-0.3536, 0.3536, -0.8660])  # notes §4.6 / Fig. 5.6 inputs, psi = 0 (North)


def _thesis_frame(R_enu_flu):
    return frames.attitude_enu_flu_to_ned_frd(Rotation.from_matrix(R_enu_flu)).as_matrix()


def test_worked_example_method_1():
    R = _thesis_frame(fuse_attitude(frames.ned_to_enu(F_NED), frames.yaw_ned_to_enu(0.0), PROJECTED_YAW))
    expected = np.array([[0.9354, 0, 0.3536], [0.1337, 0.9258, -0.3536], [-0.3274, 0.3780, 0.8660]])
    np.testing.assert_allclose(R, expected, atol=1e-4)
    yaw, pitch, roll = np.degrees(zyx_angles(R))
    assert (yaw, pitch, roll) == pytest.approx((8.13, 19.11, 23.58), abs=0.01)  # heading error 8.13 deg
    angle_to_xh = math.degrees(math.acos(R[:, 0] @ np.array([1.0, 0, 0])))
    assert angle_to_xh == pytest.approx(20.71, abs=0.01)
    assert math.degrees(ground_angle(R)) == pytest.approx(30.0, abs=0.01)


def test_worked_example_method_2():
    R = _thesis_frame(fuse_attitude(frames.ned_to_enu(F_NED), frames.yaw_ned_to_enu(0.0), FIXED_YAW))
    yaw, pitch, roll = np.degrees(zyx_angles(R))
    assert (yaw, pitch, roll) == pytest.approx((0.0, 22.21, 20.71), abs=0.01)  # gamma = 22.21 deg, exact heading
    assert math.cos(math.radians(roll)) * math.cos(math.radians(pitch)) == pytest.approx(0.866, abs=1e-3)
    np.testing.assert_allclose(R[:, 2], -F_NED / np.linalg.norm(F_NED), atol=1e-12)  # z_ref = -f/|f| (5.32)


@pytest.mark.parametrize("method", [PROJECTED_YAW, FIXED_YAW])
def test_random_inputs_give_rotations_with_body_z_on_thrust(method):
    rng = np.random.default_rng(5)
    for _ in range(500):
        alpha, beta, psi = rng.uniform(0, 1.3), rng.uniform(-np.pi, np.pi), rng.uniform(-np.pi, np.pi)
        t = np.array([np.sin(alpha) * np.cos(beta), np.sin(alpha) * np.sin(beta), np.cos(alpha)]) * rng.uniform(1, 20)
        R = fuse_attitude(t, psi, method)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(R[:, 2], t / np.linalg.norm(t), atol=1e-12)
        yaw = zyx_angles(R)[0]
        xh = np.array([np.cos(psi), np.sin(psi), 0.0])
        if method == FIXED_YAW:  # Fig. 5.9: the heading is exactly psi
            assert abs((yaw - psi + np.pi) % (2 * np.pi) - np.pi) < 1e-9
        else:  # x_ref is the direction in the plane normal to z closest to x_horiz
            proj = xh - (xh @ R[:, 2]) * R[:, 2]
            np.testing.assert_allclose(R[:, 0], proj / np.linalg.norm(proj), atol=1e-12)


def test_methods_agree_at_level_attitude_and_quaternion_form():
    for m in (PROJECTED_YAW, FIXED_YAW):
        R = fuse_attitude([0, 0, 9.81], 0.7, m)
        np.testing.assert_allclose(R, Rotation.from_euler("z", 0.7).as_matrix(), atol=1e-12)
        q = fused_quaternion([0, 0, 9.81], 0.7, m)
        assert q[3] > 0 and np.allclose(Rotation.from_quat(q).as_matrix(), R)


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(FusionError, match="unusable"):
        fuse_attitude([0, 0, 0], 0.0)
    with pytest.raises(FusionError, match="unusable"):
        fuse_attitude([np.nan, 0, 1], 0.0)
    with pytest.raises(FusionError, match="parallel"):
        fuse_attitude([1, 0, 0], 0.0, PROJECTED_YAW)
    with pytest.raises(FusionError, match="90 deg"):
        fuse_attitude([0.5, 0, -1], 0.0, FIXED_YAW)
    with pytest.raises(FusionError, match="method"):
        fuse_attitude([0, 0, 1], 0.0, "method3")
    assert np.allclose(fuse_attitude([0.1, 0.2, 1], 0.3, "method2"), fuse_attitude([0.1, 0.2, 1], 0.3, FIXED_YAW))


def test_camera_relative_angles_are_the_gimbal_joints():
    from cinecopter_ros.attitude_fusion import camera_relative_angles

    drone = fuse_attitude([0.2, -0.1, 1.0], 0.5, FIXED_YAW)
    cam = Rotation.from_euler("ZYX", [0.5, 0.3, 0.0]).as_matrix()  # heading 0.5, 0.3 rad down, level
    yaw, pitch, roll = camera_relative_angles(drone, cam)
    np.testing.assert_allclose(drone @ Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix(), cam, atol=1e-12)
    assert camera_relative_angles(cam, cam) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
