"""The graph's Fast DDS profile (config/fastdds.xml, ros/transport.py): every node loads it without a parser error,
and a user's own profile file wins."""
from __future__ import annotations

import os
import subprocess
import sys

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
