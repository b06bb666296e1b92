"""`cinecopter graph up|status|down` starts every node as its own process and leaves nothing behind."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, wait_until

pytestmark = pytest.mark.graph  # starts DDS processes: not in scripts/test --fast


def cinecopter(*args: str, env: dict) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cinecopter_ros.cli.main", *args], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_graph_up_status_down_leaves_no_process(tmp_path, ros_domain):
    env = dict(os.environ, CINECOPTER_RUN_DIR=str(tmp_path / "run"))
    up = cinecopter("graph", "up", "--json", env=env)
    assert up.returncode == 0, up.stderr
    nodes = json.loads(up.stdout)["nodes"]
    assert nodes and all(info["alive"] for info in nodes.values()), nodes
    pids = {name: info["pid"] for name, info in nodes.items()}
    try:
        expected = {"normal": os.SCHED_OTHER, "batch": os.SCHED_BATCH}[os.environ.get("CINECOPTER_SCHEDULING", "batch")]
        policies = lambda: {name: os.sched_getscheduler(pid) for name, pid in pids.items()}  # noqa: E731
        # each node puts itself on it once its interpreter is up (before rclpy starts)
        assert wait_until(lambda: policies() == dict.fromkeys(pids, expected), timeout=30), policies()
        status = json.loads(cinecopter("graph", "status", "--json", env=env).stdout)["nodes"]
        assert {name: info["pid"] for name, info in status.items() if info["alive"]} == pids

        # The graph answers: the flight-plan server lists (no) plans, takes one, and latches it for any subscriber.
        listed = cinecopter("plan", "list", "--json", env=env)
        assert listed.returncode == 0, listed.stderr
        assert json.loads(listed.stdout)["plan_ids"] == []
        submitted = cinecopter("plan", "submit", str(ROOT / "config/plans/example1.yaml"), "--activate", env=env)
        assert submitted.returncode == 0, submitted.stderr
        plan_id = submitted.stdout.strip()
        assert plan_id
        got = cinecopter("plan", "get", plan_id, env=env)
        assert got.returncode == 0 and got.stdout == (ROOT / "config/plans/example1.yaml").read_text()
        assert cinecopter("plan", "get", "plan-9999", env=env).returncode == 1
        wanted = ("/flight_plan/active", "/flight_plan/markers", "/clock", "/drone/odom")
        for _ in range(5):  # discovery of a whole graph still starting can take a few announcement periods
            topics = json.loads(cinecopter("topic", "list", "--json", env=env).stdout)
            if all(t in topics for t in wanted):
                break
        assert all(t in topics for t in wanted), sorted(topics)
        assert topics["/flight_plan/active"] == ["cinecopter_msgs/msg/FlightPlan"]
        assert topics["/flight_plan/markers"] == ["visualization_msgs/msg/MarkerArray"]
        assert topics["/clock"] == ["rosgraph_msgs/msg/Clock"] and "/drone/odom" in topics  # the simulator runs
        echo = cinecopter("topic", "echo", "/flight_plan/active", "--count", "1", "--json", env=env)
        assert echo.returncode == 0, echo.stderr
        active = json.loads(echo.stdout.splitlines()[0])
        assert active["plan_id"] == plan_id and len(active["waypoints"]) == 4
        assert cinecopter("plan", "activate", "plan-9999", env=env).returncode == 1
    finally:  # never leave a graph behind for the next test, even when an assertion failed
        down = cinecopter("graph", "down", "--json", env=env)
    assert down.returncode == 0
    assert all(info["stopped"] for info in json.loads(down.stdout)["nodes"].values())
    gone = wait_until(lambda: not any(Path(f"/proc/{pid}").exists() for pid in pids.values()), timeout=15)
    assert gone, f"processes left behind: {pids}"
    status = json.loads(cinecopter("graph", "status", "--json", env=env).stdout)["nodes"]
    assert not any(info["alive"] for info in status.values())
    assert not list((tmp_path / "run").glob("*.pid"))


@pytest.mark.realtime  # 10 s of a command waiting for a service that never comes: run beside the others
def test_commands_exit_5_when_the_graph_is_down(tmp_path, ros_domain):
    env = dict(os.environ, CINECOPTER_RUN_DIR=str(tmp_path / "run"))
    result = cinecopter("plan", "list", env=env)
    assert result.returncode == 5, result.stderr
    assert "not available" in result.stderr


def test_usage_error_exits_2(tmp_path):
    result = subprocess.run([sys.executable, "-m", "cinecopter_ros.cli.main", "plan", "frobnicate"],
                            cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2


@pytest.mark.parametrize("content, code, needle", [
    (None, 0, None),  # the example itself
    ("format: cinecopter/flight-plan/v1\nname: x\nwaypoints: []\n", 1, "waypoints"),
    ("format: [oops", 1, "yaml"),
    ("# " + "x" * (1024 * 1024) + "\n", 1, "1 MiB"),
])
def test_plan_validate_exit_codes_and_json(tmp_path, content, code, needle):
    path = ROOT / "config/plans/example1.yaml"
    if content is not None:
        path = tmp_path / "plan.yaml"
        path.write_text(content)
    result = cinecopter("plan", "validate", str(path), "--json", env=dict(os.environ))
    assert result.returncode == code, result.stderr
    doc = json.loads(result.stdout)
    assert doc["valid"] is (code == 0)
    if needle:
        assert any(needle.lower() in e.lower() for e in doc["errors"]), doc
        assert all(line.startswith("error: ") for line in result.stderr.splitlines() if line)


def test_plan_validate_missing_file_exits_1(tmp_path):
    result = cinecopter("plan", "validate", str(tmp_path / "nope.yaml"), env=dict(os.environ))
    assert result.returncode == 1 and "no such file" in result.stderr


def test_mission_start_status_cancel_on_a_running_graph(tmp_path, ros_domain):
    env = dict(os.environ, CINECOPTER_RUN_DIR=str(tmp_path / "run"))
    assert cinecopter("graph", "up", env=env).returncode == 0
    try:
        assert cinecopter("plan", "submit", str(ROOT / "config/plans/line100.yaml"), "--activate",
                          env=env).returncode == 0
        started = cinecopter("mission", "start", "--json", env=env)
        assert started.returncode == 0 and json.loads(started.stdout)["success"], started.stderr
        flying = None
        for _ in range(10):
            status = json.loads(cinecopter("mission", "status", "--json", env=env).stdout)
            if status["active"]:
                flying = status
                break
        assert flying and 0.0 <= flying["progress"] < 1.0 and flying["next_waypoint"] == 1
        assert set(flying) == {"active", "plan_id", "trajectory_time", "progress", "next_waypoint"}, flying
        cancel = cinecopter("mission", "cancel", "--json", env=env)
        assert cancel.returncode == 0 and json.loads(cancel.stdout)["cancelling"] == 1
        log = tmp_path / "run" / "mission_executor.log"
        assert wait_until(lambda: "cancelled: braked to hover" in log.read_text(), timeout=60), log.read_text()
    finally:
        cinecopter("graph", "down", env=env)
