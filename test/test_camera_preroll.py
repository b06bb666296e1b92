"""The pre-roll: a camera that does not start facing the right way turns to the shot's start at <= 20 deg/s, the
drone hovering, before the trajectory starts (core, no ROS: the slew, the controller, the executor, validation)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from scipy.spatial.transform import Rotation

from conftest import plan_once

from cinecopter_ros.camera.controller import CameraController, CameraControlConfig
from cinecopter_ros.camera.preroll import Slew, preroll_time
from cinecopter_ros.quaternion import geodesic_angle
from cinecopter_ros.camera.references import camera_rotation
from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.flightplan.prepared import Limits
from cinecopter_ros.mission.executor import FlightInputs, HeadingProfile, MissionExecutor
from cinecopter_ros.profiles import load_profile

ROOT = Path(__file__).resolve().parents[1]
TUNED = CameraControlConfig.from_yaml(ROOT / "config" / "camera_mpc.yaml")
ORBIT = (ROOT / "config" / "plans" / "orbit_poi.yaml").read_text()


def _planned(text):
    r = parse_and_validate(text)
    assert r.valid, r.errors
    return r, plan_once("bspline", r.prepared).trajectory


ORBIT_PLANNED = _planned(ORBIT)


def _rates(orientations, dt=0.01):
    R = Rotation.from_matrix(np.asarray(orientations))
    return np.degrees((R[:-1].inv() * R[1:]).magnitude() / dt)


@pytest.mark.parametrize("start", [(90, 10, 0), (0, 0, 0), (-30, -20, 15), (0, 80, 0)])
def test_slew_is_a_geodesic_turn_within_rate_and_acceleration(start):
    R_a = camera_rotation(*start).as_matrix()
    R_b = camera_rotation(180, 18.4, 0).as_matrix()
    s = Slew(R_a, R_b, math.radians(18.0), math.radians(20.0))
    t = np.arange(0.0, s.duration + 0.5, 0.01)
    Rs = [s.at(x)[0] for x in t]
    rate = _rates(Rs)
    assert rate.max() <= 18.0 + 1e-6
    acc = np.abs(np.diff(rate)) / 0.01
    assert acc.max() <= 20.0 + 0.5
    assert geodesic_angle(Rs[0], R_a) < 1e-6 and geodesic_angle(Rs[-1], R_b) < 1e-6
    # held still first (HOLD_BEFORE), then one turn: the path is the shortest rotation (total angle = geodesic)
    assert rate[: int(s.delay / 0.01) - 1].max() == pytest.approx(0.0, abs=1e-9)
    assert rate.sum() * 0.01 == pytest.approx(math.degrees(s.angle), rel=1e-3)
    print(f"slew from {start}: {math.degrees(s.angle):.1f} deg in {s.duration:.2f} s, max {rate.max():.3f} deg/s")


def test_preroll_time_is_zero_when_aligned_and_grows_with_the_angle():
    R = camera_rotation(180, 18.4, 0).as_matrix()
    assert preroll_time(R, R, math.radians(18)) == 0.0
    t90 = preroll_time(camera_rotation(90, 18.4, 0).as_matrix(), R, math.radians(18))
    t180 = preroll_time(camera_rotation(0, 18.4, 0).as_matrix(), R, math.radians(18))
    assert 5.0 < t90 < t180 < 12.5


@pytest.mark.parametrize("start_ypr", [(90, 10, 0), (0, 0, 0), (-120, -10, 0)])
def test_controller_turns_from_the_actual_camera_then_flies_the_shot_at_most_20_deg_s(start_ypr):
    r, traj = ORBIT_PLANNED
    c = CameraController(r.plan, traj, load_profile(r.drone), TUNED)
    R_actual = camera_rotation(*start_ypr).as_matrix()
    d = c.start_from(R_actual)
    assert d > 0 and "pre-roll" in c.conditions[-1]
    cmds = [c.step(0.0) for _ in range(int(round((d + 0.5) / 0.01)))]
    cmds += [c.step(t) for t in np.arange(0.01, traj.duration, 0.01)]
    R = [x.orientation for x in cmds]
    assert geodesic_angle(R[0], R_actual) < math.radians(0.05)  # starts where the camera is: no jump
    rate = _rates(R)
    assert rate.max() <= 20.0
    published = np.degrees([np.linalg.norm(x.angular_velocity) for x in cmds])
    assert published.max() <= 20.0
    # at the trajectory's start the camera is on the shot's start reference
    i0 = int(round((d + 0.5) / 0.01))
    assert math.degrees(geodesic_angle(R[i0], c.start_orientation())) < 0.5
    assert c.output_limited == 0
    print(f"start {start_ypr}: pre-roll {d:.2f} s, max rate {rate.max():.3f} deg/s")


def test_trajectory_starting_before_the_preroll_ends_is_chased_at_the_rate_limit():
    r, traj = ORBIT_PLANNED
    c = CameraController(r.plan, traj, load_profile(r.drone), TUNED)
    c.start_from(camera_rotation(0, 0, 0).as_matrix())
    cmds = [c.step(0.0) for _ in range(100)] + [c.step(t) for t in np.arange(0.01, 15.0, 0.01)]
    assert any("cut short" in x for x in c.conditions)
    assert _rates([x.orientation for x in cmds]).max() <= 20.0
    # and it catches up: on the reference well before the end
    late = c.step(15.0)
    assert math.degrees(geodesic_angle(late.orientation, c.start_orientation())) < 180


def test_executor_holds_waypoint_0_during_the_preroll_then_flies():
    r, traj = ORBIT_PLANNED
    ex = MissionExecutor(FlightInputs.whole("p", traj, HeadingProfile(traj)), Limits(1.0, 0.3, 0.5))
    start = traj.evaluate(traj.pieces[0].t0)
    ex.start(10.0, start, 0.0, preroll=4.0)
    assert ex.phase == "preroll"
    for t in np.arange(10.0, 14.0 - 1e-6, 0.5):
        ref = ex.reference(t)
        assert ref.phase == "preroll" and ref.trajectory_time == 0.0
        assert np.allclose(ref.position, start) and not np.any(ref.velocity)
        assert ex.progress(t) == 0.0
    # the time is over but the camera is not on the shot's start yet (a camera controller that joined late): wait
    assert ex.reference(14.5).phase == "preroll"
    ex.preroll.aligned = True  # what the node sets from /camera/pose (mission.preroll.on_start)
    ref = ex.reference(14.6)
    assert ref.phase == "flight" and ref.trajectory_time == 0.0
    assert ex.reference(15.0).trajectory_time == pytest.approx(0.4)


def test_executor_preroll_on_time_starts_at_its_end_and_gives_up_waiting_after_its_timeout():
    r, traj = ORBIT_PLANNED
    start = traj.evaluate(traj.pieces[0].t0)
    ex = MissionExecutor(FlightInputs.whole("p", traj, HeadingProfile(traj)), Limits(1.0, 0.3, 0.5))
    ex.start(10.0, start, 0.3, preroll=4.0)
    ex.preroll.aligned = True
    assert ex.reference(13.99).heading == 0.3  # the drone's own heading held
    ref = ex.reference(14.005)
    assert ref.phase == "flight" and ref.trajectory_time == pytest.approx(0.005)
    ex = MissionExecutor(FlightInputs.whole("p", traj, HeadingProfile(traj)), Limits(1.0, 0.3, 0.5))
    ex.start(10.0, start, 0.0, preroll=4.0)
    assert ex.reference(14.0 + ex.preroll.timeout - 0.01).phase == "preroll"
    assert ex.reference(14.0 + ex.preroll.timeout + 0.01).phase == "flight"


def test_on_start_compares_the_actual_camera_with_the_shots_start():
    from cinecopter_ros.mission.preroll import on_start

    R = camera_rotation(180, 18.4, 0)
    assert on_start(R.as_quat(), R.as_matrix())
    assert not on_start(camera_rotation(178, 18.4, 0).as_quat(), R.as_matrix())
    assert not on_start([np.nan, 0, 0, 1], R.as_matrix()) and not on_start(R.as_quat(), None)


def test_executor_counts_the_approach_towards_the_preroll():
    r, traj = ORBIT_PLANNED
    ex = MissionExecutor(FlightInputs.whole("p", traj, HeadingProfile(traj)), Limits(1.0, 0.3, 0.5))
    start = traj.evaluate(traj.pieces[0].t0)
    ex.start(0.0, start + np.array([2.0, 0.0, 0.0]), 0.0, preroll=100.0)
    assert ex.phase == "approach"
    approach = ex.motion.duration
    assert approach < 100.0
    assert ex.reference(approach + 1.0).phase == "preroll"
    ex.preroll.aligned = True
    assert ex.reference(100.005).phase == "flight"
    # a short pre-roll is over when the approach ends
    ex2 = MissionExecutor(FlightInputs.whole("p", traj, HeadingProfile(traj)), Limits(1.0, 0.3, 0.5))
    ex2.start(0.0, start + np.array([2.0, 0.0, 0.0]), 0.0, preroll=0.5)
    ex2.preroll.aligned = True  # the camera turned during the approach
    assert ex2.reference(approach + 0.1).phase == "flight"


def test_cancel_during_the_preroll_holds_waypoint_0():
    r, traj = ORBIT_PLANNED
    ex = MissionExecutor(FlightInputs.whole("p", traj, HeadingProfile(traj)), Limits(1.0, 0.3, 0.5))
    start = traj.evaluate(traj.pieces[0].t0)
    ex.start(0.0, start, 0.0, preroll=5.0)
    ex.reference(1.0)
    ex.cancel(1.0)
    assert ex.finished and ex.cancelled
    ref = ex.reference(2.0)
    assert ref.phase == "hold" and np.allclose(ref.position, start)


def test_validation_warns_when_start_camera_disagrees_with_the_first_leg():
    r = parse_and_validate(ORBIT)
    msgs = [w for w in r.warnings if w.startswith("start_camera:")]
    assert len(msgs) == 1, r.warnings
    assert "yaw 90 -> 180.0" in msgs[0] and "pitch 10 -> 18.4" in msgs[0] and "pre-roll" in msgs[0]
    for name in ("example1", "benchmark1", "benchmark2", "line100", "follow_walker"):
        r = parse_and_validate((ROOT / "config" / "plans" / f"{name}.yaml").read_text())
        assert r.valid and not [w for w in r.warnings if w.startswith("start_camera:")], (name, r.warnings)
    # the panorama starts level (no start_camera) and its first leg looks 10 deg down
    r = parse_and_validate((ROOT / "config" / "plans" / "panorama.yaml").read_text())
    assert [w for w in r.warnings if w.startswith("start_camera:") and "pitch 0 -> 10.0" in w]
    # a constant first leg that disagrees warns too; a ramp or smooth from start_camera does not
    base = """format: cinecopter/flight-plan/v1
name: w
start_camera: {yaw: 0}
waypoints:
  - {position: [0, 0, 3], type: stop}
  - position: [10, 0, 3]
    type: stop
    segment: {speed: 2, corridor_radius: 1, camera: {yaw: BEH}}
"""
    assert [w for w in parse_and_validate(base.replace("BEH", "{constant: 45}")).warnings if "start_camera" in w]
    assert not [w for w in parse_and_validate(base.replace("BEH", "{ramp: {target: 90}}")).warnings
                if "start_camera" in w]


def test_a_newer_window_built_during_the_preroll_continues_its_turn_where_it_is():
    """The planner's next window (the same plan) rebuilds the references while the camera turns: the turn goes on
    from where it is, as one controller would have turned it (a restart from the actual camera held it still again
    for HOLD_BEFORE and ended it late: the trajectory then started under a camera still turning, 26.8 deg/s)."""
    r, traj = ORBIT_PLANNED
    R_actual = camera_rotation(90, 10, 0).as_matrix()
    one = CameraController(r.plan, traj, load_profile(r.drone), TUNED)
    d = one.start_from(R_actual)
    steps = int(round((d + 0.5) / 0.01))
    alone = [one.step(0.0).orientation for _ in range(steps)]
    first = CameraController(r.plan, traj, load_profile(r.drone), TUNED)
    first.start_from(R_actual)
    split = [first.step(0.0).orientation for _ in range(80)]  # into the turn (after the 0.5 s held still)
    second = CameraController(r.plan, traj, load_profile(r.drone), TUNED)
    second.continue_from(first)
    split += [second.step(0.0).orientation for _ in range(steps - 80)]
    gap = max(math.degrees(geodesic_angle(a, b)) for a, b in zip(alone, split))
    assert gap < 1e-4, gap  # the same turn (acos noise only)
    assert math.degrees(geodesic_angle(split[-1], second.start_orientation())) < 0.05
    assert second.preroll is None and second.output_limited == 0


def test_the_preroll_counts_from_the_camera_controllers_first_reference_and_waits_for_it_to_stop():
    from cinecopter_ros.mission.preroll import PreRoll, reference_still

    p = PreRoll(10.0, 2.4)
    p.camera_ready, p.aligned = False, True
    p.answered(10.7)  # the controller answered 0.7 s after the goal: its turn ends 0.7 s later too
    p.answered(11.5)  # only the first answer counts
    assert p.end == pytest.approx(13.1)
    p.reference_still = True
    assert not p.done(12.5) and p.done(13.1)
    p.reference_still = False  # still turning (a controller that fell behind): the trajectory waits
    assert not p.done(14.0) and p.done(10.0 + 2.4 + p.timeout)
    R = camera_rotation(180, 18.4, 0)
    assert reference_still(R.as_quat(), [0.0, 0.0, 0.005], R.as_matrix())
    assert not reference_still(R.as_quat(), [0.0, 0.0, math.radians(3.5)], R.as_matrix())  # braking at 0.9 deg
    assert not reference_still(camera_rotation(178, 18.4, 0).as_quat(), [0.0, 0.0, 0.0], R.as_matrix())
    assert not reference_still(R.as_quat(), [np.nan, 0.0, 0.0], R.as_matrix())
