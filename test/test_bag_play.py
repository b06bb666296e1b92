"""Player node over DDS (separate processes, isolated domain, localhost only): same topics and counts,
rate factor, /clock from the bag, topic filter, unknown types and bad bags."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from rclpy.serialization import serialize_message

from cinecopter_ros.bag import qos
from cinecopter_ros.bag.writer import BagWriter

# starts DDS processes (not in scripts/test --fast) and plays bags at their recorded pace on the wall clock (run
# beside the others)
pytestmark = [pytest.mark.graph, pytest.mark.realtime]

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
T0 = 1_700_000_000_000_000_000  # bag start (ns)

# Subscribes to the given topics (latched ones transient-local) and /clock; stops when every expected
# count is reached or after `timeout` s; prints counts, receive-time spans and clock values as JSON.
SUBSCRIBER = textwrap.dedent("""
    import importlib, json, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, DurabilityPolicy
    spec = json.loads(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("test_subscriber")
    got = {t["name"]: [] for t in spec["topics"]}
    clock = []
    subs = []
    for t in spec["topics"]:
        pkg, _, name = t["type"].split("/")
        cls = getattr(importlib.import_module(pkg + ".msg"), name)
        q = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL) if t.get("latched") else QoSProfile(depth=1000)
        subs.append(node.create_subscription(cls, t["name"], lambda m, n=t["name"]: got[n].append(time.monotonic()), q))
    if spec.get("clock"):
        from rosgraph_msgs.msg import Clock
        subs.append(node.create_subscription(Clock, "/clock", lambda m: clock.append(
            (time.monotonic(), m.clock.sec * 1_000_000_000 + m.clock.nanosec)), QoSProfile(depth=1000)))
    print("READY", flush=True)
    if spec.get("announce_first"):
        while not any(got.values()):
            rclpy.spin_once(node, timeout_sec=0.05)
        print("FIRST", flush=True)
    end = time.monotonic() + spec.get("timeout", 20.0)
    want = {t["name"]: t.get("expect", 0) for t in spec["topics"]}
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        if all(len(got[k]) >= v for k, v in want.items()) and spec.get("stop_when_complete", True):
            break
    for _ in range(10):
        rclpy.spin_once(node, timeout_sec=0.05)
    print("RESULT " + json.dumps({"counts": {k: len(v) for k, v in got.items()},
                                  "spans": {k: (v[-1] - v[0]) if len(v) > 1 else 0.0 for k, v in got.items()},
                                  "clock": clock}), flush=True)
""")


@pytest.fixture(scope="module")
def env():
    e = dict(os.environ)
    e.update(ROS_DOMAIN_ID=str(random.randint(100, 200)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
             PYTHONPATH=str(ROOT), RCUTILS_LOGGING_BUFFERED_STREAM="0")
    e.pop("ROS_LOCALHOST_ONLY", None)
    return e


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """2 s of odometry and pose at 50 Hz, a latched plan name, and a recorded /clock."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String
    path = tmp_path_factory.mktemp("play") / "flight.mcap"
    w = BagWriter(path)
    c_odom = w.add_topic("/test/odom", "nav_msgs/msg/Odometry", offered_qos_profiles=[qos.profile()])
    c_pose = w.add_topic("/test/pose", "geometry_msgs/msg/PoseStamped", offered_qos_profiles=[qos.profile()])
    c_plan = w.add_topic("/test/latched", "std_msgs/msg/String",
                         offered_qos_profiles=[qos.profile(history="unknown", depth=0, durability="transient_local")])
    c_clock = w.add_topic("/clock", "rosgraph_msgs/msg/Clock", offered_qos_profiles=[qos.profile()])
    w.write(c_plan, serialize_message(String(data="plan")), T0)
    for i in range(100):
        t = T0 + i * 20_000_000
        w.write(c_odom, serialize_message(Odometry()), t)
        w.write(c_pose, serialize_message(PoseStamped()), t + 1000)
        c = Clock()
        c.clock.sec, c.clock.nanosec = divmod(t, 1_000_000_000)
        w.write(c_clock, serialize_message(c), t)
    w.close()
    return path


TOPICS = [{"name": "/test/odom", "type": "nav_msgs/msg/Odometry", "expect": 100},
          {"name": "/test/pose", "type": "geometry_msgs/msg/PoseStamped", "expect": 100},
          {"name": "/test/latched", "type": "std_msgs/msg/String", "latched": True, "expect": 1}]


def _play(bag: Path, env, sub_spec: dict | None, *params: str):
    sub = None
    if sub_spec is not None:
        sub = subprocess.Popen([PY, "-c", SUBSCRIBER, json.dumps(sub_spec)], env=env, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, cwd=ROOT)
        assert sub.stdout.readline().startswith("READY"), sub.stderr.read()
    args = [PY, "-m", "cinecopter_ros.nodes.player_node", "--ros-args", "-p", f"bag:={bag}"]
    for p in params:
        args += ["-p", p]
    player = subprocess.run(args, env=env, capture_output=True, text=True, timeout=60, cwd=ROOT)
    result = None
    if sub is not None:
        out, err = sub.communicate(timeout=60)
        line = next((ln for ln in out.splitlines() if ln.startswith("RESULT ")), None)
        assert line, err
        result = json.loads(line[len("RESULT "):])
    return player, result


def test_replay_same_topics_same_counts_with_clock_from_the_bag(bag, env):
    spec = {"topics": TOPICS, "clock": True}
    player, res = _play(bag, env, spec, "wait_for_subscribers:=10.0", "delay:=1.0", "clock:=50.0")
    assert player.returncode == 0, player.stderr
    assert res["counts"] == {"/test/odom": 100, "/test/pose": 100, "/test/latched": 1}
    # the bag's own /clock is replaced by the player's bag-time clock
    assert "the bag's /clock is not replayed" in player.stderr
    values = [v for _w, v in res["clock"]]
    assert len(values) >= 50
    assert values == sorted(values)
    assert T0 <= values[0] and values[-1] == T0 + 99 * 20_000_000 + 1000
    # original timing: 100 messages 20 ms apart span ~1.98 s of wall time at rate 1
    assert 0.7 < 1.98 / res["spans"]["/test/odom"] < 1.3


def test_rate_factor_and_topic_filter(bag, env):
    spec = {"topics": [t for t in TOPICS if t["name"] == "/test/pose"], "clock": True}
    player, res = _play(bag, env, spec, "wait_for_subscribers:=10.0", "delay:=1.0", "clock:=50.0", "rate:=4.0",
                        "topics:=[/test/pose]")
    assert player.returncode == 0, player.stderr
    assert res["counts"] == {"/test/pose": 100}
    ratio = 1.98 / res["spans"]["/test/pose"]
    assert 2.5 < ratio < 6.0, ratio
    (w0, c0), (w1, c1) = res["clock"][0], res["clock"][-2]
    assert 2.5 < ((c1 - c0) / 1e9) / (w1 - w0) < 6.0


def test_replay_of_the_bags_own_clock_without_clock_option(bag, env):
    spec = {"topics": [{"name": "/test/odom", "type": "nav_msgs/msg/Odometry", "expect": 100}], "clock": True}
    player, res = _play(bag, env, spec, "wait_for_subscribers:=10.0", "delay:=1.0", "rate:=5.0", "topics:=[/test/odom,/clock]")
    assert player.returncode == 0, player.stderr
    assert res["counts"]["/test/odom"] == 100
    values = [v for _w, v in res["clock"]]
    assert values and all(T0 <= v <= T0 + 99 * 20_000_000 for v in values)
    assert values == sorted(values)


def test_a_subscriber_frozen_through_the_end_of_the_replay_still_receives_every_message(tmp_path, env):
    """The player ends only once its reliable subscribers have acknowledged what it published (or after
    wait_for_all_acked s): a reader that falls behind, here one stopped by SIGSTOP until after the last message,
    gets the tail of the replay instead of losing it when the player's process goes away."""
    from sensor_msgs.msg import PointCloud2
    path = tmp_path / "clouds.mcap"
    w = BagWriter(path)
    c = w.add_topic("/test/cloud", "sensor_msgs/msg/PointCloud2", offered_qos_profiles=[qos.profile()])
    cloud = serialize_message(PointCloud2(data=bytes(20_000), width=5000, height=1, point_step=4, row_step=20_000))
    for i in range(400):
        w.write(c, cloud, T0 + i * 5_000_000)
    w.close()
    spec = {"topics": [{"name": "/test/cloud", "type": "sensor_msgs/msg/PointCloud2", "expect": 400}],
            "announce_first": True, "timeout": 30.0}
    sub = subprocess.Popen([PY, "-c", SUBSCRIBER, json.dumps(spec)], env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True, cwd=ROOT)
    assert sub.stdout.readline().startswith("READY"), sub.stderr.read()
    log = tmp_path / "player.log"
    with open(log, "w") as out:
        player = subprocess.Popen([PY, "-m", "cinecopter_ros.nodes.player_node", "--ros-args", "-p", f"bag:={path}",
                                   "-p", "wait_for_subscribers:=10.0", "-p", "delay:=0.5"],
                                  env=env, stdout=out, stderr=subprocess.STDOUT, cwd=ROOT)
        try:
            assert sub.stdout.readline().startswith("FIRST"), sub.stderr.read()
            os.kill(sub.pid, signal.SIGSTOP)
            deadline = time.monotonic() + 30.0
            while "published 400 messages" not in log.read_text() and time.monotonic() < deadline:
                time.sleep(0.05)
            assert "published 400 messages" in log.read_text(), log.read_text()
            time.sleep(2.0)  # longer than the 0.5 s a player used to linger: it is still waiting for the reader
            waiting = player.poll() is None
            os.kill(sub.pid, signal.SIGCONT)
            assert player.wait(30) == 0, log.read_text()
        finally:
            os.kill(sub.pid, signal.SIGCONT)
            player.kill()
    out, err = sub.communicate(timeout=60)
    result = json.loads(next(ln for ln in out.splitlines() if ln.startswith("RESULT "))[len("RESULT "):])
    assert result["counts"] == {"/test/cloud": 400}, log.read_text()
    assert waiting


def test_unknown_types_are_skipped_by_name_and_an_all_unknown_bag_fails(tmp_path, env):
    from std_msgs.msg import String
    mixed = tmp_path / "mixed.mcap"
    w = BagWriter(mixed)
    cu = w.add_topic("/test/alien", "nonexistent_msgs/msg/Foo", definition="int32 x\n", type_hash="")
    ck = w.add_topic("/test/known", "std_msgs/msg/String")
    for i in range(5):
        w.write(cu, b"\x00\x01\x00\x00\x05\x00\x00\x00", T0 + i)
        w.write(ck, serialize_message(String(data="k")), T0 + i)
    w.close()
    player, _ = _play(mixed, env, None)
    assert player.returncode == 0, player.stderr
    assert "/test/alien: skipped" in player.stderr and "nonexistent_msgs/msg/Foo" in player.stderr
    assert "published 5 messages on 1 topics" in player.stderr
    alien = tmp_path / "alien.mcap"
    w = BagWriter(alien)
    cu = w.add_topic("/test/alien", "nonexistent_msgs/msg/Foo", definition="int32 x\n", type_hash="")
    w.write(cu, b"\x00\x01\x00\x00\x05\x00\x00\x00", T0)
    w.close()
    player, _ = _play(alien, env, None)
    assert player.returncode == 1 and "no topic of the bag can be played" in player.stderr


def test_truncated_or_missing_bag_exits_1_with_a_clear_error(bag, tmp_path, env):
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(bag.read_bytes()[:3000])
    player, _ = _play(cut, env, None)
    assert player.returncode == 1 and "truncated or not finalized" in player.stderr and "recover" in player.stderr
    player, _ = _play(tmp_path / "missing.mcap", env, None)
    assert player.returncode == 1 and "no such file" in player.stderr
    player, _ = _play(bag, env, None, "rate:=-1.0")
    assert player.returncode == 2 and "rate" in player.stderr
