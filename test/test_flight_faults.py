"""Faults during a simulated flight, every node its own process over DDS on simulation time.

- killing the planner mid-mission does not disturb the flight (the executor latched the trajectory);
- killing the camera controller and the fusion: the autopilot turns to the heading of /mission/setpoint;
- killing the executor: hover failsafe; the simulator keeps publishing the clock and the odometry;
- a NaN or jumping reference: the autopilot holds the last safe setpoint and says so.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.action import ActionClient
from rosgraph_msgs.msg import Clock

from conftest import ROOT, wait_until

from cinecopter_msgs.action import ExecuteMission
from cinecopter_msgs.msg import FlatSetpoint
from cinecopter_msgs.srv import SubmitFlightPlan
from cinecopter_ros.ros.qos import STREAM

pytestmark = pytest.mark.graph  # starts DDS processes: not in scripts/test --fast

CONFIG = ROOT / "config"
PLAN = (CONFIG / "plans" / "example1.yaml").read_text()


def node(start_node, name: str, module: str, *extra: str):
    return start_node(f"cinecopter_ros.nodes.{module}", "-r", f"__node:={name}",
                      "--params-file", str(CONFIG / f"{name}.yaml"), *extra)


def diagnostics(client, seconds: float = 1.0) -> list[dict]:
    msgs = client.collect(DiagnosticArray, "/diagnostics", STREAM, until=lambda m: False, timeout=seconds)
    out = []
    for m in msgs:
        for s in m.status:
            d = {kv.key: kv.value for kv in s.values}
            d["status"] = s.message
            out.append(d)
    return out


class Mission:
    """A goal sent from the test process, with its feedback."""

    def __init__(self, client):
        self.client = client
        self.action = ActionClient(client.node, ExecuteMission, "/mission/execute")
        assert self.action.wait_for_server(timeout_sec=30)
        self.feedback: list = []
        future = self.action.send_goal_async(ExecuteMission.Goal(plan_id=""),
                                             feedback_callback=lambda m: self.feedback.append(m.feedback))
        client.executor.spin_until_future_complete(future, timeout_sec=30)
        self.handle = future.result()
        assert self.handle.accepted
        self.result_future = self.handle.get_result_async()

    def spin_until_trajectory_time(self, t: float, timeout: float = 120.0) -> float:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not self.result_future.done():
            self.client.executor.spin_once(timeout_sec=0.05)
            if self.feedback and self.feedback[-1].trajectory_time >= t:
                return self.feedback[-1].trajectory_time
        return self.feedback[-1].trajectory_time if self.feedback else -1.0

    def result(self, timeout: float = 180.0):
        self.client.executor.spin_until_future_complete(self.result_future, timeout_sec=timeout)
        return self.result_future.result() if self.result_future.done() else None


@pytest.fixture
def flight(start_node, tmp_path, ros_client):
    procs = {
        "simulator": node(start_node, "simulator", "simulator", "-p", "home:=[0.0,0.0,3.0]"),
        "flight_plan_server": node(start_node, "flight_plan_server", "flight_plan_server",
                                   "-p", f"store_dir:={tmp_path / 'plans'}"),
        "trajectory_planner": node(start_node, "trajectory_planner", "trajectory_planner"),
        "mission_executor": node(start_node, "mission_executor", "mission_executor"),
        "camera_controller": node(start_node, "camera_controller", "camera_controller"),
        "attitude_fusion": node(start_node, "attitude_fusion", "attitude_fusion_node"),
    }
    reply = ros_client.call(SubmitFlightPlan, "/flight_plan/submit", SubmitFlightPlan.Request(plan_text=PLAN, activate=True),
                            timeout=60)
    assert reply.accepted, reply.errors
    # the executor must have latched the trajectory before a goal can fly it
    from cinecopter_msgs.msg import PlanningStatus
    from cinecopter_ros.ros.qos import LATCHED
    ready = ros_client.collect(PlanningStatus, "/trajectory/status", LATCHED,
                               until=lambda m: any(s.state == "ready" for s in m), timeout=90)
    assert any(s.state == "ready" for s in ready), procs["trajectory_planner"].output()
    time.sleep(1.0)
    return procs


def test_planner_and_camera_die_mid_mission_and_the_flight_goes_on(flight, ros_client):
    mission = Mission(ros_client)
    assert mission.spin_until_trajectory_time(3.0) >= 3.0
    flight["trajectory_planner"].kill()
    before = diagnostics(ros_client, 1.0)
    assert before and before[-1]["heading_source"] == "camera", before[-1:]
    assert mission.spin_until_trajectory_time(7.0) >= 7.0
    flight["camera_controller"].kill()
    flight["attitude_fusion"].kill()
    mission.spin_until_trajectory_time(9.0)
    after = diagnostics(ros_client, 2.0)
    assert after and after[-1]["heading_source"] == "setpoint", after[-1:]
    result = mission.result()
    assert result is not None and result.result.success, result
    worst = diagnostics(ros_client, 1.0)[-1]
    assert float(worst["max_position_error"]) < 0.15 and float(worst["max_thrust_direction_error"]) < 0.25
    assert flight["simulator"].alive() and flight["mission_executor"].alive()


def test_executor_dies_mid_mission_hover_failsafe(flight, ros_client):
    mission = Mission(ros_client)
    assert mission.spin_until_trajectory_time(4.0) >= 4.0
    flight["mission_executor"].kill()
    # the simulator keeps the clock going (a dead publisher is dropped from the lockstep) and hovers
    clocks = ros_client.collect(Clock, "/clock", STREAM, until=lambda m: len(m) > 300, timeout=30)
    assert len(clocks) > 300
    diag = diagnostics(ros_client, 2.0)
    assert diag and diag[-1]["status"].startswith("hover_failsafe"), diag[-1:]
    # the true state (/drone/odom is the estimate: its velocity noise alone reaches 0.05 m/s)
    odom = ros_client.collect(Odometry, "/drone/ground_truth", STREAM, until=lambda m: len(m) > 50, timeout=30)
    v = np.array([[o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.linear.z] for o in odom[-10:]])
    assert np.linalg.norm(v, axis=1).max() < 0.05  # braked to a hover
    assert flight["simulator"].alive()
    # and its log says when and why, with the last setpoint it took
    log = flight["simulator"].output()
    assert "hover failsafe at t = " in log and "hover_failsafe:stale_setpoint (last setpoint taken: t = " in log, \
        log[-2000:]


def test_a_mission_the_autopilot_stops_following_is_abandoned_where_the_drone_hovers(flight, ros_client):
    """The executor frozen 4 s (SIGSTOP) mid-flight in lockstep: the simulator drops it after 1 s of wall time and
    flies on, the autopilot hovers on its failsafe, and the executor's references resume seconds further along the
    trajectory, past the hover point: refused as a jump, for good (the failsafe latches; frozen 2 s, the references
    resumed behind the hover point and passed within its 0.5 m, and the flight went on). The executor used to stream the rest of the
    mission nobody followed and report success (only `fly` watched the autopilot; `mission start --wait` did not).
    It now abandons the mission with the autopilot's reason, holding where the drone hovers, and flies the next."""
    import os
    import signal

    mission = Mission(ros_client)
    assert mission.spin_until_trajectory_time(3.0) >= 3.0
    pid = flight["mission_executor"].proc.pid
    os.kill(pid, signal.SIGSTOP)
    try:
        ros_client.spin_for(4.0)
    finally:
        os.kill(pid, signal.SIGCONT)
    result = mission.result(timeout=120)
    assert result is not None and not result.result.success, result
    message = result.result.message
    assert "abandoned" in message and "autopilot hovers on its failsafe" in message and "jump" in message, message
    # held where the drone hovers: the autopilot takes the executor's references again
    assert wait_until(lambda: any(d.get("failsafe") == "false" for d in diagnostics(ros_client, 1.0)), timeout=30)
    second = Mission(ros_client)
    result = second.result()
    assert result is not None and result.result.success, result
    assert flight["mission_executor"].output().count(": approach, ") == 1  # flown from where the drone hovered


def test_nan_and_jumping_references_hold_the_last_safe_setpoint(start_node, ros_client):
    """The test process streams hover setpoints in lockstep with /clock, then NaN ones, then a 27 m jump."""
    home = [1.0, 2.0, 3.0]
    node(start_node, "simulator", "simulator", "-p", "home:=[1.0,2.0,3.0]")
    pub = ros_client.node.create_publisher(FlatSetpoint, "/mission/flat_setpoint", STREAM)
    plan = {"position": home, "ticks": 0}

    def on_clock(msg: Clock) -> None:
        out = FlatSetpoint(plan_id="test")
        out.header.stamp = msg.clock
        out.position.x, out.position.y, out.position.z = plan["position"]
        pub.publish(out)
        plan["ticks"] += 1

    ros_client.node.create_subscription(Clock, "/clock", on_clock, STREAM)
    rejected: list[str] = []
    ros_client.node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: rejected.extend(kv.value for st in m.status for kv in st.values if kv.key == "last_rejected_reference"),
        STREAM)
    deadline = time.monotonic() + 30
    while (plan["ticks"] < 50 or not rejected) and time.monotonic() < deadline:  # discovery, then good setpoints
        ros_client.spin_for(0.1)
    assert plan["ticks"] >= 50 and rejected == [""] * len(rejected), rejected
    seen: dict[str, set] = {}
    for phase, position in (("non_finite", [math.nan, 2.0, 3.0]), ("good", home), ("jump", [1.0, 2.0, 30.0])):
        plan["position"] = position
        start = len(rejected)
        ros_client.spin_for(1.5)
        seen[phase] = set(rejected[start:])
    assert plan["ticks"] > 100
    assert "/mission/flat_setpoint: holding_last_safe_setpoint:non_finite" in seen["non_finite"], seen
    assert "/mission/flat_setpoint: holding_last_safe_setpoint:jump" in seen["jump"], seen
    odom = ros_client.collect(Odometry, "/drone/odom", STREAM, until=lambda m: len(m) > 20, timeout=30)
    p = odom[-1].pose.pose.position
    assert np.linalg.norm([p.x - 1.0, p.y - 2.0, p.z - 3.0]) < 0.1  # neither NaN nor the jump was flown


def test_the_executor_takes_the_odometry_between_missions_only_and_flies_the_next_one(flight, ros_client):
    def executor_reads_odometry() -> bool:
        ros_client.spin_for(0.05)
        return any(i.node_name == "mission_executor_action"
                   for i in ros_client.node.get_subscriptions_info_by_topic("/drone/odom"))

    assert wait_until(executor_reads_odometry, timeout=10)  # discovery of the whole graph may still be going on
    first = Mission(ros_client)
    assert first.spin_until_trajectory_time(2.0) >= 2.0
    assert wait_until(lambda: not executor_reads_odometry(), timeout=10)  # mid-flight: no 50 Hz stream taken
    result = first.result()
    assert result is not None and result.result.success, result
    assert wait_until(executor_reads_odometry, timeout=10)
    # the drone ended the plan far from waypoint 0: the next mission needs the fresh position to fly back first
    second = Mission(ros_client)
    result = second.result()
    assert result is not None and result.result.success, result
    log = flight["mission_executor"].output()
    # the first starts at waypoint 0 (flight, or a pre-roll while the camera controller answers), the second flies back
    assert log.count(": flight, ") + log.count(": preroll, ") == 1 and log.count(": approach, ") == 1, log


def test_sensor_dropout_hover_failsafe_on_the_last_estimate_reported_on_diagnostics(start_node, ros_client):
    """No position fix for 0.5 s (from 8 s of simulation time): the autopilot holds hover on its dead-reckoned
    estimate and says so on /diagnostics; the true state (/drone/ground_truth) stays where it hovered."""
    home = [1.0, 2.0, 3.0]
    sim = node(start_node, "simulator", "simulator", "-p", "home:=[1.0,2.0,3.0]", "-p", "sensor_dropouts:=[8.0,0.5]")
    pub = ros_client.node.create_publisher(FlatSetpoint, "/mission/flat_setpoint", STREAM)
    seen = {"ticks": 0, "clock": 0.0}

    def on_clock(msg: Clock) -> None:  # hover setpoints in lockstep with the clock
        out = FlatSetpoint(plan_id="test")
        out.header.stamp = msg.clock
        out.position.x, out.position.y, out.position.z = home
        pub.publish(out)
        seen["ticks"] += 1
        seen["clock"] = msg.clock.sec + msg.clock.nanosec * 1e-9

    statuses: list = []
    truth: list = []
    ros_client.node.create_subscription(Clock, "/clock", on_clock, STREAM)
    ros_client.node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: statuses.extend((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, s.message,
                                   {kv.key: kv.value for kv in s.values}) for s in m.status), STREAM)
    ros_client.node.create_subscription(
        Odometry, "/drone/ground_truth",
        lambda m: truth.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.pose.pose.position)), STREAM)
    deadline = time.monotonic() + 90
    while seen["clock"] < 11.0 and time.monotonic() < deadline:
        ros_client.spin_for(0.1)
    assert seen["clock"] >= 11.0, sim.output()
    lost = [(t, v) for t, message, v in statuses if message == "hover_failsafe:no_position_fix"]
    assert lost, sorted({m for _, m, _ in statuses})
    assert all(v["failsafe"] == "true" and float(v["fix_age"]) > 0.2 for _, v in lost)
    assert 8.2 <= min(t for t, _ in lost) <= 8.6
    assert all(message != "hover_failsafe:no_position_fix" for t, message, _ in statuses if 5.0 < t < 8.0)
    near = [np.linalg.norm([p.x - home[0], p.y - home[1], p.z - home[2]]) for t, p in truth if t > 6.0]
    assert near and max(near) < 0.2, max(near)
