"""The camera that films, measured on /camera/pose of whole `cinecopter fly` flights (real nodes over DDS, sim time).

Every example plan, among them orbit_poi (start_camera 90 deg off the first POI direction): the norm of the camera's
angular rate <= 20 deg/s at every instant of the recorded /camera/pose, from its first message to its last. A subject
walking at 1.4 m/s with turns and a pause, filmed from 12-25 m: framing error against its TRUE position rms < 2 deg,
max < 5 deg after lock-on. A subject that never appears: the camera looks at the plan's point and /diagnostics says so.
"""
from __future__ import annotations

import json
import os
import subprocess
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from conftest import ROOT, fly, fly_argv, fly_once, fresh_domain_id
from cinecopter_ros.mission.summary import flown_camera_summary

pytestmark = pytest.mark.graph  # every test here flies the whole graph (cinecopter fly)

PLANS = sorted((ROOT / "config" / "plans").glob("*.yaml"))
WALKER = ROOT / "config" / "subjects" / "walker.yaml"
LOCK_ON_S = 1.0


def camera_samples(bag) -> np.ndarray:
    """Rows (t, x, y, z, qx, qy, qz, qw) of the recorded /camera/pose, in bag order."""
    cam = []
    with open(bag, "rb") as f:
        for _, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/camera/pose"]):
            p, q = m.pose.position, m.pose.orientation
            cam.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, p.x, p.y, p.z, q.x, q.y, q.z, q.w))
    return np.array(cam)


def subject_diagnostics(bag, name: str, stamped: bool = False) -> list:
    """(level, message) of each camera_controller/subject/NAME status, with its stamp (s) first if ``stamped``."""
    out = []
    with open(bag, "rb") as f:
        for _, _, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/diagnostics"]):
            for st in msg.status:
                if st.name == f"camera_controller/subject/{name}":
                    level = int.from_bytes(st.level, "little") if isinstance(st.level, bytes) else int(st.level)
                    t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                    out.append((t, level, st.message) if stamped else (level, st.message))
    return out


def mission_end(bag) -> float:
    """Stamp (s) of the last /mission/flat_setpoint in flight (trajectory time still advancing)."""
    last, end = None, None
    with open(bag, "rb") as f:
        for _, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/mission/flat_setpoint"]):
            if last is None or m.trajectory_time > last:
                last, end = m.trajectory_time, m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
    return end


@pytest.mark.parametrize("plan", PLANS, ids=lambda p: p.stem)
def test_flown_camera_rate_norm_never_exceeds_20_deg_s(tmp_path_factory, plan):
    args = ("--target", f"walker={WALKER}") if plan.stem == "follow_walker" else ()
    code, doc, err, _ = fly_once(tmp_path_factory, plan, *args)
    assert code == 0, err[-2000:]
    s = doc["summary"]
    print(f"{plan.stem}: flown camera max rate {s['max_camera_rate_deg_s']:.3f} deg/s, max angular acceleration "
          f"{s['max_camera_acceleration_deg_s2']:.1f} deg/s^2 over {s['camera_pose_samples']} poses, pre-roll "
          f"{s.get('preroll_s', 0):.2f} s, POI framing rms {s['poi_framing_rms_deg']:.3f} max "
          f"{s['poi_framing_max_deg']:.3f} deg")
    assert s["camera_pose_samples"] > 50 * s["flight_sim_time_s"] * 0.9  # first to last, the whole flight
    assert s["max_camera_rate_deg_s"] <= 20.0
    if plan.stem == "orbit_poi":
        # 90 deg off: the camera turned during a pre-roll, the drone hovering, and the shot is framed from its start
        assert s["preroll_s"] > 3.0  # (from the first setpoint the bag holds)
        assert s["poi_framing_max_deg"] < 1.0


def test_following_a_walking_subject_frames_its_true_position(tmp_path_factory):
    # the flight the rate test above judged (the same arguments): flown once
    code, doc, err, bag = fly_once(tmp_path_factory, ROOT / "config/plans/follow_walker.yaml", "--target",
                                f"walker={WALKER}")
    assert code == 0, err[-2000:]
    s = flown_camera_summary(bag, lock_on_s=LOCK_ON_S)
    print(f"walker in the graph: framing rms {s['poi_framing_rms_deg']:.3f} deg, max {s['poi_framing_max_deg']:.3f} "
          f"deg over {s['poi_framing_samples']} poses; camera max rate {s['max_camera_rate_deg_s']:.2f} deg/s")
    assert s["poi_framing_samples"] > 1500
    assert s["poi_framing_rms_deg"] < 2.0 and s["poi_framing_max_deg"] < 5.0
    assert s["max_camera_rate_deg_s"] <= 20.0
    # until the mission's end (after it, fly stops the graph, the target node first: its poses stop)
    end = mission_end(bag)
    diags = [(level, text) for t, level, text in subject_diagnostics(bag, "walker", stamped=True) if t <= end]
    assert diags and diags[-1][0] == 0 and "tracking walker" in diags[-1][1]


def test_a_subject_that_never_appears_is_replaced_by_the_plans_point(tmp_path):
    bag = tmp_path / "nobody.mcap"
    code, doc, err = fly(ROOT / "config/plans/follow_walker.yaml", bag)
    assert code == 0, err[-2000:]
    s = doc["summary"]
    assert s["max_camera_rate_deg_s"] <= 20.0
    diags = subject_diagnostics(bag, "walker")
    assert diags and all(level == 1 and "no pose yet" in text and "looks at the plan's point" in text
                         for level, text in diags)
    # the camera looked at the point all along: the framing error against it is that of a static POI shot
    from cinecopter_ros.mission.summary import camera_framing_errors
    c = camera_samples(bag)
    inside = c[:, 0] > c[0, 0] + 2.0
    e = camera_framing_errors(c[inside, 0], c[inside, 1:4], c[inside, 4:8], np.ones(inside.sum(), int),
                              {1: np.array([0.0, 0.0, 1.0])}, {})
    assert np.degrees(np.nanmax(e)) < 1.0


def test_bad_subject_poses_in_the_graph_are_rejected_and_the_camera_holds_its_course(tmp_path):
    """A tracker of our own publishes the walker on /targets/walker/pose during a real flight, every 7th pose bad in
    turn: NaN, from the future, 50 m away, at the drone itself. The camera keeps framing the TRUE walker.

    The tracker is this test process, which the lockstep graph does not wait for: at the graph's 10x real time a
    0.25 s stall of it on a loaded machine was 2.4 s without poses, the subject lost and found again (framing 24.7
    deg off, the camera's swing back filmed at 20.28 deg/s before the gimbal link kept to the bound). A tracker runs
    at real time; the flight runs at 3x, and the lock-on is counted from the first pose the camera accepted."""
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock

    from cinecopter_msgs.msg import FlatSetpoint
    from conftest import RosClient
    from cinecopter_ros.mission.summary import camera_framing_errors
    from cinecopter_ros.ros.qos import STREAM
    from cinecopter_ros.sim.subject_path import SubjectPath

    walker = SubjectPath.from_file(WALKER)
    domain = str(fresh_domain_id())
    bag = tmp_path / "bad.mcap"
    env = dict(os.environ, ROS_DOMAIN_ID=domain)
    proc = subprocess.Popen(fly_argv(ROOT / "config/plans/follow_walker.yaml", bag, "--json",
                                     "--real-time-factor", "3"),
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    old = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = domain
    client = RosClient()
    state = {"t0": None, "camera": None, "next": -1.0, "k": 0}
    try:
        pub = client.node.create_publisher(PoseStamped, "/targets/walker/pose", STREAM)

        def on_setpoint(msg):
            if state["t0"] is None:
                state["t0"] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

        def on_camera(msg):
            p = msg.pose.position
            state["camera"] = np.array([p.x, p.y, p.z])

        def on_clock(msg):
            now = msg.clock.sec + msg.clock.nanosec * 1e-9
            if state["t0"] is None or now < state["next"]:
                return
            state["next"] = now + 1.0 / 30
            state["k"] += 1
            p, stamp = walker.position(now - state["t0"]), now
            if state["k"] % 7 == 0:
                kind = (state["k"] // 7) % 4
                if kind == 0:
                    p = np.array([np.nan, p[1], p[2]])
                elif kind == 1:
                    stamp = now + 3.0
                elif kind == 2:
                    p = p + np.array([50.0, 0.0, 0.0])
                elif state["camera"] is not None:
                    p = state["camera"] + np.array([0.1, 0.0, 0.0])
            m = PoseStamped()
            m.header.frame_id = "map"
            m.header.stamp.sec, m.header.stamp.nanosec = int(stamp), int(round((stamp - int(stamp)) * 1e9)) % 10**9
            m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
            m.pose.orientation.w = 1.0
            pub.publish(m)

        client.node.create_subscription(FlatSetpoint, "/mission/flat_setpoint", on_setpoint, STREAM)
        client.node.create_subscription(PoseStamped, "/camera/pose", on_camera, STREAM)
        client.node.create_subscription(Clock, "/clock", on_clock, STREAM)
        deadline = time.monotonic() + 900
        while proc.poll() is None and time.monotonic() < deadline:
            client.executor.spin_once(timeout_sec=0.02)
    finally:
        client.close()
        if old is None:
            os.environ.pop("ROS_DOMAIN_ID", None)
        else:
            os.environ["ROS_DOMAIN_ID"] = old
        if proc.poll() is None:
            proc.kill()
    out, err = proc.communicate()
    assert proc.returncode == 0, err[-2000:]
    doc = json.loads(out)
    assert doc["summary"]["max_camera_rate_deg_s"] <= 20.0
    diags = subject_diagnostics(bag, "walker", stamped=True)
    last = diags[-1][2]
    for reason in ("not finite", "from the future", "jump", "at the drone"):
        assert reason in last, last
    assert all("no pose for" not in m for *_, m in diags), "the test's own tracker stopped for over 1 s of graph time"
    locked = next(t for t, _, m in diags if m.startswith("tracking"))
    c = camera_samples(bag)
    t0 = state["t0"]
    on = (c[:, 0] > locked + LOCK_ON_S) & (c[:, 0] < t0 + 40.0)
    truth = (c[on, 0], walker.position(c[on, 0] - t0))
    e = np.degrees(camera_framing_errors(c[on, 0], c[on, 1:4], c[on, 4:8], np.ones(on.sum(), int), {1: "walker"},
                                         {"walker": truth}))
    print(f"bad poses in the graph: framing rms {np.sqrt(np.nanmean(e ** 2)):.3f} deg, max {np.nanmax(e):.3f} deg; "
          f"diagnostics: {last}")
    assert np.sqrt(np.nanmean(e ** 2)) < 2.0 and np.nanmax(e) < 5.0
