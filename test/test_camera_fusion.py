"""Attitude-fusion adapter (thesis §5.4): Fig. 5.6 example, orthonormality, drag, gimbal limits, singular cases."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cinecopter_ros import frames
from cinecopter_ros.attitude_fusion import zyx_angles
from cinecopter_ros.camera.attitude_adapter import AttitudeFusion, GimbalLimits, check_gimbal
from cinecopter_ros.profiles import load_profile

F_NED = np.array([-0.3536, 0.3536, -0.8660])  # Fig. 5.6: thrust direction in NED, zero desired heading
G = 9.81


def _fig56_inputs():
    """Acceleration reference whose thrust a + g z_W (ENU) has the Fig. 5.6 direction; heading 0 in NED."""
    t_enu = frames.ned_to_enu(F_NED) / np.linalg.norm(F_NED) * G / 0.8660  # vertical part = g
    return t_enu - np.array([0.0, 0.0, G]), frames.yaw_ned_to_enu(0.0)


def _heading_error_by_hand(method):
    """The hand computation of the notes §4.6 in NED: method 1 projects x_horiz on the plane normal to z_ref."""
    z = -F_NED / np.linalg.norm(F_NED)
    x_h = np.array([1.0, 0.0, 0.0])
    if method == "projected_yaw":
        y = np.cross(z, x_h)
        y /= np.linalg.norm(y)
        x = np.cross(y, z)
    else:
        gamma = math.atan2(z @ x_h, z[2])  # beta-free (5.43)
        x = np.array([math.cos(gamma), 0.0, -math.sin(gamma)])
    return math.degrees(math.atan2(x[1], x[0]))


@pytest.mark.parametrize("method,expected", [("projected_yaw", 8.13), ("fixed_yaw", 0.0)])
def test_fig_5_6_heading_error(method, expected):
    assert _heading_error_by_hand(method) == pytest.approx(expected, abs=0.005)
    acc, heading = _fig56_inputs()
    out = AttitudeFusion(method).update(acc, np.zeros(3), heading)
    R = out.attitude
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    R_ned = frames.attitude_enu_flu_to_ned_frd(Rotation.from_matrix(R)).as_matrix()
    yaw = math.degrees(zyx_angles(R_ned)[0])
    assert yaw == pytest.approx(expected, abs=0.005)  # heading error against psi = 0
    np.testing.assert_allclose(R_ned[:, 2], -F_NED / np.linalg.norm(F_NED), atol=1e-12)
    assert out.quaternion[3] >= 0
    np.testing.assert_allclose(Rotation.from_quat(out.quaternion).as_matrix(), R, atol=1e-12)


@pytest.mark.parametrize("method", ["projected_yaw", "fixed_yaw"])
def test_every_fused_attitude_is_orthonormal(method):
    rng = np.random.default_rng(4)
    f = AttitudeFusion(method, drag_per_mass=[0.2, 0.2, 0.3])
    for _ in range(300):
        acc = rng.normal(scale=3.0, size=3)
        acc[2] = max(acc[2], -5.0)  # keep the thrust pointing up (ground angle < 90 deg)
        out = f.update(acc, rng.normal(scale=5.0, size=3), rng.uniform(-math.pi, math.pi))
        R = out.attitude
        assert np.abs(R.T @ R - np.eye(3)).max() < 1e-12
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(R[:, 2], out.thrust / np.linalg.norm(out.thrust), atol=1e-12)


def test_drag_tilts_the_thrust_against_the_velocity():
    f = AttitudeFusion.from_profile(load_profile("bebop2"))
    assert f.method == "projected_yaw" and f.limits.kind == "electronic"
    out = f.update(np.zeros(3), np.array([5.0, 0.0, 0.0]), 0.0)
    # level flight at 5 m/s East: t = g z_W + R diag(c/m) R^T v at the fused R itself (fixed point)
    v = np.array([5.0, 0.0, 0.0])
    R = out.attitude
    residual = out.thrust - (np.array([0, 0, G]) + (R * f.drag) @ (R.T @ v))
    assert np.abs(residual).max() < 1e-3 * G
    assert out.thrust[0] == pytest.approx(0.2 * 5.0, rel=0.05)  # c_u / m = 0.1 / 0.5: leans into the airflow
    assert math.degrees(zyx_angles(R)[1]) > 5.0  # nose down (FLU pitch positive) to fly forward against drag
    assert AttitudeFusion.from_profile(load_profile("anafi")).method == "fixed_yaw"


def test_gimbal_limits_eis_cone_and_joints():
    level = np.eye(3)
    eis = GimbalLimits("electronic", math.radians(60.0))
    look_down = Rotation.from_euler("ZYX", [0.0, math.radians(50), 0.0]).as_matrix()
    ok = check_gimbal(level, look_down, eis)
    assert ok.within and ok.angles[1] == pytest.approx(math.radians(50))
    too_far = Rotation.from_euler("ZYX", [math.radians(70), 0.0, math.radians(30)]).as_matrix()
    bad = check_gimbal(level, too_far, eis)
    assert not bad.within and "cone" in bad.message
    R_sat = Rotation.from_euler("ZYX", bad.angles).as_matrix()
    assert math.degrees(math.acos(R_sat[0, 0])) == pytest.approx(60.0, abs=1e-9)  # back on the cone
    anafi = GimbalLimits.from_profile(load_profile("anafi"))
    yawed = Rotation.from_euler("ZYX", [math.radians(8), math.radians(20), 0.0]).as_matrix()
    c = check_gimbal(level, yawed, anafi)
    assert not c.within and "yaw" in c.message and c.angles[0] == pytest.approx(math.radians(5))
    assert check_gimbal(level, Rotation.from_euler("ZYX", [0.02, 0.5, 0.3]).as_matrix(), anafi).within


def test_fixed_yaw_camera_along_the_heading_needs_no_gimbal_yaw():
    """Method 2 (ANAFI): the drone heading equals the camera heading, so the digital yaw margin suffices."""
    f = AttitudeFusion.from_profile(load_profile("anafi"))
    acc, heading = np.array([3.0, 3.0, 0.5]), 0.0  # tilt at 45 deg to the heading, as in Fig. 5.6
    cam = Rotation.from_euler("ZYX", [heading, math.radians(15), 0.0]).as_matrix()
    out = f.update(acc, np.zeros(3), heading, cam)
    assert zyx_angles(out.attitude)[0] == pytest.approx(heading, abs=1e-12)
    assert out.gimbal.within
    m1 = AttitudeFusion("projected_yaw", limits=f.limits).update(acc, np.zeros(3), heading, cam)
    assert abs(zyx_angles(m1.attitude)[0] - heading) > math.radians(1)  # method 1 deviates the heading


def test_singular_thrust_holds_the_last_attitude():
    f = AttitudeFusion("fixed_yaw")
    first = f.update(np.array([1.0, 0.0, 0.0]), np.zeros(3), 0.2)
    free_fall = f.update(np.array([0.0, 0.0, -G]), np.zeros(3), 0.2)  # zero thrust
    assert free_fall.held and not first.held
    np.testing.assert_allclose(free_fall.attitude, first.attitude)
    with pytest.raises(ValueError, match="drag"):
        AttitudeFusion("fixed_yaw", drag_per_mass=[-1, 0, 0])
    with pytest.raises(ValueError, match="method"):
        AttitudeFusion("method7")
