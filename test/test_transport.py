"""The graph's Fast DDS profile (config/fastdds.xml, ros/transport.py): every node loads it without a parser error,
and a user's own profile file wins."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from cinecopter_ros.ros.transport import PROFILES_ENV, use_graph_transport

from conftest import ROOT

NODE = ("from cinecopter_ros.ros.transport import use_graph_transport; import os, rclpy; use_graph_transport(); "
        "rclpy.init(); rclpy.create_node('transport_probe'); print(os.environ['" + PROFILES_ENV + "'])")


@pytest.mark.graph
def test_a_node_loads_the_graph_profile_without_a_parser_error(ros_domain, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != PROFILES_ENV}
    out = subprocess.run([sys.executable, "-c", NODE], capture_output=True, text=True, timeout=60, env=env, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str(ROOT / "config" / "fastdds.xml")
    assert "XMLPARSER" not in out.stdout + out.stderr, (out.stdout, out.stderr)  # Fast DDS logs on stdout
    # the check above can fail: a profile Fast DDS cannot parse says so on stderr
    broken = (ROOT / "config" / "fastdds.xml").read_text().replace("<healthy_check_timeout_ms>",
                                                                   "<healthy_check_timeout>")
    bad = tmp_path / "broken-fastdds.xml"
    bad.write_text(broken)
    out = subprocess.run([sys.executable, "-c", NODE], capture_output=True, text=True, timeout=60,
                         env={**env, PROFILES_ENV: str(bad)}, cwd=ROOT)
    assert out.stdout.strip().splitlines()[-1] == str(bad) and "XMLPARSER" in out.stdout + out.stderr, out


def test_a_users_own_profile_file_wins(monkeypatch):
    monkeypatch.setenv(PROFILES_ENV, "/somewhere/mine.xml")
    assert use_graph_transport() == "/somewhere/mine.xml"
    monkeypatch.delenv(PROFILES_ENV)
    assert use_graph_transport() == str(ROOT / "config" / "fastdds.xml")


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
def test_a_100hz_writer_never_waits_for_readers_that_join_or_die(ros_domain):
    """Fast DDS's default shared-memory health check (1000 ms) made a writer sleep inside publish while it opened
    a newly matched reader's port: 0.33 s per reader that joined idle (the durability test's publisher stopped
    2.6 s while five recorders started: gaps in their recordings), 1.0 s behind a frozen one (the executor's
    stream behind a frozen camera controller). Our nodes' ports carry 100 ms (config/fastdds.xml), which bounds
    the wait for any writer, a plain rclpy one included. Readers join, are killed, and others join."""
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
    # at 1000 ms the worst publish was 0.33 s in every run (a sleep of a third of the health check); at 100 ms
    # 1.5-7.8 ms; 0.25 s leaves the scheduler of a loaded machine its margin
    print(f"\nworst publish {worst * 1e3:.1f} ms")
    assert worst < 0.25, f"the writer waited {worst:.3f} s in one publish"
