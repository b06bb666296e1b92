"""Regressions found by the chaos flights (scripts/chaos flights), each named after what failed.

* a camera controller restarted mid-flight published, as its first reference, the plan's camera orientation at
  that instant: 40 deg away from where the gimbal had held the camera meanwhile, a jump in the video. It now
  starts from the flown orientation (/camera/pose) and turns to the reference at the camera rate limit.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import ROOT, plan_once

from cinecopter_ros.camera.controller import CameraController, CameraControlConfig
from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.profiles import load_profile


def test_camera_controller_restarted_mid_flight_resumes_from_the_flown_camera_without_a_jump():
    r = parse_and_validate((ROOT / "config" / "plans" / "example1.yaml").read_text())
    traj = plan_once("bspline", r.prepared).trajectory
    profile = load_profile(r.drone)
    config = CameraControlConfig.from_yaml(ROOT / "config" / "camera_mpc.yaml")
    t0 = 8.0  # mid-flight, on the POI leg
    dt = config.control_period
    steps0 = int(round(t0 / dt))
    flown = CameraController(r.plan, traj, profile, config)  # the uninterrupted camera
    for k in range(steps0 + 1):
        reference = flown.step(k * dt).orientation
    held = Rotation.from_euler("ZYX", [0.0, 0.0, 0.0]).as_matrix()  # the camera held level, looking East
    far = math.degrees(Rotation.from_matrix(held.T @ reference).magnitude())
    assert far > 30.0  # what the restarted node used to jump by
    heading = float(flown.yaw_reference(np.array([t0]))[0])  # the setpoint's heading, flown meanwhile
    resumed = CameraController(r.plan, traj, profile, config, initial_heading=heading)
    resumed.resume_from(held)  # what the node does with /camera/pose on its first setpoint mid-flight
    rate = math.radians(profile.camera_rate_deg_s) * dt
    previous, caught_up = held, None
    for k in range(steps0, steps0 + int(far / profile.camera_rate_deg_s / dt) + 300):
        out = resumed.step(k * dt).orientation
        target = flown.step((k + 1) * dt).orientation if k > steps0 else reference
        assert Rotation.from_matrix(previous.T @ out).magnitude() <= rate * (1 + 1e-6), k  # never a jump
        previous = out
        if Rotation.from_matrix(out.T @ target).magnitude() < math.radians(0.5):
            caught_up = (k - steps0) * dt
            break
    # it joins the uninterrupted camera, turning at the rate limit, in about the time the angle needs
    assert caught_up is not None and caught_up <= far / profile.camera_rate_deg_s + 3.0, (far, caught_up)


def _mission_then_approach_bag(path, off_approach_m: float = 0.0):
    """A bag of example 1 flown exactly, then a second goal for the same plan accepted at its end (what the chaos
    client's /mission/execute did in flights 273, 275, 278 of a 100-flight run): the approach leg back to waypoint 0,
    16 m at trajectory time 0, the drone ``off_approach_m`` beside it."""
    from geometry_msgs.msg import Point
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    from cinecopter_msgs.msg import FlatSetpoint
    from cinecopter_ros.bag.writer import BagWriter
    from cinecopter_ros.ros.flightplan_msgs import plan_to_msg
    from cinecopter_ros.ros.trajectory_msgs import trajectory_to_msg

    text = (ROOT / "config" / "plans" / "example1.yaml").read_text()
    result = parse_and_validate(text)
    traj = plan_once("bspline", result.prepared).trajectory
    w = BagWriter(path)
    topics = {name: w.add_topic(name, kind) for name, kind in (
        ("/flight_plan/active", "cinecopter_msgs/msg/FlightPlan"), ("/trajectory/active", "cinecopter_msgs/msg/Trajectory"),
        ("/mission/flat_setpoint", "cinecopter_msgs/msg/FlatSetpoint"), ("/drone/ground_truth", "nav_msgs/msg/Odometry"))}
    w.write(topics["/flight_plan/active"], serialize_message(plan_to_msg(result, "plan-0001", text)), 0)
    w.write(topics["/trajectory/active"], serialize_message(trajectory_to_msg(traj, "plan-0001")), 0)
    end, start = traj.evaluate(traj.duration), traj.evaluate(0.0)
    samples = [(1.0 + t, t, traj.evaluate(t), np.zeros(3)) for t in np.arange(0.0, traj.duration, 0.01)]
    beside = np.cross(start - end, [0.0, 0.0, 1.0])
    beside = off_approach_m * beside / np.linalg.norm(beside)
    t0 = 2.0 + traj.duration
    samples += [(t0 + s * 10.0, 0.0, end + s * (start - end), beside) for s in np.linspace(0.0, 1.0, 1001)]
    for k, (t, ttime, p, off) in enumerate(samples):
        ns = int(round(t * 1e9))
        sp = FlatSetpoint(plan_id="plan-0001", trajectory_time=float(ttime), position=Point(x=p[0], y=p[1], z=p[2]))
        sp.header.stamp.sec, sp.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        w.write(topics["/mission/flat_setpoint"], serialize_message(sp), ns)
        if k % 2 == 0:
            od = Odometry()
            od.header.stamp = sp.header.stamp
            q = p + off
            od.pose.pose.position = Point(x=float(q[0]), y=float(q[1]), z=float(q[2]))
            od.pose.pose.orientation.w = 1.0
            w.write(topics["/drone/ground_truth"], serialize_message(od), ns)
    w.close()


def test_chaos_check_judges_an_approach_leg_on_its_reference_not_on_the_first_legs_corridor(tmp_path):
    import sys
    sys.path.insert(0, str(ROOT / "scripts"))
    from chaos_bag import check_flight
    from chaos_flights import Kill

    kill = Kill("attitude_fusion", 1.0, 1.0)
    _mission_then_approach_bag(tmp_path / "ok.mcap")
    figures, violations = check_flight(tmp_path / "ok.mcap", kill)
    assert not [v for v in violations if "corridor" in v], violations  # was: "left the corridor by 16.1 m"
    assert figures["corridor_excess_m"] < 0.01
    # the approach is still judged: a drone 1 m beside its reference there is a violation
    _mission_then_approach_bag(tmp_path / "off.mcap", off_approach_m=1.0)
    figures, violations = check_flight(tmp_path / "off.mcap", kill)
    assert any("left the corridor by 1.0" in v for v in violations), violations


def _camera_restart_bag(path, swing_deg: float):
    """Example 1's reference stream with a camera controller killed at 5 s and back at 7 s: the camera that films
    held, then, before the first reference the bag holds (8 s: its recorder matched the restarted node late),
    turned by ``swing_deg`` in one 20 ms pose step (what flight 314 of a 100-flight run did: 8 deg, 400 deg/s)."""
    from geometry_msgs.msg import Point, PoseStamped
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message

    from cinecopter_msgs.msg import CameraReference, FlatSetpoint
    from cinecopter_ros.bag.writer import BagWriter
    from cinecopter_ros.ros.flightplan_msgs import plan_to_msg
    from cinecopter_ros.ros.trajectory_msgs import trajectory_to_msg

    text = (ROOT / "config" / "plans" / "example1.yaml").read_text()
    result = parse_and_validate(text)
    traj = plan_once("bspline", result.prepared).trajectory
    w = BagWriter(path)
    kinds = (("/flight_plan/active", "cinecopter_msgs/msg/FlightPlan"), ("/trajectory/active", "cinecopter_msgs/msg/Trajectory"),
             ("/mission/flat_setpoint", "cinecopter_msgs/msg/FlatSetpoint"), ("/drone/ground_truth", "nav_msgs/msg/Odometry"),
             ("/camera/reference", "cinecopter_msgs/msg/CameraReference"), ("/camera/pose", "geometry_msgs/msg/PoseStamped"))
    topics = {name: w.add_topic(name, kind) for name, kind in kinds}
    w.write(topics["/flight_plan/active"], serialize_message(plan_to_msg(result, "plan-0001", text)), 0)
    w.write(topics["/trajectory/active"], serialize_message(trajectory_to_msg(traj, "plan-0001")), 0)
    for k, t in enumerate(np.arange(0.0, 12.0, 0.01)):
        ns = int(round(t * 1e9))
        p = traj.evaluate(min(t, traj.duration))
        sp = FlatSetpoint(plan_id="plan-0001", trajectory_time=float(t), position=Point(x=p[0], y=p[1], z=p[2]))
        sp.header.stamp.sec, sp.header.stamp.nanosec = divmod(ns, 1_000_000_000)
        w.write(topics["/mission/flat_setpoint"], serialize_message(sp), ns)
        yaw = math.radians(-swing_deg) if t >= 7.9 else 0.0  # the swing, in the pose step of 7.90 s
        q = Rotation.from_euler("ZYX", [yaw, 0.0, 0.0]).as_quat()
        if not 5.0 <= t < 8.0:
            ref = CameraReference()
            ref.header.stamp = sp.header.stamp
            ref.orientation.x, ref.orientation.y, ref.orientation.z, ref.orientation.w = map(float, q)
            w.write(topics["/camera/reference"], serialize_message(ref), ns)
        if k % 2 == 0:
            od = Odometry()
            od.header.stamp = sp.header.stamp
            od.pose.pose.position = Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
            od.pose.pose.orientation.w = 1.0
            w.write(topics["/drone/ground_truth"], serialize_message(od), ns)
            pose = PoseStamped()
            pose.header.stamp = sp.header.stamp
            pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z, pose.pose.orientation.w = \
                map(float, q)
            w.write(topics["/camera/pose"], serialize_message(pose), ns)
    w.close()


def test_chaos_check_judges_the_flown_camera_around_a_camera_controller_restart(tmp_path):
    """The check compared only the first reference the bag holds after the restart with the camera there: 1.43 deg,
    while the camera had swung 8 deg in one pose step before it (flight 314); it now measures the flown camera's
    rate from the kill to 3 s after that reference."""
    import sys
    sys.path.insert(0, str(ROOT / "scripts"))
    from chaos_bag import check_flight
    from chaos_flights import Kill

    kill = Kill("camera_controller", 5.0, 2.0, killed_sim_s=5.0, restarted_sim_s=7.0, restarted=True)
    _camera_restart_bag(tmp_path / "swing.mcap", 8.0)
    figures, violations = check_flight(tmp_path / "swing.mcap", kill)
    assert figures["camera_jump_deg"] < 0.01  # what the first reference alone says
    assert figures["camera_rate_at_rejoin_deg_s"] == pytest.approx(400.0, rel=0.01)
    assert [v for v in violations if "400.0 deg/s around the camera controller's kill" in v], violations
    _camera_restart_bag(tmp_path / "still.mcap", 0.0)
    figures, violations = check_flight(tmp_path / "still.mcap", kill)
    assert figures["camera_rate_at_rejoin_deg_s"] < 0.01
    assert not [v for v in violations if "camera" in v], violations
