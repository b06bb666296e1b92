"""Camera references in ENU/FLU and the camera speed cap (5.11)-(5.12) on the broken line (thesis §5.2)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cinecopter_ros.camera import references as ref
from cinecopter_ros.camera.speed_cap import camera_needs, camera_speed_cap
from cinecopter_ros.flightplan import load
from cinecopter_ros.flightplan.model import CameraSpec, Constant, Plane, Poi, Ramp, Smooth, Tangent, Vertigo

START = {"yaw": 0.0, "pitch": 0.0, "roll": 0.0, "zoom": 1.0}


def needs(positions, cams, start=None, rate=20.0, yaw_rate=20.0, zoom=(1.0, 3.0)):
    return camera_needs(positions, [None] + list(cams), {**START, **(start or {})}, rate, yaw_rate, zoom)


def test_reference_conventions():
    assert float(ref.poi_yaw([0, 0, 0], [0, 5, 0])) == pytest.approx(90.0)  # CCW from East
    assert float(ref.poi_yaw([0, 0, 0], [-5, 0, 0])) == pytest.approx(180.0)
    assert float(ref.poi_pitch([0, 0, 10], [10, 0, 0])) == pytest.approx(45.0)  # below: looks down, positive
    assert math.isnan(float(ref.poi_yaw([1, 1, 5], [1, 1, 0])))  # vertical of the POI: undefined
    assert float(ref.tangent_pitch([1, 0, 1])) == pytest.approx(-45.0)  # climbing looks up
    assert float(ref.tangent_yaw([0, -1, 0], offset=10)) == pytest.approx(-80.0)
    assert math.isnan(float(ref.tangent_yaw([0, 0, 0])))
    assert float(ref.plane_roll(10.0, 30.0, 1.0)) == pytest.approx(-30.0 * math.tanh(10.0))  # left turn: left down
    axis = ref.camera_rotation(90.0, 30.0, 0.0).apply([1.0, 0.0, 0.0])
    assert axis == pytest.approx(ref.optical_axis(90.0, 30.0))
    assert axis == pytest.approx([0.0, math.cos(math.radians(30)), -0.5])
    right = ref.camera_rotation(0.0, 0.0, 20.0).apply([0.0, -1.0, 0.0])  # FLU: -y is the right side
    assert right[2] < 0  # positive roll lowers the right side
    assert float(ref.vertigo_zoom([20, 0, 0], [0, 0, 0], [10, 0, 0], 1.0, 1.0, 1.5)) == 1.5  # clamped
    h = ref.hermite(0.0, 10.0, 1.0, -2.0, 4.0, np.array([0.0, 1.0]))
    assert h == pytest.approx([0.0, 10.0])
    assert float(ref.unwrap_near(350.0, 0.0)) == -10.0


def test_panorama_120_deg_at_5_deg_per_s_needs_24_s():
    d = 6.0
    n = needs([(0, 0, 2), (d, 0, 2)], [CameraSpec(yaw=Ramp(120, 5))])[0]
    assert n.min_duration == pytest.approx(24.0)
    assert n.limiting == "yaw ramp rate"
    assert camera_speed_cap(d, n) == pytest.approx(d / 24.0)
    # without a ramp rate the camera rate (20 deg/s, on the rotation norm) bounds it: 120 / 20 = 6 s
    n = needs([(0, 0, 2), (d, 0, 2)], [CameraSpec(yaw=Ramp(120))])[0]
    assert n.min_duration == pytest.approx(6.0) and n.rotation == pytest.approx(120.0)


def test_contract_example_poi_yaw_and_hold():
    plan = load("""
format: cinecopter/flight-plan/v1
name: c
waypoints:
  - {position: [0.0, 0.0, 2.0], type: stop}
  - position: [12.0, 4.0, 4.0]
    type: sphere
    radius: 1.0
    segment: {speed: 2.0, corridor_radius: 1.0, camera: {yaw: smooth, pitch: smooth}}
  - position: [20.0, 12.0, 4.0]
    type: stop
    segment:
      speed: 2.0
      corridor_radius: 1.0
      camera:
        yaw: {poi: {point: [5.0, -5.0, 0.0], offset: 0}}
        pitch: {poi: {point: [5.0, -5.0, 0.0]}}
        zoom: {vertigo: {point: [5.0, -5.0, 0.0]}}
  - position: [20.0, 12.0, 4.0]
    type: stop
    segment: {hold: 12.0, camera: {yaw: {ramp: {target: -40, rate: 10}}}}
""")
    ns = needs([w.position for w in plan.waypoints], [w.segment.camera for w in plan.waypoints[1:]])
    assert ns[1].end["yaw"] == pytest.approx(-131.42, abs=0.01)  # POI yaw at w2
    assert ns[1].end["zoom"] == pytest.approx(math.sqrt(530 / 146), rel=1e-9)  # vertigo 1 -> 1.905
    assert ns[0].end["yaw"] == pytest.approx(math.degrees(math.atan2(-9, -7)))  # smooth reaches the POI yaw at w1
    assert ns[2].excursions["yaw"] == pytest.approx(91.42, abs=0.01)
    assert ns[2].min_duration == pytest.approx(9.142, abs=1e-3)


def test_norm_of_the_angular_velocity_not_each_axis():
    """Yaw and pitch turning together: the rotation is longer than either excursion, the norm rule sees it."""
    n = needs([(0, 0, 2), (10, 0, 2)], [CameraSpec(yaw=Ramp(60), pitch=Ramp(60))])[0]
    assert n.excursions["yaw"] == pytest.approx(60.0) and n.excursions["pitch"] == pytest.approx(60.0)
    assert n.rotation > 70.0
    assert n.min_duration == pytest.approx(n.rotation / 20.0)
    # |omega|^2 = yaw_rate^2 + pitch_rate^2 here (world z and the pitch axis y' are orthogonal)
    assert n.rotation == pytest.approx(math.hypot(60.0, 60.0), rel=1e-3)
    # looking straight down, yaw and roll turn about the same axis and cancel: the view does not rotate, but the
    # drone heading still turns, and (3.7) keeps |dyaw| / psi_dot_max
    n = needs([(0, 0, 2), (10, 0, 2)], [CameraSpec(yaw=Ramp(60), roll=Ramp(60))], start={"pitch": 90.0})[0]
    assert n.rotation == pytest.approx(0.0, abs=1e-6)
    assert n.min_duration == pytest.approx(60.0 / 20.0) and n.limiting == "yaw rate"


def test_ramp_is_literal_and_poi_unwraps():
    n = needs([(0, 0, 2), (10, 0, 2)], [CameraSpec(yaw=Ramp(350))])[0]
    assert n.excursions["yaw"] == pytest.approx(350.0) and n.min_duration == pytest.approx(17.5)
    n = needs([(0, 0, 2), (10, 0, 2)], [CameraSpec(yaw=Constant(350))])[0]
    assert n.min_duration == 0.0 and camera_speed_cap(10.0, n) == math.inf
    # east of the POI flying north, the bearing crosses +-180: an 11.4 deg sweep, not 348.6
    n = needs([(10, -1, 2), (10, 1, 2)], [CameraSpec(yaw=Poi((0, 0, 2)))], start={"yaw": 180.0})[0]
    assert n.excursions["yaw"] == pytest.approx(2 * math.degrees(math.atan2(1, 10)), rel=1e-6)


def test_smooth_runs_spread_over_their_legs():
    n1 = needs([(0, 0, 2), (10, 0, 2), (20, 0, 2)], [CameraSpec(yaw=Smooth()), CameraSpec(yaw=Constant(90))])
    assert n1[0].excursions["yaw"] == pytest.approx(90.0) and n1[0].min_duration == pytest.approx(4.5)
    n2 = needs([(0, 0, 2), (10, 0, 2), (20, 0, 2), (30, 0, 2)],
               [CameraSpec(yaw=Smooth()), CameraSpec(yaw=Smooth()), CameraSpec(yaw=Constant(90))])
    assert [n.excursions["yaw"] for n in n2[:2]] == pytest.approx([45.0, 45.0])
    # smooth into a tangent: the target is the next leg's direction (north, 90 deg)
    n3 = needs([(0, 0, 2), (10, 0, 2), (10, 10, 2)], [CameraSpec(yaw=Smooth()), CameraSpec(yaw=Tangent())])
    assert n3[0].end["yaw"] == pytest.approx(90.0) and n3[1].excursions["yaw"] == pytest.approx(0.0)


def test_zoom_and_plane():
    n = needs([(0, 0, 2), (10, 0, 2)], [CameraSpec(zoom=Ramp(2.0, 0.1))])[0]
    assert n.min_duration == pytest.approx(10.0) and n.limiting == "zoom ramp rate"
    n = needs([(0, 0, 2), (10, 0, 2)], [CameraSpec(zoom=Ramp(2.0))])[0]
    assert n.min_duration == 0.0  # zoom is bounded by a ramp's rate only
    n = needs([(10, 0, 0), (30, 0, 0)], [CameraSpec(zoom=Vertigo((0, 0, 0)))])[0]
    assert n.end["zoom"] == pytest.approx(3.0) and n.min_duration == 0.0
    n = needs([(0, 0, 2), (10, 0, 2)], [CameraSpec(roll=Plane(30, 0.1))])[0]
    assert n.rotation == pytest.approx(30.0) and n.min_duration == pytest.approx(1.5)


def test_hold_leg_camera_need():
    n = needs([(0, 0, 2), (0, 0, 2)], [CameraSpec(yaw=Ramp(-90, 10), pitch=Poi((10, 0, 0)))])[0]
    assert n.min_duration == pytest.approx(9.0)
    assert n.start["pitch"] == pytest.approx(math.degrees(math.atan2(2, 10)))
