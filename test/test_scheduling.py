"""The scheduling policy a node process puts itself on ($CINECOPTER_SCHEDULING, ros/scheduling.py)."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from conftest import ROOT, wait_until

PY = sys.executable
BATCH, OTHER = os.SCHED_BATCH, os.SCHED_OTHER


def thread_policies(pid: int) -> dict[int, int]:
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            out[int(tid)] = os.sched_getscheduler(int(tid))
        except OSError:  # a thread that ended meanwhile
            pass
    return out


PROBE = """
import os, threading, time
early = threading.Event(); threading.Thread(target=early.wait, daemon=True).start()
from cinecopter_ros.ros.scheduling import apply_scheduling
print(apply_scheduling())
late = threading.Event(); threading.Thread(target=late.wait, daemon=True).start()
time.sleep(0.2)
print(sorted({os.sched_getscheduler(int(t)) for t in os.listdir('/proc/self/task')}))
"""


def run_probe(value: str | None):
    env = dict(os.environ)
    env.pop("CINECOPTER_SCHEDULING", None)
    if value is not None:
        env["CINECOPTER_SCHEDULING"] = value
    return subprocess.run([PY, "-c", PROBE], env=env, capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("name, policy", [("batch", BATCH), ("idle", os.SCHED_IDLE)])
def test_a_policy_reaches_the_threads_started_before_and_after(name, policy):
    out = run_probe(name)
    assert out.returncode == 0, out.stderr
    applied, policies = out.stdout.split("\n")[:2]
    assert applied == name
    assert policies == f"[{policy}]"


def test_without_a_name_the_inherited_policy_stays():
    out = run_probe(None)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == ["inherited", f"[{OTHER}]"]
    out = run_probe("normal")
    assert out.stdout.split("\n")[:2] == ["normal", f"[{OTHER}]"]


@pytest.mark.graph
def test_a_wrong_name_stops_a_node_before_it_starts_with_a_clear_error(tmp_path, ros_domain):
    env = dict(os.environ, CINECOPTER_SCHEDULING="realtime")
    node = subprocess.run([PY, "-m", "cinecopter_ros.nodes.flight_plan_server", "--ros-args", "-p",
                           f"store_dir:={tmp_path}"], env=env, capture_output=True, text=True, timeout=60)
    assert node.returncode == 1
    assert "CINECOPTER_SCHEDULING='realtime': expected one of normal, batch" in node.stderr
    recorder = subprocess.run([PY, "-m", "cinecopter_ros.nodes.recorder_node", "--ros-args", "-p",
                               f"output:={tmp_path / 'b.mcap'}"], env=env, capture_output=True, text=True, timeout=60)
    assert recorder.returncode == 2
    assert "bag record: CINECOPTER_SCHEDULING='realtime'" in recorder.stderr
    assert not (tmp_path / "b.mcap").exists()


@pytest.mark.graph
def test_a_node_on_batch_has_every_thread_on_it_fast_dds_included(start_node, tmp_path, ros_domain):
    env = dict(os.environ, CINECOPTER_SCHEDULING="batch")
    node = start_node("cinecopter_ros.nodes.flight_plan_server", "-p", f"store_dir:={tmp_path}", env=env)
    # up = its DDS participant exists: Fast DDS names its threads dds.*
    names = lambda: [open(f"/proc/{node.proc.pid}/task/{t}/comm").read().strip()  # noqa: E731
                     for t in os.listdir(f"/proc/{node.proc.pid}/task")]
    assert wait_until(lambda: node.alive() and sum(n.startswith("dds.") for n in names()) >= 3, timeout=30), \
        node.output()
    policies = thread_policies(node.proc.pid)
    assert len(policies) >= 5
    assert set(policies.values()) == {BATCH}, policies


def test_fly_refuses_a_wrong_name_before_starting_anything(tmp_path):
    env = dict(os.environ, CINECOPTER_SCHEDULING="fifo")
    out = subprocess.run([PY, "-m", "cinecopter_ros.cli.main", "fly", "config/plans/example1.yaml", "--bag",
                          str(tmp_path / "f.mcap"), "--run-dir", str(tmp_path / "run")], env=env, capture_output=True,
                         text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 2
    assert "CINECOPTER_SCHEDULING='fifo': expected one of normal, batch" in out.stderr
    assert not (tmp_path / "f.mcap").exists() and not list((tmp_path / "run").glob("*.pid"))
