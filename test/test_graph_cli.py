"""`cinecopter graph up|status|down` starts every node as its own process and leaves nothing behind."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from conftest import ROOT, wait_until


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

    status = json.loads(cinecopter("graph", "status", "--json", env=env).stdout)["nodes"]
    assert {name: info["pid"] for name, info in status.items() if info["alive"]} == pids

    # The graph answers: the flight-plan server lists (no) plans through its service.
    listed = cinecopter("plan", "list", "--json", env=env)
    assert listed.returncode == 0, listed.stderr
    assert json.loads(listed.stdout)["plan_ids"] == []

    down = cinecopter("graph", "down", "--json", env=env)
    assert down.returncode == 0
    assert all(info["stopped"] for info in json.loads(down.stdout)["nodes"].values())
    gone = wait_until(lambda: not any(Path(f"/proc/{pid}").exists() for pid in pids.values()), timeout=15)
    assert gone, f"processes left behind: {pids}"
    status = json.loads(cinecopter("graph", "status", "--json", env=env).stdout)["nodes"]
    assert not any(info["alive"] for info in status.values())
    assert not list((tmp_path / "run").glob("*.pid"))


def test_commands_exit_5_when_the_graph_is_down(tmp_path, ros_domain):
    env = dict(os.environ, CINECOPTER_RUN_DIR=str(tmp_path / "run"))
    result = cinecopter("plan", "list", env=env)
    assert result.returncode == 5, result.stderr
    assert "not available" in result.stderr


def test_usage_error_exits_2(tmp_path):
    result = subprocess.run([sys.executable, "-m", "cinecopter_ros.cli.main", "plan", "frobnicate"],
                            cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
