"""The gimbal carries a late camera reference forward at its own rate: no hold-and-jump of the flown camera.

In lockstep a reference may reach the simulator one period late (the pipeline lets the previous period's messages
be in flight). Held as it is, the camera stands still for a period then jumps two: twice the reference's rate
between two camera poses (seen at 16.6 deg/s on a 11 deg/s reference in a recorded flight).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cinecopter_ros.profiles import load_profile
from cinecopter_ros.sim.controller import FlatSetpoint
from cinecopter_ros.sim.gimbal import zyx_matrix
from cinecopter_ros.sim.simulator import Simulator

DT = 0.01
RATE = math.radians(15.0)


def _fly(drone: str, with_rate: bool) -> np.ndarray:
    sim = Simulator.from_dict(load_profile(drone).physical, home=(0.0, 0.0, 3.0))
    cams = []
    for k in range(300):
        t = sim.time
        late = k % 5 == 3  # every fifth reference arrives a period late: the previous one is still the newest
        stamp = t - DT if late else t
        R = zyx_matrix(0.0, RATE * stamp, 0.0)  # tilting down at 15 deg/s (about the world's y axis)
        sim.autopilot.submit_flat_setpoint(FlatSetpoint.hover([0.0, 0.0, 3.0]), t)
        sim.set_camera_reference(R, None, stamp, (0.0, RATE, 0.0) if with_rate else None)
        sim.step(DT)
        cams.append(sim.camera_rotation.copy())
    r = Rotation.from_matrix(np.array(cams))
    return np.degrees((r[:-1].inv() * r[1:]).magnitude() / DT)[50:]


@pytest.mark.parametrize("drone", ["bebop2", "anafi"])
def test_a_late_reference_is_carried_forward_at_its_rate(drone):
    carried, held = _fly(drone, True), _fly(drone, False)
    print(f"{drone}: flown camera rate max {carried.max():.2f} deg/s carried forward, {held.max():.2f} deg/s held "
          f"(reference 15 deg/s)")
    assert carried.max() < 15.0 * 1.05
    assert held.max() > 15.0 * 1.8  # what the carry-forward removes


@pytest.mark.parametrize("drone", ["bebop2", "anafi"])
def test_without_camera_references_the_camera_turns_with_the_drone(drone):
    """The camera controller gone (a node killed mid-flight), the autopilot flies the setpoint's heading after its
    0.5 s wait: the camera turns with the drone instead of holding its world orientation until the electronic
    gimbal's 60 deg cone drags it in jumps (up to 400 deg/s in a chaos flight whose controller came back 8 s later)."""
    sim = Simulator.from_dict(load_profile(drone).physical, home=(0.0, 0.0, 3.0))
    yaw_rate = math.radians(10.0)
    cams, rel = [], []
    for k in range(1000):
        t = sim.time
        sim.autopilot.submit_flat_setpoint(FlatSetpoint.hover([0.0, 0.0, 3.0]), t)
        if t < 1.0:  # the camera controller is there: the camera looks 10 deg down along the start heading
            sim.set_camera_reference(zyx_matrix(0.0, math.radians(10.0), 0.0), None, t)
            sim.autopilot.submit_camera_heading(0.0, 0.0, 0.0, t)
            sim.autopilot.submit_setpoint_heading(0.0, 0.0, t)
        else:  # then only the executor's heading, turning at 10 deg/s (to 80 deg)
            h = min(yaw_rate * (t - 1.0), math.radians(80.0))
            sim.autopilot.submit_setpoint_heading(h, yaw_rate if h < math.radians(80.0) else 0.0, t)
        sim.step(DT)
        cams.append(sim.camera_rotation.copy())
        body = Rotation.from_matrix(sim.state.rotation).as_euler("ZYX")[0]
        rel.append(math.degrees(Rotation.from_matrix(sim.camera_rotation).as_euler("ZYX")[0] - body))
    r = Rotation.from_matrix(np.array(cams))
    rate = np.degrees((r[:-1].inv() * r[1:]).magnitude() / DT)
    yaw = np.degrees(r.as_euler("ZYX")[:, 0])
    print(f"{drone}: camera yaw {yaw[-1]:.1f} deg at the end, max rate {rate[100:].max():.2f} deg/s, camera - body "
          f"yaw {min(rel[150:]):.2f} .. {max(rel[150:]):.2f} deg")
    assert yaw[-1] > 75.0  # it turned with the drone
    assert rate[100:].max() < 20.0
    # near the body's yaw, as when the references stopped (the body lags the heading it flies by about a degree),
    # far inside the electronic gimbal's 60 deg cone; held in the world instead, it would reach the cone
    assert max(abs(x) for x in rel[150:]) < 5.0
