"""Recorder node against real publishers over DDS (separate processes, isolated domain, localhost only):
counts, transient-local before start, independent readers, SIGINT finalize, SIGKILL + recover, type change."""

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
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

# DDS processes (not in scripts/test --fast) that mostly wait on the wall clock for discovery, paced publishers and
# flushes (0.2 of a core in all): scripts/test runs them beside the lockstep flights
pytestmark = [pytest.mark.graph, pytest.mark.realtime]

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable

# Publishes a spec of topics. Latched (transient-local, depth 1) topics publish at once, before anyone
# listens; the others wait until the recorder has subscribed, then publish `count` messages at `rate`.
PUBLISHER = textwrap.dedent("""
    import importlib, json, sys, time
    import rclpy
    from rclpy.qos import QoSProfile, DurabilityPolicy
    spec = json.loads(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node(spec.get("name", "test_publisher"))
    pubs = []
    for t in spec["topics"]:
        pkg, _, name = t["type"].split("/")
        cls = getattr(importlib.import_module(pkg + ".msg"), name)
        q = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL) if t.get("latched") else QoSProfile(depth=10)
        pubs.append((t, cls, node.create_publisher(cls, t["name"], q)))
    counts = {t["name"]: 0 for t in spec["topics"]}
    def fill(msg, i):
        if hasattr(msg, "data"):
            msg.data = (f"{i} {time.time():.6f}" if isinstance(msg.data, str) else type(msg.data)(i))
        if hasattr(msg, "header"):
            msg.header.stamp.sec = i
        return msg
    for t, cls, p in pubs:
        if t.get("latched"):
            p.publish(fill(cls(), 0)); counts[t["name"]] += 1
    print("LATCHED", flush=True)
    live = [(t, cls, p) for t, cls, p in pubs if not t.get("latched")]
    end = time.time() + spec.get("wait", 30.0)
    matched = False
    while time.time() < end and not (matched := all(p.get_subscription_count() > 0 for _, _, p in live)):
        time.sleep(0.05)
    # the publisher sees the match first; give the recorder's side time to match too (slow under load)
    time.sleep(spec.get("settle", 1.5))
    print(f"MATCHED {int(matched)}", flush=True)
    n = max([t.get("count", 0) for t, _, _ in live] + [0])
    period = 1.0 / spec.get("rate", 100.0)
    t0 = time.perf_counter()
    for i in range(n):
        due = t0 + i * period
        d = due - time.perf_counter()
        if d > 0:
            time.sleep(d)
        for t, cls, p in live:
            if i < t.get("count", 0):
                a = time.perf_counter()
                p.publish(fill(cls(), i)); counts[t["name"]] += 1
                b = time.perf_counter()
                if b - a > 0.05 or a - due > 0.1:  # a stall of the writer, not of the readers
                    print(f"SLOW {i} {time.time():.3f} late {a - due:.3f} publish {b - a:.3f}", flush=True)
    print("DONE " + json.dumps(counts), flush=True)
    time.sleep(spec.get("linger", 1.0))
    node.destroy_node()
    rclpy.shutdown()
""")


@pytest.fixture(scope="module")
def env():
    """An isolated graph for this module: own domain id (100-200), localhost-only discovery."""
    e = dict(os.environ)
    e.update(ROS_DOMAIN_ID=str(random.randint(100, 200)), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
             PYTHONPATH=str(ROOT), RCUTILS_LOGGING_BUFFERED_STREAM="0")
    e.pop("ROS_LOCALHOST_ONLY", None)
    return e


def _start(args, env):
    return subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def _publisher(spec, env):
    return _start([PY, "-c", PUBLISHER, json.dumps(spec)], env)


def _recorder(out: Path, env, *params: str):
    args = [PY, "-m", "cinecopter_ros.nodes.recorder_node", "--ros-args", "-p", f"output:={out}"]
    for p in params:
        args += ["-p", p]
    return _start(args, env)


def _wait_line(proc, prefix: str, timeout: float = 30.0) -> str:
    end = time.time() + timeout
    while time.time() < end:
        line = proc.stdout.readline()
        if not line:
            if proc.poll() is not None:
                raise AssertionError(f"process ended before {prefix!r}: {proc.stderr.read()}")
            continue
        if line.startswith(prefix):
            return line[len(prefix):].strip()
    raise AssertionError(f"timeout waiting for {prefix!r}")


def _stop(proc, sig=signal.SIGINT, timeout: float = 20.0):
    proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        raise AssertionError(f"no exit within {timeout} s of signal {sig}: {err[-3000:]}") from None
    return proc.returncode, out, err


def _killed_file_messages(path: Path) -> list:
    """The messages of a SIGKILLed recorder's file by the linear (non-indexed) reader: everything up to its last
    flush, then a clean end-of-file error and nothing else."""
    out = []
    with open(path, "rb") as f:
        try:
            for _s, _c, m in NonSeekingReader(f).iter_messages(log_time_order=False):
                out.append(m)
        except McapError as exc:
            assert type(exc).__name__ == "EndOfFile"
    return out


def _rosbags_counts(path: Path) -> dict:
    counts = {}
    with AnyReader([path]) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return counts


def _mcap_ros2_counts(path: Path) -> dict:
    counts = {}
    with open(path, "rb") as f:
        for _s, ch, _m, _dec in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            counts[ch.topic] = counts.get(ch.topic, 0) + 1
    return counts


def test_published_equals_recorded_including_transient_local_published_before_start(tmp_path, env):
    spec = {"topics": [
        {"name": "/test/latched", "type": "std_msgs/msg/String", "latched": True},
        {"name": "/test/odom", "type": "nav_msgs/msg/Odometry", "count": 300},
        {"name": "/test/pose", "type": "geometry_msgs/msg/PoseStamped", "count": 300},
        {"name": "/test/zoom", "type": "std_msgs/msg/Float64", "count": 300},
    ], "rate": 200.0, "linger": 1.0}
    pub = _publisher(spec, env)
    _wait_line(pub, "LATCHED")
    time.sleep(0.5)  # the latched sample is out before the recorder exists
    out = tmp_path / "rec.mcap"
    rec = _recorder(out, env, "regex:=/test/.*")
    published = json.loads(_wait_line(pub, "DONE ", timeout=60))
    pub.wait(timeout=20)
    time.sleep(0.3)
    code, _o, err = _stop(rec)
    assert code == 0, err
    assert published == {"/test/latched": 1, "/test/odom": 300, "/test/pose": 300, "/test/zoom": 300}
    assert _rosbags_counts(out) == published
    assert _mcap_ros2_counts(out) == published
    with AnyReader([out]) as reader:
        latched = next(c for c in reader.connections if c.topic == "/test/latched")
        assert latched.ext.offered_qos_profiles[0].durability.name == "TRANSIENT_LOCAL"
        odom = next(c for c in reader.connections if c.topic == "/test/odom")
        assert odom.ext.offered_qos_profiles[0].durability.name == "VOLATILE"
    info = subprocess.run([PY, "-m", "cinecopter_ros.bag.cli", "info", "--json", str(out)], env=env,
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 0, info.stderr
    data = json.loads(info.stdout)
    assert {t["name"]: t["count"] for t in data["topics"]} == published
    assert data["profile"] == "ros2" and data["rosbag2_metadata"]["version"] == 9


def test_sigkill_loses_at_most_the_last_flush_and_recover_rebuilds(tmp_path, env):
    spec = {"topics": [{"name": "/test/stream", "type": "std_msgs/msg/String", "count": 1000}],
            "rate": 100.0, "linger": 0.5}
    out = tmp_path / "killed.mcap"
    rec = _recorder(out, env, "topics:=[/test/stream]", "flush_interval:=1.0")
    pub = _publisher(spec, env)
    _wait_line(pub, "MATCHED")
    time.sleep(3.5)
    killed_at = time.time()
    rec.send_signal(signal.SIGKILL)
    rec.communicate(timeout=10)
    pub.kill()
    pub.communicate(timeout=10)
    stamps = [float(m.data[8:].split(b"\x00")[0].split(b" ")[1]) for m in _killed_file_messages(out)]
    assert len(stamps) > 150
    # every message published up to one flush interval (+0.5 s margin for delivery) before the kill is there
    assert max(stamps) >= killed_at - 1.0 - 0.5, (max(stamps), killed_at)
    info = subprocess.run([PY, "-m", "cinecopter_ros.bag.cli", "info", str(out)], env=env,
                          capture_output=True, text=True, timeout=60)
    assert info.returncode == 1 and "recover" in info.stderr
    fixed = tmp_path / "fixed.mcap"
    r = subprocess.run([PY, "-m", "cinecopter_ros.bag.cli", "recover", str(out), "-o", str(fixed), "--json"],
                       env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["messages"] == len(stamps)
    assert _rosbags_counts(fixed)["/test/stream"] == len(stamps)


def test_type_change_mid_recording_is_refused_with_a_warning(tmp_path, env):
    out = tmp_path / "change.mcap"
    rec = _recorder(out, env, "topics:=[/test/changing]")
    a = _publisher({"name": "pub_a", "topics": [{"name": "/test/changing", "type": "std_msgs/msg/String",
                                                 "count": 20}], "rate": 50.0, "linger": 0.5}, env)
    assert json.loads(_wait_line(a, "DONE ")) == {"/test/changing": 20}
    a.wait(timeout=20)
    b = _publisher({"name": "pub_b", "topics": [{"name": "/test/changing", "type": "std_msgs/msg/Int32",
                                                 "count": 20}], "rate": 50.0, "wait": 3.0, "settle": 0.0, "linger": 3.0}, env)
    _wait_line(b, "DONE ")
    b.wait(timeout=20)
    code, _o, err = _stop(rec, signal.SIGTERM)  # SIGTERM finalizes like SIGINT
    assert code == 0, err
    assert "/test/changing: recorded as std_msgs/msg/String, now offered as std_msgs/msg/Int32" in err
    with AnyReader([out]) as reader:
        assert [(c.topic, c.msgtype) for c in reader.connections] == [("/test/changing", "std_msgs/msg/String")]
        assert sum(1 for _ in reader.messages()) == 20


SIM = textwrap.dedent("""
    import time
    import rclpy
    from rclpy.qos import QoSProfile
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64
    rclpy.init()
    node = rclpy.create_node("sim_publisher")
    clock = node.create_publisher(Clock, "/clock", QoSProfile(depth=10))
    data = node.create_publisher(Float64, "/test/sim_data", QoSProfile(depth=10))
    end = time.time() + 30
    while time.time() < end and data.get_subscription_count() == 0:
        time.sleep(0.05)
    time.sleep(1.5)  # let the recorder's side of the match settle too
    c = Clock()
    for i in range(150):               # sim time 1000.00 s .. 1001.49 s, 10 ms steps, paced at 100 Hz
        c.clock.sec, c.clock.nanosec = divmod(1000_000_000_000 + i * 10_000_000, 1_000_000_000)
        clock.publish(c)
        time.sleep(0.005)
        if i >= 20:
            data.publish(Float64(data=float(i)))
        time.sleep(0.005)
    print("DONE", flush=True)
    time.sleep(1.0)
""")


def test_log_time_is_simulation_time_under_use_sim_time(tmp_path, env):
    out = tmp_path / "sim.mcap"
    rec = _recorder(out, env, "topics:=[/test/sim_data,/clock]", "use_sim_time:=true")
    sim = _start([PY, "-c", SIM], env)
    _wait_line(sim, "DONE", timeout=60)
    sim.wait(timeout=20)
    code, _o, err = _stop(rec)
    assert code == 0, err
    with open(out, "rb") as f:
        times = [m.log_time for _s, ch, m in make_reader(f).iter_messages() if ch.topic == "/test/sim_data"]
    assert len(times) == 130
    # stamped with the /clock time (1000 s ...), not the wall clock (~1.7e9 s)
    assert all(1000e9 <= t <= 1001.5e9 for t in times), (times[0], times[-1])
    assert times == sorted(times)


def test_a_recorder_on_simulation_time_discovers_and_flushes_while_the_clock_stands_still(tmp_path, env):
    """Its graph poll and its scheduled flush ran on the node's clock: on simulation time with no /clock (a
    simulator not started yet, or dead) a topic that appeared after the recorder started was never subscribed, and
    the last second recorded was never flushed, so a SIGKILL lost it. (The sim-time test above waited 30 s for its
    subscription for that reason, until /clock ran.)"""
    out = tmp_path / "still.mcap"
    rec = _recorder(out, env, "topics:=[/test/stream]", "use_sim_time:=true", "flush_interval:=1.0")
    pub = None
    try:
        end = time.time() + 60
        while time.time() < end and "recording to" not in rec.stderr.readline():
            assert rec.poll() is None, rec.stderr.read()
        pub = _publisher({"topics": [{"name": "/test/stream", "type": "std_msgs/msg/String", "count": 300}],
                          "rate": 100.0, "wait": 20.0, "linger": 5.0}, env)
        assert _wait_line(pub, "MATCHED ", timeout=40) == "1", "no subscription while the clock stood still"
        sent = json.loads(_wait_line(pub, "DONE "))["/test/stream"]
        time.sleep(1.0 + 0.25 + 0.5)  # a flush interval, a tick of the flush timer, a margin
    finally:  # killed whatever happened: a recorder left running would record into the next test's domain
        rec.send_signal(signal.SIGKILL)
        rec.communicate(timeout=10)
        if pub is not None:
            pub.kill()
            pub.communicate(timeout=10)
    n = len(_killed_file_messages(out))
    assert n == sent == 300, (n, sent)


def test_bad_parameters_exit_2_with_a_message(tmp_path, env):
    r = subprocess.run([PY, "-m", "cinecopter_ros.nodes.recorder_node", "--ros-args", "-p",
                        f"output:={tmp_path / 'x.mcap'}", "-p", "regex:=("], env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "regex" in r.stderr and "invalid regular expression" in r.stderr
    r = subprocess.run([PY, "-m", "cinecopter_ros.nodes.recorder_node"], env=env, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "output: required" in r.stderr
