"""Gimbals (Bebop 2 EIS, ANAFI 2-axis mechanical + digital) and zoom."""
import math

import numpy as np
import pytest

from cinecopter_ros.attitude_fusion import zyx_angles
from cinecopter_ros.sim.gimbal import ElectronicGimbal, MechanicalGimbal, Zoom, make_gimbal, zyx_matrix
from cinecopter_ros.sim.params import QuadrotorParams
from cinecopter_ros.sim.reference_trajectories import Circle
from cinecopter_ros.sim.simulator import Simulator

D = math.radians


def angle_between(a, b):
    return math.acos(max(-1.0, min(1.0, float(a @ b))))


def test_eis_holds_world_reference_inside_cone_and_clamps_outside():
    g = ElectronicGimbal(cone_half_angle=D(60))
    body = zyx_matrix(D(30), D(10), D(-20))
    ref = zyx_matrix(D(10), D(25), D(5))  # 20 deg yaw, 15 deg pitch away from the body: inside the cone
    cam = g.update(body, ref)
    np.testing.assert_allclose(cam, ref, atol=1e-12)
    assert not g.saturated
    yaw, pitch, roll = g.joints()
    np.testing.assert_allclose(zyx_matrix(yaw, pitch, roll), body.T @ ref, atol=1e-12)
    far = zyx_matrix(D(30 + 100), D(0), D(0))  # 100 deg off the nose: beyond the fisheye cone
    cam = g.update(body, far)
    assert g.saturated
    assert math.degrees(angle_between(cam[:, 0], body[:, 0])) == pytest.approx(60.0, abs=1e-9)
    # it stays as close as possible to the wanted direction: on the great circle towards it
    assert angle_between(cam[:, 0], far[:, 0]) + angle_between(cam[:, 0], body[:, 0]) == pytest.approx(
        angle_between(far[:, 0], body[:, 0]), abs=1e-9)


def test_mechanical_gimbal_first_order_dynamics_and_limits():
    g = MechanicalGimbal(time_constant=0.04, pitch_limits=(D(-90), D(90)), roll_limits=(D(-40), D(40)))
    body = np.eye(3)
    ref = zyx_matrix(0.0, D(30), 0.0)  # look 30 deg down
    g.update(body, ref, 0.04)  # one time constant
    assert g.pitch == pytest.approx(D(30) * (1 - math.exp(-1)), rel=1e-9)
    for _ in range(100):
        g.update(body, ref, 0.01)
    assert g.pitch == pytest.approx(D(30), abs=1e-6)
    # drone rolled 25 deg right: the mechanical roll joint cancels it, the camera stays level
    body = zyx_matrix(0.0, 0.0, D(25))
    for _ in range(100):
        cam = g.update(body, ref, 0.01)
    assert g.roll == pytest.approx(D(-25), abs=1e-6)
    np.testing.assert_allclose(cam, ref, atol=1e-6)
    # roll beyond the joint limit + digital margin: the camera horizon tilts by the excess
    body = zyx_matrix(0.0, 0.0, D(60))
    for _ in range(100):
        cam = g.update(body, zyx_matrix(0, 0, 0), 0.01)
    assert g.roll == pytest.approx(D(-40), abs=1e-6)
    assert math.degrees(zyx_angles(cam)[2]) == pytest.approx(60 - 40 - 5, abs=0.01)
    assert g.saturated


def test_mechanical_gimbal_digital_yaw_margin_is_small():
    g = MechanicalGimbal(digital_yaw_margin=D(5))
    cam = g.update(np.eye(3), zyx_matrix(D(3), 0, 0), 0.01)
    assert math.degrees(zyx_angles(cam)[0]) == pytest.approx(3.0, abs=1e-9)
    cam = g.update(np.eye(3), zyx_matrix(D(20), 0, 0), 0.01)
    assert math.degrees(zyx_angles(cam)[0]) == pytest.approx(5.0, abs=1e-9) and g.saturated


def test_zoom_is_rate_limited_and_clamped():
    z = Zoom(1.0, 2.8, rate_max=0.5)
    vals = [z.update(2.0, 0.1) for _ in range(30)]
    assert np.max(np.diff([1.0] + vals)) == pytest.approx(0.05, abs=1e-12)
    assert vals[-1] == pytest.approx(2.0)
    for _ in range(100):
        z.update(10.0, 0.1)
    assert z.value == pytest.approx(2.8)
    z.update(float("nan"), 0.1)
    assert z.value == pytest.approx(2.8)
    with pytest.raises(ValueError, match="zoom"):
        Zoom(2.0, 1.0)


def test_factory_and_bad_config():
    assert isinstance(make_gimbal({"kind": "electronic", "cone_half_angle_deg": 50}), ElectronicGimbal)
    assert isinstance(make_gimbal({"kind": "mechanical_2axis"}), MechanicalGimbal)
    with pytest.raises(ValueError, match="gimbal.kind"):
        make_gimbal({"kind": "three_axis"})
    with pytest.raises(ValueError, match="rotation"):
        ElectronicGimbal().update(np.zeros((3, 3)), np.eye(3))


@pytest.mark.parametrize("name", ["bebop2", "anafi"])
def test_camera_holds_world_reference_in_flight(name):
    p = QuadrotorParams.from_yaml(f"config/drones/{name}.physics.yaml")
    c = Circle(radius=4.0, speed=2.0, ramp=2.0)
    sp, psi, _, _ = c.at(0)
    sim = Simulator(p, home=sp.position, yaw=psi)
    worst = 0.0
    for k in range(800):
        t = sim.time
        sp, psi, r, _ = c.at(t)
        sim.autopilot.submit_flat_setpoint(sp, t)
        sim.autopilot.submit_setpoint_heading(psi, r, t)
        ref = zyx_matrix(psi, D(15), 0.0)  # look along the path, 15 deg down, level horizon
        sim.set_camera_reference(ref, zoom=1.5)
        sim.step(0.01)
        if k > 100:
            worst = max(worst, angle_between(sim.camera_rotation[:, 0], ref[:, 0]))
    assert math.degrees(worst) < 1.0  # the drone banks ~6 deg and yaws; the camera does not
    assert sim.zoom.value == pytest.approx(1.5)
    pos, q = sim.camera_pose()
    assert np.linalg.norm(pos - sim.state.position) == pytest.approx(np.linalg.norm(sim.camera_offset), abs=1e-9)
    joints = sim.gimbal_joints()
    assert set(joints) == {"gimbal_yaw", "gimbal_pitch", "gimbal_roll"}
    assert math.degrees(joints["gimbal_pitch"]) == pytest.approx(15.0, abs=8.0)
