"""Online planning over DDS on simulation time (interfaces.md §2.1), one graph shared by the module's flights.

Every node its own process (simulator in lockstep, server, planner in receding horizon, executor, camera controller,
fusion); the test process submits plans (seeded random walks, each starting where the previous flight left the
drone), flies missions and records /mission/flat_setpoint, /trajectory/active and the camera's heading.

- a streaming flight of a long random walk: the mission succeeds, the drone never stops at a lock or sphere
  waypoint, and the executor never needed a provisional tail;
- live amendments: one that moves a waypoint already flown is refused (exit 1, the reason) and changes nothing; one
  that halves the future legs' speeds, moves a future waypoint 3 m and changes a camera behaviour takes over at a
  splice without a jump in any derivative, the drone passes the moved waypoint and ends at the amended plan's end;
- the planner killed during a streaming flight: the drone flies what is committed, then the provisional tail, and
  stops at rest at a waypoint inside the corridor; the mission says it stopped short.
"""
from __future__ import annotations

import copy
import math
import os
import subprocess
import time

import numpy as np
import pytest
import yaml
from rclpy.action import ActionClient
from rclpy.qos import QoSProfile

from conftest import PYTHON, ROOT, NodeProcess, RosClient

from cinecopter_msgs.action import ExecuteMission
from cinecopter_msgs.msg import FlatSetpoint, HeadingReference, PlanningStatus
from cinecopter_msgs.msg import Trajectory as TrajectoryMsg
from cinecopter_msgs.srv import ListFlightPlans, SubmitFlightPlan
from cinecopter_ros.flightplan.api import validate_data
from cinecopter_ros.planning.random_walk import walk_data
from cinecopter_ros.profiles import load_profile
from cinecopter_ros.ros.qos import LATCHED, STREAM

#: The test's recording subscriptions: a stream's reliability with a deep queue, so that this process, slower than
#: the graph in a loaded suite, misses nothing of what it judges (depth 10 lost setpoints there)
RECORDING = QoSProfile(depth=5000, history=STREAM.history, reliability=STREAM.reliability,
                       durability=STREAM.durability)
from cinecopter_ros.ros.trajectory_msgs import trajectory_from_msg

pytestmark = [pytest.mark.graph, pytest.mark.realtime]

CONFIG = ROOT / "config"
HORIZON = 3
AHEAD = 8  # the amendment moves the waypoint this many after the one the drone flies towards
HOME = [0.0, 0.0, 5.0]  # waypoint 0 of every random walk before it is moved to the drone
#: The simulator paced at real time, as a drone flies: the planner must stay ahead of it (in lockstep the graph may
#: run several times faster than real time, a pace no drone flies at; at twice real time the horizon steps of this
#: machine fell behind on the walk's short fast legs).
SIM_RATE = 1.0


def walk_from(waypoints: int, seed: int, start, **edits) -> dict:
    """A random walk moved so that it starts at ``start`` (where the previous flight left the drone)."""
    data = walk_data(waypoints, seed)
    offset = np.asarray(start, float) - np.asarray(data["waypoints"][0]["position"], float)
    for w in data["waypoints"]:
        w["position"] = [round(float(v), 3) for v in np.asarray(w["position"], float) + offset]
    result = validate_data(data)
    assert result.valid, result.errors
    return data


def text_of(data: dict) -> str:
    return yaml.safe_dump(data, sort_keys=False)


def cinecopter(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([PYTHON, "-m", "cinecopter_ros.cli.main", *args], capture_output=True, text=True,
                          timeout=timeout, env=dict(os.environ), cwd=ROOT)


class Graph:
    def __init__(self, tmp):
        self.tmp = tmp
        self.procs: dict[str, NodeProcess] = {}
        for name, module, extra in [
            ("simulator", "simulator", ["-p", f"home:={HOME}", "-p", f"real_time_factor:={SIM_RATE}"]),
            ("flight_plan_server", "flight_plan_server", ["-p", f"store_dir:={tmp / 'plans'}"]),
            ("trajectory_planner", "trajectory_planner", ["-p", f"horizon:={HORIZON}"]),
            ("mission_executor", "mission_executor", []),
            ("camera_controller", "camera_controller", []),
            ("attitude_fusion", "attitude_fusion_node", []),
        ]:
            self.start(name, module, extra)

    def start(self, name: str, module: str, extra: list[str]) -> NodeProcess:
        args = ["-r", f"__node:={name}", "--params-file", str(CONFIG / f"{name}.yaml"), *extra]
        proc = NodeProcess(f"cinecopter_ros.nodes.{module}", args, self.tmp / f"{name}-{len(self.procs)}.log")
        self.procs[name] = proc.start()
        return proc

    def stop(self) -> None:
        for proc in self.procs.values():
            proc.stop()

    def warnings(self, last: int = 12) -> str:
        """The nodes' last warnings and errors: what a failed flight's message shows of the graph (CI keeps no logs)."""
        lines = [f"{name}: {line}" for name, proc in self.procs.items() for line in proc.output().splitlines()
                 if line.startswith(("[WARN]", "[ERROR]")) or "failsafe" in line]
        return "\n".join(lines[-last:])


@pytest.fixture(scope="module")
def graph(ros_domain, tmp_path_factory):
    g = Graph(tmp_path_factory.mktemp("online"))
    yield g
    g.stop()


@pytest.fixture(scope="module")
def client(graph):
    c = Recorder()
    yield c
    c.close()


class Recorder(RosClient):
    """The test's node: records the streams a flight is judged on, sends goals and plans."""

    def __init__(self):
        super().__init__()
        n = self.node
        self.setpoints: list = []
        self.trajectories: list = []
        self.headings: list = []
        self.statuses: list = []
        n.create_subscription(PlanningStatus, "/trajectory/status", self.statuses.append, LATCHED)
        n.create_subscription(FlatSetpoint, "/mission/flat_setpoint", self.setpoints.append, RECORDING)
        n.create_subscription(TrajectoryMsg, "/trajectory/active", self.trajectories.append, LATCHED)
        n.create_subscription(HeadingReference, "/camera/heading_reference", self.headings.append, RECORDING)
        self.action = ActionClient(n, ExecuteMission, "/mission/execute")

    def submit(self, text: str) -> str:
        reply = self.call(SubmitFlightPlan, "/flight_plan/submit",
                          SubmitFlightPlan.Request(plan_text=text, activate=True), timeout=60)
        assert reply.accepted, reply.errors
        return reply.plan_id

    def updates(self, plan_id: str) -> list:
        return [m for m in self.trajectories if m.plan_id == plan_id]

    def wait_trajectory(self, plan_id: str, timeout: float = 120.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not self.updates(plan_id):
            self.executor.spin_once(timeout_sec=0.05)
        assert self.updates(plan_id), f"no trajectory for {plan_id}: " + "; ".join(
            m.message for m in self.statuses if m.plan_id == plan_id)
        return self.updates(plan_id)[0]

    def drone_end(self) -> list[float]:
        """Where the drone holds now: the last reference streamed (home before the first mission)."""
        self.spin_for(0.5)
        if not self.setpoints:
            return HOME
        p = self.setpoints[-1].position
        return [round(p.x, 3), round(p.y, 3), round(p.z, 3)]


class Mission:
    def __init__(self, client: Recorder, plan_id: str):
        self.client = client
        assert client.action.wait_for_server(timeout_sec=30)
        self.feedback: list = []
        self.first_setpoint = len(client.setpoints)
        future = client.action.send_goal_async(ExecuteMission.Goal(plan_id=plan_id),
                                               feedback_callback=lambda m: self.feedback.append(m.feedback))
        client.executor.spin_until_future_complete(future, timeout_sec=30)
        self.handle = future.result()
        assert self.handle.accepted
        self.result_future = self.handle.get_result_async()

    def spin_until(self, predicate, timeout: float = 120.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not self.result_future.done():
            self.client.executor.spin_once(timeout_sec=0.05)
            if self.feedback and predicate(self.feedback[-1]):
                return True
        return False

    def result(self, timeout: float = 400.0):
        self.client.executor.spin_until_future_complete(self.result_future, timeout_sec=timeout)
        assert self.result_future.done(), "no mission result in time"
        self.client.spin_for(0.3)
        return self.result_future.result()

    def setpoints(self) -> list:
        return [m for m in self.client.setpoints[self.first_setpoint:]]


def arrays(setpoints) -> dict:
    """Flat setpoints as arrays, over the instants of the mission (stamps strictly increasing)."""
    t = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in setpoints])
    out = {"t": t, "plan_id": [m.plan_id for m in setpoints]}
    for name in ("position", "velocity", "acceleration", "jerk"):
        out[name] = np.array([[getattr(m, name).x, getattr(m, name).y, getattr(m, name).z] for m in setpoints])
    return out


def path_distance(points, q) -> tuple[float, int]:
    """Distance from ``q`` to the polyline through ``points`` ((n, 3)), and the index of its nearest segment."""
    p0, p1 = points[:-1], points[1:]
    seg = p1 - p0
    u = np.clip(np.einsum("ij,ij->i", np.asarray(q, float) - p0, seg) / np.maximum(np.einsum("ij,ij->i", seg, seg),
                                                                                    1e-18), 0.0, 1.0)
    d = np.linalg.norm(p0 + u[:, None] * seg - q, axis=1)
    k = int(np.argmin(d))
    return float(d[k]), k


def worst_steps(a: dict) -> dict:
    """Largest change per 10 ms of position, velocity, acceleration and jerk (periods the graph skipped count)."""
    periods = np.maximum(np.round(np.diff(a["t"]) / 0.01), 1.0)
    return {name: float((np.linalg.norm(np.diff(a[name], axis=0), axis=1) / periods).max())
            for name in ("position", "velocity", "acceleration", "jerk")}


def where_worst(a: dict, name: str) -> str:
    """Where the largest step of ``name`` is: its stamp and the stamps and values around it (for a failure's message)."""
    periods = np.maximum(np.round(np.diff(a["t"]) / 0.01), 1.0)
    k = int(np.argmax(np.linalg.norm(np.diff(a[name], axis=0), axis=1) / periods))
    around = range(max(0, k - 2), min(len(a["t"]), k + 4))
    return f"{name} at t={a['t'][k]:.3f}: " + "; ".join(
        f"{a['t'][i]:.3f} {np.round(a[name][i], 5).tolist()}" for i in around)


def style_bounds(data: dict, speed: float) -> dict:
    """What the style bounds allow in 10 ms: v_max, a_max, j_max, s_max times the period (1 % margin)."""
    return {"position": speed * 0.01 * 1.01, "velocity": 1.0 * 0.01 * 1.01, "acceleration": 0.3 * 0.01 * 1.01,
            "jerk": 0.5 * 0.01 * 1.01}


def test_streaming_flight_of_a_long_random_walk(graph, client):
    data = walk_from(30, seed=3, start=HOME)
    plan_id = client.submit(text_of(data))
    first = client.wait_trajectory(plan_id)
    mission = Mission(client, plan_id)
    result = mission.result()
    updates = client.updates(plan_id)
    print(f"\nstreaming flight: {len(updates)} publications, first committed {first.committed}/{len(first.pieces)} "
          f"pieces (complete {first.complete}), result: {result.result.message}")
    assert not first.complete and len(updates) > 1 and updates[-1].complete
    committed = [m.committed for m in updates]
    assert committed == sorted(committed)
    assert result.result.success, (result.result.message, graph.warnings())
    assert result.result.plan_id == plan_id and result.result.provisional_tails == 0
    a = arrays(mission.setpoints())
    assert np.all(np.diff(a["t"]) >= 0), f"setpoints out of order at t = {a['t'][np.argmin(np.diff(a['t']))]:.3f} s"
    np.savez(graph.tmp / "streaming_setpoints.npz", **{k: v for k, v in a.items() if k != "plan_id"})
    # never stopped at a lock or sphere waypoint: the reference speed where it passes closest to each of them
    for i, w in enumerate(data["waypoints"][1:-1], start=1):
        d = np.linalg.norm(a["position"] - w["position"], axis=1)
        k = int(np.argmin(d))
        assert np.linalg.norm(a["velocity"][k]) > 0.3, (i, w["type"], float(d[k]))
    np.testing.assert_allclose(a["position"][-1], data["waypoints"][-1]["position"], atol=1e-3)
    s = worst_steps(a)
    bounds = style_bounds(data, max(w["segment"]["speed"] for w in data["waypoints"][1:]))
    assert all(s[k] <= bounds[k] for k in s), (s, bounds, [where_worst(a, k) for k in s if s[k] > bounds[k]])


def amended(data: dict, towards: int) -> tuple[dict, int]:
    """The amendment the issue names: future legs (from towards+6, beyond where the planner's lead puts the
    splice on this loaded machine) at half speed, waypoint towards+AHEAD moved 3 m (made a lock, so the flown path
    must pass it), the leg to it looking at a point instead of along the path. From towards+5, the earliest splice
    fell once, in a whole suite's run, in the first slowed leg, which the drone flew faster than its amended speed,
    and the amendment was refused (as it must be there)."""
    new = copy.deepcopy(data)
    wps = new["waypoints"]
    for w in wps[towards + 6:]:
        w["segment"]["speed"] = round(max(w["segment"]["speed"] / 2, 0.5), 2)
    moved = towards + AHEAD
    wps[moved]["position"] = [round(float(v), 3) for v in np.add(wps[moved]["position"], [0.0, 3.0, 0.0])]
    wps[moved]["type"] = "lock"
    wps[moved].pop("radius", None)
    wps[moved]["segment"]["camera"] = {"yaw": {"poi": {"point": wps[-1]["position"]}}}
    new["name"] += "-amended"
    assert validate_data(new).valid, validate_data(new).errors
    return new, moved


def test_live_amendments_refused_on_the_flown_part_and_spliced_on_the_future(graph, client, tmp_path):
    data = walk_from(26, seed=5, start=client.drone_end())
    plan_id = client.submit(text_of(data))
    client.wait_trajectory(plan_id)
    mission = Mission(client, plan_id)
    assert mission.spin_until(lambda f: f.next_waypoint >= 3)
    towards = mission.feedback[-1].next_waypoint

    # a waypoint already flown moved: refused, with the reason; nothing changes
    bad = copy.deepcopy(data)
    bad["waypoints"][1]["position"][0] += 2.0
    (tmp_path / "bad.yaml").write_text(text_of(bad))
    refused = cinecopter("plan", "submit", str(tmp_path / "bad.yaml"), "--activate", "--live")
    assert refused.returncode == 1 and "waypoint 1 moved by 2.000 m" in refused.stderr, refused.stderr
    listed = client.call(ListFlightPlans, "/flight_plan/list", ListFlightPlans.Request())
    assert listed.active_plan_id == plan_id and len(listed.plan_ids) == len(set(listed.plan_ids))

    # the good one from this process at once (the command line takes seconds to start, the graph flies faster
    # than real time)
    client.spin_for(0.2)
    towards = mission.feedback[-1].next_waypoint
    good, moved = amended(data, towards)
    reply = client.call(SubmitFlightPlan, "/flight_plan/submit",
                        SubmitFlightPlan.Request(plan_text=text_of(good), activate=True, live=True))
    assert reply.accepted, reply.errors
    new_id = reply.plan_id
    result = mission.result()
    planner_said = "; ".join(m.message for m in client.statuses if m.plan_id == new_id and m.state != "planning")
    assert result.result.success, (result.result.message, planner_said, graph.warnings())
    assert result.result.plan_id == new_id, (result.result.message, planner_said)
    flown_ids = [f.plan_id for f in mission.feedback]
    switches = [(a, b) for a, b in zip(flown_ids, flown_ids[1:]) if a != b]
    assert switches == [(plan_id, new_id)], switches
    splice = client.updates(new_id)[0]
    assert splice.splice_from == plan_id and splice.splice_time > 0
    print(f"\nlive amendment: drone towards waypoint {towards}, splice at t = {splice.splice_time:.2f} s on "
          f"{plan_id}, {len(client.updates(new_id))} publications of {new_id}")

    a = arrays(mission.setpoints())
    s = worst_steps(a)
    bounds = style_bounds(data, max(w["segment"]["speed"] for w in data["waypoints"][1:]))
    print(f"worst steps per 10 ms {s}, bounds {bounds}")
    np.savez(graph.tmp / "amended_setpoints.npz", **{k: v for k, v in a.items() if k != "plan_id"},
             trajectory_time=[m.trajectory_time for m in mission.setpoints()])
    assert all(s[k] <= bounds[k] for k in s), (s, bounds, [where_worst(a, k) for k in s if s[k] > bounds[k]])
    # around the splice in particular (within 1 s)
    near = np.abs(np.array([m.trajectory_time for m in mission.setpoints()]) - splice.splice_time) < 1.0
    assert near.sum() > 50
    # a lock waypoint: the reference passes through it, between two setpoints (a fresh-clone run found the nearest
    # sample 0.23 m away, the client's queue then 10 deep: most likely setpoints it lost under load)
    d, k = path_distance(a["position"], good["waypoints"][moved]["position"])
    assert d < 0.02, (d, f"between setpoints at t = {a['t'][k]:.3f} and {a['t'][k + 1]:.3f} s")
    np.testing.assert_allclose(a["position"][-1], good["waypoints"][-1]["position"], atol=1e-3)
    # the camera heading follows without a jump: no step above the camera's rate limit
    rate = math.radians(load_profile("bebop2").camera_rate_deg_s)
    hm = client.headings[-len(a["t"]):]
    h = np.unwrap([m.heading for m in hm])
    th = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in hm])
    np.savez(graph.tmp / "amendment_headings.npz", t=th, h=h, setpoint_t=a["t"])
    # per 10 ms period: a heading message the recorder missed makes one difference span two periods
    steps = np.abs(np.diff(h)) / np.maximum(np.round(np.diff(th) / 0.01), 1.0)
    k = int(np.argmax(steps))
    assert steps.max() <= rate * 0.01 * 1.05, (
        f"heading step {np.degrees(h[k + 1] - h[k]):.2f} deg at t = {th[k]:.2f} s (splice at "
        f"{splice.splice_time:.2f} s of trajectory time): " + ", ".join(
            f"{th[i]:.2f} {np.degrees(h[i]):.2f}" for i in range(max(0, k - 3), min(len(h), k + 4))))


def test_planner_killed_mid_stream_stops_the_drone_at_rest_on_the_tail(graph, client):
    data = walk_from(120, seed=7, start=client.drone_end())
    plan_id = client.submit(text_of(data))
    first = client.wait_trajectory(plan_id)
    mission = Mission(client, plan_id)
    # killed once the mission runs (its first feedback): the executor has the trajectory then (the goal may reach
    # it before the first publication does on a loaded machine, and a dead planner's latched publication is gone
    # with it). Not later: every piece committed meanwhile is flown before the stop (167 s when it waited for the
    # trajectory time to move, beside the other tests)
    assert mission.spin_until(lambda f: True, timeout=60.0), "the mission never started"
    graph.procs["trajectory_planner"].kill()
    client.spin_for(0.5)
    last = client.updates(plan_id)[-1]
    assert not last.complete, "the planner planned the whole plan before it was killed: use a longer plan"
    result = mission.result()
    print(f"\nplanner killed after {len(client.updates(plan_id))} publications ({last.committed} pieces committed): "
          f"{result.result.message}")
    assert not result.result.success and "stopped short" in result.result.message
    assert result.result.provisional_tails == 1
    a = arrays(mission.setpoints())
    end = a["position"][-1]
    assert np.linalg.norm(a["velocity"][-1]) == 0.0
    # at rest where a published trajectory's provisional tail ends: a waypoint, inside the corridor
    ends = [trajectory_from_msg(m).evaluate(m.pieces[-1].t_start + m.pieces[-1].duration)
            for m in client.updates(plan_id)]
    assert min(np.linalg.norm(e - end) for e in ends) < 1e-6
    positions = np.array([w["position"] for w in data["waypoints"]])
    k = int(np.argmin(np.linalg.norm(positions - end, axis=1)))
    assert np.linalg.norm(positions[k] - end) < 1e-3 and 1 <= k < len(positions) - 1
    flight = [m for m in mission.setpoints() if m.trajectory_time > 0]  # after an approach leg, if any
    s = worst_steps(arrays(flight))
    bounds = style_bounds(data, max(w["segment"]["speed"] for w in data["waypoints"][1:]))
    assert all(s[k] <= bounds[k] for k in s), (s, bounds)
