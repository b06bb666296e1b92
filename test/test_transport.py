"""The graph's Fast DDS transport (config/fastdds*.xml, ros/transport.py): every node loads its profile without a
parser error, the LOCALHOST range gets the loopback profile in its place, a user's own profile file wins, and a
writer never stops for readers that join, die or freeze."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from cinecopter_ros.ros.transport import LOCALHOST_ONLY_ENV, PROFILES_ENV, RANGE_ENV, graph_transport

from conftest import ROOT

NODE = ("from cinecopter_ros.ros.transport import use_graph_transport; import os, rclpy; use_graph_transport(); "
        "rclpy.init(); rclpy.create_node('transport_probe'); "
        "print(os.environ['" + PROFILES_ENV + "'], os.environ['" + RANGE_ENV + "'])")


def _shm_files() -> set[str]:
    return {f for f in os.listdir("/dev/shm") if "fastrtps" in f}


@pytest.mark.graph
def test_a_node_loads_the_graph_profile_without_a_parser_error_and_uses_no_shared_memory(ros_domain, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != PROFILES_ENV}
    env[RANGE_ENV] = "LOCALHOST"
    before = _shm_files()
    out = subprocess.run([sys.executable, "-c", NODE], capture_output=True, text=True, timeout=60, env=env, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(ROOT / "config" / "fastdds_localhost.xml"), "SYSTEM_DEFAULT"]
    assert "XMLPARSER" not in out.stdout + out.stderr, (out.stdout, out.stderr)  # Fast DDS logs on stdout
    # rmw_fastrtps's LOCALHOST mode creates shared-memory segments and ports (/dev/shm/fastrtps_*); the profile none
    assert not _shm_files() - before, _shm_files() - before
    # the checks above can fail: a profile Fast DDS cannot parse says so
    for name in ("fastdds.xml", "fastdds_localhost.xml"):
        broken = (ROOT / "config" / name).read_text().replace("<type>UDPv4</type>", "<type>UDPv5</type>")
        bad = tmp_path / f"broken-{name}"
        bad.write_text(broken)
        out = subprocess.run([sys.executable, "-c", NODE], capture_output=True, text=True, timeout=60,
                             env={**env, PROFILES_ENV: str(bad)}, cwd=ROOT)
        assert out.stdout.strip().splitlines()[-1].split()[0] == str(bad), out
        assert "XMLPARSER" in out.stdout + out.stderr, out


def test_the_profile_follows_the_discovery_range_and_a_users_own_profile_wins():
    config = ROOT / "config"
    env = {RANGE_ENV: "LOCALHOST"}
    assert graph_transport(env) == str(config / "fastdds_localhost.xml")
    assert env == {RANGE_ENV: "SYSTEM_DEFAULT", PROFILES_ENV: str(config / "fastdds_localhost.xml")}
    env = {LOCALHOST_ONLY_ENV: "1"}
    assert graph_transport(env) == str(config / "fastdds_localhost.xml")
    assert env == {RANGE_ENV: "SYSTEM_DEFAULT", PROFILES_ENV: str(config / "fastdds_localhost.xml")}
    for range_ in ({}, {RANGE_ENV: "SUBNET"}, {RANGE_ENV: "OFF"}):
        env = dict(range_)
        assert graph_transport(env) == str(config / "fastdds.xml")
        assert env == {**range_, PROFILES_ENV: str(config / "fastdds.xml")}
    env = {RANGE_ENV: "LOCALHOST", PROFILES_ENV: "/somewhere/mine.xml"}
    assert graph_transport(env) == "/somewhere/mine.xml"
    assert env == {RANGE_ENV: "LOCALHOST", PROFILES_ENV: "/somewhere/mine.xml"}  # the user's setup, untouched


WRITER = """
import json, sys, time, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("plain_writer")  # a plain rclpy writer: no profile of its own
pub = node.create_publisher(String, "/transport/stream", 10)
msg, worst, t0 = String(data="x" * 200), 0.0, time.monotonic()
print("UP", flush=True)
while time.monotonic() - t0 < float(sys.argv[1]):
    a = time.monotonic()
    pub.publish(msg)
    worst = max(worst, time.monotonic() - a)
    time.sleep(max(0.0, 0.01 - (time.monotonic() - a)))
print(json.dumps({"worst_publish_s": worst}), flush=True)
"""
READER = ("from cinecopter_ros.ros.transport import use_graph_transport; use_graph_transport(); import rclpy; "
          "from std_msgs.msg import String; rclpy.init(); n = rclpy.create_node('reader'); "
          "n.create_subscription(String, '/transport/stream', lambda m: None, 10); rclpy.spin(n)")


@pytest.mark.graph
@pytest.mark.realtime  # 100 Hz on the wall clock while readers come and go
def test_a_100hz_writer_never_waits_for_readers_that_join_or_die(ros_domain):
    """Fast DDS's shared-memory transport made a writer sleep inside publish while it opened a newly matched
    reader's port: 0.33 s per reader that joined idle (the durability test's publisher stopped 2.6 s while five
    recorders started: gaps in their recordings), 1.0 s behind a frozen one (the executor's stream behind a frozen
    camera controller). Our nodes offer no shared-memory port (UDP only), so any writer, a plain rclpy one on
    LOCALHOST included, reaches them over UDP and never waits. Readers join, are killed, and others join."""
    env = {k: v for k, v in os.environ.items() if k != PROFILES_ENV}
    writer = subprocess.Popen([sys.executable, "-c", WRITER, "9"], stdout=subprocess.PIPE, text=True, env=env,
                              cwd=ROOT)
    readers = []
    try:
        assert writer.stdout.readline().strip() == "UP"
        for wave in range(2):
            batch = [subprocess.Popen([sys.executable, "-c", READER], env=env, cwd=ROOT,
                                      stderr=subprocess.DEVNULL) for _ in range(4)]
            readers += batch
            time.sleep(3.0)
            for r in batch:
                r.kill()
                time.sleep(0.2)
        out, _ = writer.communicate(timeout=60)
    finally:
        for p in readers + [writer]:
            if p.poll() is None:
                p.kill()
    worst = json.loads(out.strip().splitlines()[-1])["worst_publish_s"]
    # readers on shared memory at its default 1000 ms health check: 0.33 s in every run (a sleep of a third of
    # it); at 100 ms 1.5-7.8 ms; 0.25 s leaves the scheduler of a loaded machine its margin
    print(f"\nworst publish {worst * 1e3:.1f} ms")
    assert worst < 0.25, f"the writer waited {worst:.3f} s in one publish"
