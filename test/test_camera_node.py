"""The camera controller node as its own process over DDS: driven by a plan, a trajectory and flat setpoints."""
from __future__ import annotations

import contextlib
import math
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from conftest import wait_until

from cinecopter_msgs.msg import CameraReference, FlatSetpoint, HeadingReference
from geometry_msgs.msg import PoseStamped
from cinecopter_ros.camera.controller import CameraController, CameraControlConfig
from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.planning.backends import plan_with
from cinecopter_ros.profiles import load_profile
from cinecopter_ros.ros.flightplan_msgs import plan_to_msg
from cinecopter_ros.ros.qos import LATCHED, STREAM
from cinecopter_ros.ros.trajectory_msgs import trajectory_to_msg

# DDS processes (not in scripts/test --fast) that mostly wait on the wall clock for discovery and paced references
# (0.4 of a core in all): scripts/test runs them beside the lockstep flights
pytestmark = [pytest.mark.graph, pytest.mark.realtime]

ROOT = Path(__file__).resolve().parents[1]
NODE = "cinecopter_ros.nodes.camera_controller"
PARAMS = "config/camera_controller.yaml"
PLAN = (ROOT / "config" / "plans" / "example1.yaml").read_text()


def _stamp(msg, k):
    msg.header.stamp.sec, msg.header.stamp.nanosec = 50 + k // 100, (k % 100) * 10_000_000


def _k(stamp):
    return (stamp.sec - 50) * 100 + round(stamp.nanosec / 10_000_000)


class Rig:
    def __init__(self, client):
        from cinecopter_msgs.msg import FlightPlan
        from cinecopter_msgs.msg import Trajectory as TrajectoryMsg

        n = client.node
        self.client = client
        self.plan_pub = n.create_publisher(FlightPlan, "/flight_plan/active", LATCHED)
        self.traj_pub = n.create_publisher(TrajectoryMsg, "/trajectory/active", LATCHED)
        self.sp = n.create_publisher(FlatSetpoint, "/mission/flat_setpoint", STREAM)
        self.pose = n.create_publisher(PoseStamped, "/camera/pose", STREAM)
        self.heading, self.camera = {}, {}
        n.create_subscription(HeadingReference, "/camera/heading_reference",
                              lambda m: self.heading.setdefault(_k(m.header.stamp), m), STREAM)
        n.create_subscription(CameraReference, "/camera/reference",
                              lambda m: self.camera.setdefault(_k(m.header.stamp), m), STREAM)

    def connected(self, timeout=20.0):
        def ok():
            self.client.spin_for(0.05)
            return self.sp.get_subscription_count() > 0 and self.client.node.count_publishers(
                "/camera/heading_reference") > 0 and self.client.node.count_publishers("/camera/reference") > 0
        assert wait_until(ok, timeout), "camera controller not discovered"
        self.client.spin_for(0.3)

    def camera_at(self, R) -> None:
        """The actual camera (/camera/pose, as the simulator publishes it) at the orientation R (3x3)."""
        q = Rotation.from_matrix(R).as_quat()
        m = PoseStamped()
        m.header.frame_id = "map"
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = map(float, q)
        assert wait_until(lambda: (self.client.spin_for(0.05), self.pose.get_subscription_count() > 0)[1], 20)
        for _ in range(5):
            self.pose.publish(m)
            self.client.spin_for(0.05)

    def step(self, k, trajectory_time, plan_id="plan-1", traj=None, timeout=5.0):
        m = FlatSetpoint(plan_id=plan_id, trajectory_time=float(trajectory_time))
        _stamp(m, k)
        m.header.frame_id = "map"
        if traj is not None:
            p, v, a = (traj.evaluate(trajectory_time, q) for q in range(3))
            m.position.x, m.position.y, m.position.z = map(float, p)
            m.velocity.x, m.velocity.y, m.velocity.z = map(float, v)
            m.acceleration.x, m.acceleration.y, m.acceleration.z = map(float, a)
        self.sp.publish(m)
        deadline = time.monotonic() + timeout
        while (k not in self.heading or k not in self.camera) and time.monotonic() < deadline:
            self.client.executor.spin_once(timeout_sec=0.01)
        return k in self.heading and k in self.camera


def ready_rig(start_node, ros_client):
    """The node started and connected, example 1's plan and trajectory latched, its references built:
    (validation result, trajectory, node, rig)."""
    result = parse_and_validate(PLAN)
    traj = plan_with("bspline", result.prepared).trajectory
    node = start_node(NODE, "--params-file", PARAMS)
    rig = Rig(ros_client)
    rig.connected()
    rig.plan_pub.publish(plan_to_msg(result, "plan-1", PLAN))
    rig.traj_pub.publish(trajectory_to_msg(traj, "plan-1"))
    assert wait_until(lambda: (ros_client.spin_for(0.05), "camera references ready" in node.output())[1], 30), \
        node.output()
    return result, traj, node, rig


def test_publishes_the_nmfc_heading_and_camera_reference_for_each_setpoint(start_node, ros_client):
    result, traj, node, rig = ready_rig(start_node, ros_client)
    # the same controller in this process, stepped at the same trajectory times, gives the same references
    core = CameraController(result.plan, traj, load_profile("bebop2"),
                            CameraControlConfig.from_yaml(ROOT / "config" / "camera_mpc.yaml"))
    # the actual camera on the shot's start: both start from it (the node holds the shot's start until it knows it)
    core.start_from(core.start_orientation())
    rig.camera_at(core.start_orientation())
    times = np.concatenate([np.zeros(20), np.arange(0.0, 4.0, 0.01), np.arange(10.0, 12.0, 0.01)])
    for k, t in enumerate(times):
        assert rig.step(k, t, traj=traj), f"no reference for setpoint {k}\n{node.output()}"
        c = core.step(t)
        h, cam = rig.heading[k], rig.camera[k]
        assert math.remainder(h.heading - c.heading, 2 * math.pi) == 0.0 or \
            abs(math.remainder(h.heading - c.heading, 2 * math.pi)) < 1e-9
        assert abs(h.yaw_rate - c.yaw_rate) < 1e-9 and abs(h.feedforward - c.feedforward) < 1e-9
        q = [cam.orientation.x, cam.orientation.y, cam.orientation.z, cam.orientation.w]
        np.testing.assert_allclose(Rotation.from_quat(q).as_matrix(), c.orientation, atol=1e-9)
        assert abs(cam.zoom - c.zoom) < 1e-9
        w = np.array([cam.angular_velocity.x, cam.angular_velocity.y, cam.angular_velocity.z])
        assert np.degrees(np.linalg.norm(w)) <= 20.0
        assert h.header.stamp == cam.header.stamp and h.header.frame_id == "map"
    assert -math.pi <= min(h.heading for h in rig.heading.values())
    assert max(h.heading for h in rig.heading.values()) <= math.pi  # wrapped on the topic


@contextlib.contextmanager
def deaf_filming_node(ros_client, rig, orientation: Rotation):
    """Another node than the rig films (publishes /camera/pose at ``orientation``) and does not listen to the
    references yet; ``listen()`` subscribes it to both."""
    ros_client.node.destroy_publisher(rig.pose)  # the rig listens to the references: here another node films
    film = ros_client.rclpy.create_node("film", context=ros_client.context, start_parameter_services=False)
    ros_client.executor.add_node(film)
    try:
        pose = film.create_publisher(PoseStamped, "/camera/pose", STREAM)
        m = PoseStamped()
        m.header.frame_id = "map"
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = map(
            float, orientation.as_quat())
        assert wait_until(lambda: (ros_client.spin_for(0.05), pose.get_subscription_count() > 0)[1], 20)
        for _ in range(5):
            pose.publish(m)
            ros_client.spin_for(0.05)

        def listen():
            film.create_subscription(CameraReference, "/camera/reference", lambda _: None, STREAM)
            film.create_subscription(HeadingReference, "/camera/heading_reference", lambda _: None, STREAM)
        yield listen
    finally:
        ros_client.executor.remove_node(film)
        film.destroy_node()


def test_the_shot_starts_only_once_the_camera_hears_the_references(start_node, ros_client):
    """The node that films (publisher of /camera/pose) must have subscribed to the references, as this node's
    discovery sees it, before the shot starts: references it does not hear would leave the camera behind, then jump."""
    result, traj, node, rig = ready_rig(start_node, ros_client)
    start = CameraController(result.plan, traj, load_profile("bebop2"),
                             CameraControlConfig.from_yaml(ROOT / "config" / "camera_mpc.yaml")).start_orientation()
    with deaf_filming_node(ros_client, rig, Rotation.from_matrix(start)) as listen:
        # the filming node does not listen: the shot's start is held, and nothing is published meanwhile
        assert not any(rig.step(k, 0.0, traj=traj, timeout=0.3) for k in range(10))
        assert not rig.camera and not rig.heading
        assert "shot start held until the camera's node subscribes to /camera/reference" in node.output()
        listen()
        assert wait_until(lambda: rig.step(10, 0.0, traj=traj, timeout=0.3), 20), node.output()
        assert all(rig.step(k, 0.01 * (k - 10), traj=traj) for k in range(11, 40))
        q = rig.camera[10].orientation
        # from the actual camera, on the shot's start
        angle = (Rotation.from_matrix(start).inv() * Rotation.from_quat([q.x, q.y, q.z, q.w])).magnitude()
        assert np.degrees(angle) < 0.5


def test_a_controller_started_mid_flight_resumes_only_from_the_actual_camera(start_node, ros_client):
    """A camera controller (re)started mid-flight whose /camera/pose is not there yet (discovery after a restart):
    no camera reference until it is, then the references start from where the camera is, not from the plan's."""
    _, traj, node, rig = ready_rig(start_node, ros_client)
    for k in range(10):
        rig.step(k, 5.0 + 0.01 * k, traj=traj, timeout=0.3)
    assert not rig.camera, "a camera reference before the camera was known"
    assert "references held until the first /camera/pose" in node.output()
    away = Rotation.from_euler("ZYX", [2.0, 0.3, 0.0]).as_matrix()  # far from the plan's camera at t = 5 s
    rig.camera_at(away)
    assert wait_until(lambda: rig.step(10, 5.1, traj=traj, timeout=0.3), 20), node.output()
    q = rig.camera[10].orientation
    angle = (Rotation.from_matrix(away).inv() * Rotation.from_quat([q.x, q.y, q.z, q.w])).magnitude()
    assert np.degrees(angle) < 0.5  # from the actual camera (then turned at the rate limit)


def test_a_controller_started_mid_flight_resumes_only_once_the_camera_hears_it(start_node, ros_client):
    """Mid-flight too, the node that films must hear the references before they resume: a restarted controller whose
    publishers had not matched the simulator yet walked its output from the camera at the rate limit unheard, and the
    camera met it 1.6 and 4.4 deg away (chaos flights 205, 221). Until then the camera is held where it films."""
    _, traj, node, rig = ready_rig(start_node, ros_client)
    away = Rotation.from_euler("ZYX", [2.0, 0.3, 0.0])  # far from the plan's camera at t = 5 s
    with deaf_filming_node(ros_client, rig, away) as listen:
        for k in range(20):
            rig.step(k, 5.0 + 0.01 * k, traj=traj, timeout=0.3)
        assert "references held until the camera's node subscribes to /camera/reference" in node.output()
        held = [np.degrees((away.inv() * Rotation.from_quat([c.orientation.x, c.orientation.y, c.orientation.z,
                                                             c.orientation.w])).magnitude()) for c in rig.camera.values()]
        assert held and max(held) < 1e-6, held  # held where it films, not walked towards the plan's camera
        listen()
        def quat(c):
            return Rotation.from_quat([c.orientation.x, c.orientation.y, c.orientation.z, c.orientation.w])

        resumed, k = None, 20
        while k < 1000 and (resumed is None or k < resumed + 20):
            if rig.step(k, 5.0 + 0.01 * k, traj=traj, timeout=0.3) and resumed is None \
                    and np.degrees((away.inv() * quat(rig.camera[k])).magnitude()) > 1e-6:
                resumed = k
            k += 1
        assert resumed is not None, node.output()
        out = [quat(c) for j, c in sorted(rig.camera.items()) if j >= resumed - 1]
        steps = [np.degrees((a.inv() * b).magnitude()) for a, b in zip(out, out[1:])]
        rate = load_profile("bebop2").camera_rate_deg_s
        assert max(steps) <= rate * 0.01 + 1e-6, steps  # from where it was held, at the rate limit at most
        assert np.degrees((away.inv() * out[-1]).magnitude()) > 1.0  # and it did resume towards the plan's camera


def test_without_plan_or_trajectory_the_camera_is_held_still(start_node, ros_client):
    node = start_node(NODE, "--params-file", PARAMS)
    rig = Rig(ros_client)
    rig.connected()
    # at the shot's start nothing is published: the executor holds the trajectory until the references come
    start = FlatSetpoint(plan_id="unknown", trajectory_time=0.0, heading=0.8)
    _stamp(start, 100)
    rig.sp.publish(start)
    ros_client.spin_for(1.0)
    assert not rig.heading and not rig.camera
    assert "shot start held until its camera references" in node.output()
    def hold_step(k, answers):
        msg = FlatSetpoint(plan_id="unknown", trajectory_time=(k + 1) * 0.01, heading=0.8)
        _stamp(msg, k)
        rig.sp.publish(msg)
        deadline = time.monotonic() + 5
        while k not in answers and time.monotonic() < deadline:
            ros_client.executor.spin_once(timeout_sec=0.01)
        assert k in answers, node.output()

    for k in range(30):
        hold_step(k, rig.heading)
    headings = {round(h.heading, 12) for h in rig.heading.values()}
    assert headings == {0.8}  # held at the setpoint heading, no motion
    # the camera that films unknown (no /camera/pose yet: a node restarted mid-flight): no camera reference, so the
    # gimbal keeps its last one instead of being sent level; once known, the camera is held where it films
    assert not rig.camera
    pitched = Rotation.from_euler("ZYX", [0.8, 0.4, 0.0]).as_matrix()
    rig.camera_at(pitched)
    for k in range(30, 40):
        hold_step(k, rig.camera)
        q = rig.camera[k].orientation
        angle = (Rotation.from_matrix(pitched).inv() * Rotation.from_quat([q.x, q.y, q.z, q.w])).magnitude()
        assert np.degrees(angle) < 1e-6
    assert all(h.yaw_rate == 0.0 and h.feedforward == 0.0 for h in rig.heading.values())
    assert "no flight plan" in node.output()  # the condition is reported
    assert node.alive()
