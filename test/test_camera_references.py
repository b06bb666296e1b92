"""Camera references along planned trajectories (thesis §5.2.1): behaviours, singular cases, rate limit, signs."""
from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from conftest import example_plan_params, plan_once

from cinecopter_ros.camera import references as ref
from cinecopter_ros.camera.track import CameraReferenceError, camera_references, limit_rotation_rate
from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.profiles import load_profile

ROOT = Path(__file__).resolve().parents[1]
PLANS = sorted((ROOT / "config" / "plans").glob("*.yaml"))
RATE = 20.0  # deg/s, the profiles' camera rate


def _leg(pos, camera="", typ="stop", speed=2.0, extra=""):
    seg = f"    segment: {{speed: {speed}, corridor_radius: 1.0{extra}" + (f", camera: {camera}" if camera else "") + "}\n"
    return f"  - position: {list(pos)}\n    type: {typ}\n" + ("    radius: 1.0\n" if typ == "sphere" else "") + seg


def plan_text(legs, start=None, w0=(0.0, 0.0, 3.0)):
    s = "format: cinecopter/flight-plan/v1\nname: t\n"
    if start:
        s += f"start_camera: {start}\n"
    s += f"waypoints:\n  - position: {list(w0)}\n    type: stop\n" + "".join(legs)
    return s


@lru_cache(maxsize=None)
def planned(text: str):
    r = parse_and_validate(text)
    assert r.valid, r.errors
    out = plan_once("bspline", r.prepared)
    assert out.trajectory is not None, out.message
    return r, out.trajectory


def track_of(text, dt=0.01):
    r, traj = planned(text)
    return camera_references(r.plan, traj, load_profile(r.drone), dt), traj, r


@pytest.mark.parametrize("path", example_plan_params(PLANS), ids=lambda p: p.stem)
def test_example_plans_rate_norm_limited_and_finite(path):
    tk, traj, _ = track_of(path.read_text())
    for a in ("yaw", "pitch", "roll", "zoom"):
        assert np.all(np.isfinite(getattr(tk, a)))
    assert np.degrees(tk.angular_speed()).max() <= 0.9 * RATE + 1e-9
    assert tk.t[-1] == pytest.approx(traj.duration)


def test_example1_behaviours_along_the_trajectory():
    tk, traj, r = track_of((ROOT / "config" / "plans" / "example1.yaml").read_text())
    poi = np.array([16.0, -6.0, 1.0])
    t1, t3 = tk.leg_times[1], tk.leg_times[3]
    # smooth (5.10), tau = (t - t_{i-1}) / dt: starts at start_camera, ends on the POI value where the POI leg starts
    assert math.degrees(tk.raw_yaw[0]) == pytest.approx(0.0, abs=1e-9)
    p1 = traj.evaluate(t1)
    assert math.degrees(np.interp(t1, tk.t, tk.raw_yaw)) == pytest.approx(float(ref.poi_yaw(p1, poi)), abs=0.2)
    # POI legs: the raw reference looks exactly at the POI from the trajectory
    k = np.searchsorted(tk.t, t1 + 0.5)
    p = traj.evaluate(tk.t[k])
    assert math.degrees(tk.raw_yaw[k]) == pytest.approx(float(ref.poi_yaw(p, poi)), abs=1e-9)
    assert math.degrees(tk.raw_pitch[k]) == pytest.approx(float(ref.poi_pitch(p, poi)), abs=1e-9)
    # vertigo (5.7)-(5.8): zoom proportional to the distance from where leg 3 starts
    d0 = np.linalg.norm(poi - traj.evaluate(tk.leg_times[2]))
    assert tk.zoom[-1] == pytest.approx(np.linalg.norm(poi - traj.evaluate(t3)) / d0, rel=1e-9)
    # no jump at the switches: the raw yaw is continuous (largest step at 10 ms well under 1 deg)
    assert np.degrees(np.abs(np.diff(tk.raw_yaw))).max() < 0.5


def test_ramp_is_literal_and_unwrapped():
    text = plan_text([_leg((20.0, 0.0, 3.0), "{yaw: {ramp: {target: 350, rate: 18}}}", speed=5.0)])
    tk, _, _ = track_of(text)
    assert math.degrees(tk.raw_yaw[-1]) == pytest.approx(350.0)  # 0 -> 350 turns +350, not -10
    assert np.all(np.diff(tk.raw_yaw) >= -1e-12)
    assert math.degrees(tk.yaw[-1]) == pytest.approx(350.0, abs=1.0)  # reached (18 deg/s ramp under the 18 limit)


def test_singular_poi_vertical_and_reached_hold_the_last_value():
    # the straight leg passes right above the POI at x = 10 (vertical: yaw undefined) and the second leg ends on it
    text = plan_text([_leg((20.0, 0.0, 3.0), "{yaw: {poi: {point: [10, 0, 0]}}, pitch: {poi: {point: [10, 0, 0]}}}"),
                      _leg((10.0, 0.0, 0.5), "{yaw: {poi: {point: [10, 0, 0.5]}}, pitch: {poi: {point: [10, 0, 0.5]}},"
                                             " zoom: {vertigo: {point: [10, 0, 0.5]}}}")])
    tk, traj, _ = track_of(text)
    for a in ("yaw", "pitch", "roll", "zoom", "raw_yaw", "raw_pitch"):
        assert np.all(np.isfinite(getattr(tk, a))), a
    assert any("POI" in c for c in tk.conditions)
    # at the very end the drone is on the POI: the pitch keeps its last defined value, zoom stays in range
    assert tk.raw_pitch[-1] == pytest.approx(tk.raw_pitch[-2], abs=1e-6)
    assert 1.0 <= tk.zoom.min() and tk.zoom.max() <= 2.0
    # passing over the POI flips the yaw by 180 deg: the limited reference turns at the rate bound, never faster
    assert np.degrees(tk.angular_speed(raw=True)).max() > 100.0
    assert np.degrees(tk.angular_speed()).max() <= 0.9 * RATE + 1e-9


def test_behaviour_switch_of_180_deg_is_rate_limited():
    text = plan_text([_leg((10.0, 0.0, 3.0), "{yaw: {constant: 0}}", typ="lock"),
                      _leg((20.0, 0.0, 3.0), "{yaw: {constant: 180}}")])
    tk, _, _ = track_of(text)
    assert abs(math.degrees(tk.raw_yaw[-1])) == pytest.approx(180.0)
    speed = np.degrees(tk.angular_speed())
    assert speed.max() == pytest.approx(0.9 * RATE, rel=1e-6)  # it turns at the bound ...
    turned = np.abs(np.degrees(tk.yaw))
    assert np.all(np.diff(turned) >= -1e-9) and turned[-1] > 120.0  # ... one way, without swinging back
    assert any("rate limited" in c for c in tk.conditions)


def test_tangent_from_a_stop_holds_then_follows_the_velocity():
    text = plan_text([_leg((0.0, 20.0, 3.0), "{yaw: tangent, pitch: tangent}")])
    tk, traj, _ = track_of(text)
    assert tk.raw_yaw[0] == 0.0  # zero velocity at the stop: start_camera value kept
    k = np.searchsorted(tk.t, 2.0)
    assert math.degrees(tk.raw_yaw[k]) == pytest.approx(90.0, abs=1e-6)  # flying North (ENU +y): yaw 90
    assert math.degrees(tk.raw_yaw[-1]) == pytest.approx(90.0, abs=1e-6)  # the stop at the end holds it
    assert any("zero velocity" in c for c in tk.conditions)


def test_plane_roll_banks_into_a_left_turn_in_enu_flu():
    # a counter-clockwise (left) turn flown with tangent yaw: positive ENU yaw rate
    legs = [_leg((10.0, 0.0, 3.0), "{yaw: tangent, roll: {plane: {max_roll: 20, gain: 0.2}}}", typ="sphere"),
            _leg((14.0, 8.0, 3.0), "{yaw: tangent, roll: {plane: {max_roll: 20, gain: 0.2}}}", typ="sphere"),
            _leg((10.0, 16.0, 3.0), "{yaw: tangent, roll: {plane: {max_roll: 20, gain: 0.2}}}")]
    tk, traj, _ = track_of(plan_text(legs))
    yaw_rate = np.gradient(tk.raw_yaw, tk.t)
    turning = yaw_rate > math.radians(5.0)
    assert turning.sum() > 50
    assert np.all(tk.raw_roll[turning] < 0)  # FLU: left turn -> negative roll (left side down)
    R = tk.rotations()[np.flatnonzero(turning)].as_matrix()
    assert np.all(R[:, 2, 1] < 0)  # the camera's left axis (FLU +y) points below the horizon, in ENU
    assert np.all(np.abs(np.degrees(tk.raw_roll)) <= 20.0 + 1e-9)


def test_vertigo_towards_the_poi_clamps_the_zoom_at_1():
    text = plan_text([_leg((20.0, 0.0, 3.0), "{yaw: {poi: {point: [30, 0, 3]}}, zoom: {vertigo: {point: [30, 0, 3]}}}")])
    tk, _, _ = track_of(text)
    assert tk.zoom.min() == pytest.approx(1.0) and np.all(tk.zoom >= 1.0)  # would be 10/30 = 0.33 unclamped
    assert any("clamped" in c for c in tk.conditions)


def test_rotation_limiter_is_exact_on_slow_references_and_bounded_otherwise():
    t = np.arange(0.0, 10.0, 0.01)
    yaw = np.where(t < 5, 0.0, math.pi * 0.99)
    pitch = 0.2 * np.sin(t)
    y, p, r, n = limit_rotation_rate(yaw, pitch, np.zeros_like(t), t, math.radians(18.0))
    assert n > 0
    assert np.allclose(y[:500], 0.0) and np.allclose(p[:500], pitch[:500])  # slow part unchanged
    from scipy.spatial.transform import Rotation
    R = Rotation.from_euler("ZYX", np.column_stack([y, p, r]))
    assert np.degrees((R[:-1].inv() * R[1:]).magnitude() / 0.01).max() <= 18.0 + 1e-9


def test_bad_arguments_are_named():
    r, traj = planned((ROOT / "config" / "plans" / "example1.yaml").read_text())
    with pytest.raises(CameraReferenceError, match="dt"):
        camera_references(r.plan, traj, load_profile("bebop2"), 0.0)
    with pytest.raises(CameraReferenceError, match="rate_margin"):
        camera_references(r.plan, traj, load_profile("bebop2"), 0.01, rate_margin=1.5)
