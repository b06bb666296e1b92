"""The camera controller core over whole missions: rate norm, hold, hand-over, bad inputs (thesis §5.2-5.3)."""
from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from conftest import example_plan_params, plan_once

from cinecopter_ros.camera.controller import CameraController, CameraControlConfig, euler_rates_to_world
from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.profiles import load_profile

ROOT = Path(__file__).resolve().parents[1]
TUNED = CameraControlConfig.from_yaml(ROOT / "config" / "camera_mpc.yaml")
PLANS = sorted((ROOT / "config" / "plans").glob("*.yaml"))
BAD = {
    # passes right above the POI (yaw undefined, flips by 180 deg) and ends on the next POI (pitch undefined)
    "poi_overhead": """format: cinecopter/flight-plan/v1
name: poi_overhead
waypoints:
  - {position: [0, 0, 3], type: stop}
  - position: [20, 0, 3]
    type: stop
    segment: {speed: 2, corridor_radius: 1, camera: {yaw: {poi: {point: [10, 0, 0]}}, pitch: {poi: {point: [10, 0, 0]}}}}
  - position: [10, 0, 1]
    type: stop
    segment: {speed: 2, corridor_radius: 1, camera: {yaw: {poi: {point: [10, 0, 1]}}, pitch: {poi: {point: [10, 0, 1]}},
              zoom: {vertigo: {point: [10, 0, 1]}}}}
""",
    # a behaviour switch that steps the yaw reference by 180 deg, plus a tangent and plane roll turn
    "switch_180": """format: cinecopter/flight-plan/v1
name: switch_180
waypoints:
  - {position: [0, 0, 3], type: stop}
  - position: [10, 0, 3]
    type: lock
    segment: {speed: 3, corridor_radius: 1, camera: {yaw: {constant: 0}}}
  - position: [20, 5, 3]
    type: sphere
    radius: 1
    segment: {speed: 3, corridor_radius: 1, camera: {yaw: {constant: 180}, pitch: {constant: 20}}}
  - position: [22, 15, 4]
    type: stop
    segment: {speed: 3, corridor_radius: 1, camera: {yaw: tangent, pitch: tangent, roll: {plane: {max_roll: 25, gain: 0.3}}}}
""",
}


@lru_cache(maxsize=None)
def planned(text: str):
    r = parse_and_validate(text)
    assert r.valid, r.errors
    return r, plan_once("bspline", r.prepared).trajectory


def run(text, extra=3.0, config=TUNED, initial_heading=None, before=0.0):
    r, traj = planned(text)
    c = CameraController(r.plan, traj, load_profile(r.drone), config, initial_heading)
    times = np.concatenate([np.zeros(int(round(before / 0.01))), np.arange(0.0, traj.duration + extra, 0.01)])
    return c, c.run(np.minimum(times, traj.duration))


def _check_mission(c, out):
    for k in ("heading", "pitch", "roll", "zoom", "feedforward"):
        assert np.all(np.isfinite(out[k])), k
    rate = np.degrees(np.linalg.norm(out["angular_velocity"], axis=1))
    assert rate.max() <= 20.0, f"camera rate {rate.max():.3f} deg/s"
    # the published angular velocity is the one of the published orientation (finite differences)
    from scipy.spatial.transform import Rotation
    R = Rotation.from_matrix(out["orientation"])
    fd = np.degrees((R[:-1].inv() * R[1:]).magnitude() / 0.01)
    assert fd.max() <= 20.0 + 0.05
    return rate.max()


@pytest.mark.parametrize("path", example_plan_params(PLANS), ids=lambda p: p.stem)
def test_example_plans_camera_rate_norm_under_20_deg_s(path):
    c, out = run(path.read_text())
    peak = _check_mission(c, out)
    solves = out["solve_time"][out["solve_time"] > 0]
    print(f"{path.stem}: max camera rate {peak:.2f} deg/s, {solves.size} MPC solves ({c.nmfc.mpc.stats})")
    # the NMFC output follows the rate-limited yaw reference closely (anticipation of the preview)
    err = np.degrees(np.abs(out["heading"] - c.yaw_reference(out["t"])))
    assert err.max() < 2.0


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_inputs_stay_finite_rate_limited_and_reported(name):
    c, out = run(BAD[name])
    _check_mission(c, out)
    assert c.conditions  # each condition is reported (the node logs them)
    if name == "poi_overhead":
        assert any("POI" in m for m in c.conditions)
        assert 1.0 <= out["zoom"].min() and out["zoom"].max() <= 2.0


def test_holding_the_trajectory_time_keeps_the_camera_still():
    text = (ROOT / "config" / "plans" / "example1.yaml").read_text()
    r, traj = planned(text)
    c = CameraController(r.plan, traj, load_profile(r.drone), TUNED)
    out = c.run(np.zeros(300))  # before the mission: trajectory time stays 0
    assert np.abs(out["heading"] - out["heading"][0]).max() < 1e-12
    assert np.abs(out["angular_velocity"]).max() < 1e-12


def test_hand_over_from_a_far_heading_turns_at_the_rate_limit():
    text = (ROOT / "config" / "plans" / "example1.yaml").read_text()
    c, out = run(text, extra=10.0, initial_heading=math.radians(170.0), before=1.0)
    _check_mission(c, out)
    assert out["heading"][0] == pytest.approx(math.radians(170.0))
    assert any("hand-over" in m for m in c.conditions)
    # it ends on the plan's final reference (the shortest turn from 170 deg: yaw +- 360)
    final = c.track.yaw[-1]
    assert abs(out["heading"][-1] - final) < math.radians(0.5)


def test_euler_rates_to_world_matches_finite_differences():
    from scipy.spatial.transform import Rotation
    a = np.array([0.4, 0.3, -0.2])
    rates = np.array([0.1, -0.05, 0.2])
    h = 1e-6
    R0 = Rotation.from_euler("ZYX", a)
    R1 = Rotation.from_euler("ZYX", a + h * rates)
    w_fd = (R1 * R0.inv()).as_rotvec() / h  # world-frame angular velocity
    np.testing.assert_allclose(euler_rates_to_world(*a, *rates), w_fd, atol=1e-6)


def test_skipped_setpoints_do_not_slow_the_virtual_model():
    """A graph that delivers every other setpoint: stepping 2 periods per call gives the same references."""
    text = (ROOT / "config" / "plans" / "example1.yaml").read_text()
    r, traj = planned(text)
    every = CameraController(r.plan, traj, load_profile(r.drone), TUNED)
    skipping = CameraController(r.plan, traj, load_profile(r.drone), TUNED)
    times = np.arange(0.0, 8.0, 0.01)
    full = [every.step(t) for t in times]
    half = [skipping.step(times[0])] + [skipping.step(t, periods=2) for t in times[2::2]]
    for k, c in zip(range(0, times.size, 2), half):
        assert abs(c.heading - full[k].heading) < 1e-12 and abs(c.feedforward - full[k].feedforward) < 1e-12
        np.testing.assert_allclose(c.orientation, full[k].orientation, atol=1e-12)
    with pytest.raises(ValueError, match="periods"):
        skipping.step(8.0, periods=0)
