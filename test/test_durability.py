"""Durability under kill -9 at random instants, real processes over DDS (isolated domain, localhost only).

* The recorder, SIGKILLed at seeded random instants (20 runs, five recorders at a time on one 100 Hz publisher):
  `cinecopter bag recover` keeps every message received more than one flush interval (1 s) before the kill, as one
  contiguous run, and what it writes is read whole by rosbags and by the mcap library (indexed and linear, CRCs
  checked); a recorder killed before its file holds an MCAP header gets a clear refusal, never a bad file.
  "Received" counts from the recorder's `receiving TOPIC` line (its first message), not from its subscription;
  that first message comes within a second of the subscription, and the publisher never stops a publish for
  0.5 s (both failed over Fast DDS's shared-memory transport: config/fastdds.xml).
* The plan store, with 8 clients submitting concurrently while the server is SIGKILLed and restarted: every plan
  acknowledged as accepted is listed afterwards under its id and name, with its exact text; no id is acknowledged
  twice; every index entry has its complete plan file.
`scripts/chaos durability N` runs the recorder part with N runs.
"""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import NonSeekingReader, make_reader
from rosbags.highlevel import AnyReader

from conftest import ROOT, RosClient
from test_bag_record import _publisher, _wait_line

sys.path.insert(0, str(ROOT / "scripts"))
from bench_server import answers, graph_env, plan_named, start_clients, start_server  # noqa: E402

from cinecopter_ros.bag.errors import InvalidBagError  # noqa: E402
from cinecopter_ros.bag.recover import recover  # noqa: E402
from cinecopter_ros.ros.transport import graph_transport  # noqa: E402

pytestmark = pytest.mark.graph  # node processes over DDS

RUNS = int(os.environ.get("CINECOPTER_DURABILITY_RUNS", "10"))  # scripts/chaos durability: 20
FLUSH_S = 1.0
DELIVERY_S = 0.5  # DDS delivery and scheduling on a loaded machine, on top of the flush interval


@pytest.fixture(scope="module")
def env():
    e = graph_env()
    e["ROS_DOMAIN_ID"] = str(random.randint(100, 200))
    e["RCUTILS_LOGGING_BUFFERED_STREAM"] = "0"
    graph_transport(e)  # the publisher too is a node of the graph
    return e


def _recorder(out: Path, env, log: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "cinecopter_ros.nodes.recorder_node", "--ros-args",
                             "-p", f"output:={out}", "-p", "topics:=[/test/stream]",
                             "-p", f"flush_interval:={FLUSH_S}"],
                            env=env, cwd=ROOT, stdout=open(log, "wb"), stderr=subprocess.STDOUT)


def _stamps_linear(path: Path) -> list[int]:
    """Message indices readable by the linear reader, CRCs checked, up to the first unreadable record."""
    out = []
    with open(path, "rb") as f:
        try:
            for _s, _c, m in NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False):
                out.append(m)
        except Exception:  # noqa: BLE001 - the truncated tail of a killed recorder's file
            pass
    return out


def _index_and_time(message) -> tuple[int, float]:
    text = message.data[8:].split(b"\x00")[0].decode()
    i, t = text.split(" ")
    return int(i), float(t)


def _check_readers(path: Path) -> int:
    """Both libraries read the whole file; returns the message count (equal in both)."""
    with AnyReader([path]) as reader:
        n_rosbags = sum(1 for conn, _t, raw in reader.messages() if reader.deserialize(raw, conn.msgtype) is not None)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        n_mcap = sum(1 for _ in reader.iter_messages())
    with open(path, "rb") as f:
        n_linear = sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages())
    assert n_rosbags == n_mcap == n_linear == (summary.statistics.message_count if summary.statistics else 0)
    return n_mcap


@pytest.mark.timeout(600)
def test_recorder_sigkill_at_random_instants_loses_at_most_the_last_flush(tmp_path, env):
    rng = random.Random(16)
    spec = {"topics": [{"name": "/test/stream", "type": "std_msgs/msg/String", "count": 100_000}],
            "rate": 100.0, "wait": 60.0, "settle": 0.0}
    pub = _publisher(spec, env)
    figures = []
    try:
        _wait_line(pub, "LATCHED", timeout=60)
        for wave in range(0, RUNS, 5):
            runs = []
            for k in range(wave, min(RUNS, wave + 5)):
                early = k % 5 == 4  # one in five dies while it starts (before or while it subscribes)
                out = tmp_path / f"killed-{k}.mcap"
                runs.append({"k": k, "out": out, "log": tmp_path / f"rec-{k}.log", "early": early,
                             "delay": rng.uniform(0.0, 1.5) if early else rng.uniform(0.2, 4.0)})
                runs[-1]["proc"] = _recorder(out, env, runs[-1]["log"])
                runs[-1]["started"] = time.time()
            pending = list(runs)
            deadline = time.time() + 60
            while pending and time.time() < deadline:
                for r in list(pending):
                    if "seen" not in r:
                        log = r["log"].read_text(errors="replace")
                        if "subscribed" not in r and "recording /test/stream" in log:
                            r["subscribed"] = time.time()
                        if "receiving /test/stream" in log:
                            # its first message: how long DDS took to match a late-joining reader is no loss
                            r["seen"] = time.time()
                            r.setdefault("subscribed", r["seen"])
                    base = r["started"] if r["early"] else r.get("seen")
                    if base is not None and time.time() >= base + r["delay"]:
                        r["proc"].send_signal(signal.SIGKILL)
                        r["killed"] = time.time()
                        r["proc"].wait(10)
                        pending.remove(r)
                time.sleep(0.02)
            assert not pending, "a recorder never started recording"
            for r in runs:
                figures.append(_judge(r, tmp_path))
    finally:
        pub.kill()
        out, _err = pub.communicate(timeout=10)
        slow = [line for line in out.splitlines() if line.startswith("SLOW")]
        print(f"\npublisher stalls (late > 0.1 s or publish > 0.05 s): {len(slow)}", *slow[:20], sep="\n")
    long_runs = [f["lost_s"] for f in figures if f["lost_s"] is not None and f["recording_s"] > FLUSH_S + DELIVERY_S]
    matching = [f["matching_s"] for f in figures if f["matching_s"] is not None]
    print(f"\nrecorder SIGKILL runs: {len(figures)}; recovered files {sum(f['recovered'] for f in figures)} "
          f"({sum(f['messages'] for f in figures)} messages), refused (killed before its MCAP header) "
          f"{sum(f['refused'] for f in figures)}; worst time lost before the kill {max(long_runs):.3f} s "
          f"(runs recording > {FLUSH_S + DELIVERY_S:g} s: {len(long_runs)}; publish-to-kill, delivery included); "
          f"unreadable files 0; subscribed to first message: worst {max(matching, default=0.0):.3f} s; "
          f"publisher stalls {len(slow)}")
    assert len(figures) == RUNS
    # over Fast DDS's shared memory: a publish stopped 2.0 s (a killed recorder's port mutex) in 2 of 45 runs, and
    # a recorder's first message came 0.5-2.7 s after it subscribed in most runs; over UDP 0 and 0.02-0.08 s
    worst_publish = max([float(line.split()[-1]) for line in slow], default=0.0)
    assert worst_publish < 0.5, f"the publisher stopped {worst_publish:.3f} s inside one publish"
    assert max(matching, default=0.0) < FLUSH_S, "a recorder received its first message after a second or more"
    assert sum(f["recovered"] and f["messages"] > 0 for f in figures) >= RUNS // 2


def _judge(r: dict, tmp_path: Path) -> dict:
    out, killed = r["out"], r["killed"]
    fixed = tmp_path / f"fixed-{r['k']}.mcap"
    fig = {"k": r["k"], "recovered": False, "refused": False, "messages": 0, "lost_s": None,
           "recording_s": killed - r["seen"] if "seen" in r else 0.0,
           "matching_s": r["seen"] - r["subscribed"] if "seen" in r else None}
    try:
        report = recover(out, fixed)
    except InvalidBagError as exc:
        # nothing was written yet: a clear refusal, and no output file; only a recorder killed while starting
        assert "seen" not in r or killed - r["seen"] <= FLUSH_S + DELIVERY_S, (r, exc)
        assert "not an MCAP file" in str(exc) or "cannot read" in str(exc), exc
        assert not fixed.exists() or fixed.stat().st_size == 0 or _check_readers(fixed) == 0
        fig["refused"] = True
        return fig
    fig["recovered"] = True
    n = _check_readers(fixed)
    assert n == report.messages
    assert n == len(_stamps_linear(out))  # every message the damaged file holds, nothing else
    fig["messages"] = n
    if n:
        with open(fixed, "rb") as f:
            got = [_index_and_time(m) for _s, _c, m in make_reader(f).iter_messages(log_time_order=True)]
        idx = [i for i, _ in got]
        assert idx == list(range(idx[0], idx[0] + len(idx))), "recovered messages are not one contiguous run"
        fig["lost_s"] = max(0.0, killed - max(t for _, t in got))
    elif r.get("seen"):
        fig["lost_s"] = killed - r["seen"]  # recording since then, nothing kept: all of it lost
    if fig["lost_s"] is not None and "seen" in r and killed - r["seen"] > FLUSH_S + DELIVERY_S:
        # recording for longer than a flush interval: what came before the last flush is kept
        assert fig["lost_s"] <= FLUSH_S + DELIVERY_S, (r, fig)
    return fig


# ------------------------------------------------------------------------------------------------ plan store
@pytest.mark.timeout(600)
def test_plan_store_keeps_every_acknowledged_plan_while_the_server_is_killed(tmp_path, env):
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    rng = random.Random(1616)
    store = tmp_path / "store"
    server = start_server(store, env, tmp_path / "server.log")
    clients = start_clients(8, 8, env, timeout=4.0)
    kills = 0
    try:
        for _ in range(3):
            time.sleep(rng.uniform(2.0, 5.0))
            server.send_signal(signal.SIGKILL)
            server.wait(10)
            kills += 1
            time.sleep(rng.uniform(0.2, 1.5))
            server = start_server(store, env, tmp_path / "server.log")
        got = answers(clients, timeout=500)
    finally:
        for c in clients:
            if c.poll() is None:
                c.kill()
    accepted = [a for a in got if a.get("accepted")]
    ids = [a["plan_id"] for a in accepted]
    assert len(ids) == len(set(ids)), "an id acknowledged twice"
    assert len({a["name"] for a in accepted}) == 64, "every client's every plan was acknowledged once at least"
    # a fresh server (as after a power cut) serves every acknowledged plan, whole
    server.send_signal(signal.SIGKILL)
    server.wait(10)
    server = start_server(store, env, tmp_path / "server.log")
    client = RosClient()
    try:
        from cinecopter_msgs.srv import GetFlightPlan, ListFlightPlans

        listing = client.call(ListFlightPlans, "/flight_plan/list", ListFlightPlans.Request(), timeout=60,
                              retry_every=5.0)
        listed = dict(zip(listing.plan_ids, listing.names))
        for a in accepted:
            assert listed.get(a["plan_id"]) == a["name"], (a, "not listed")
        for a in rng.sample(accepted, 8):
            got_plan = client.call(GetFlightPlan, "/flight_plan/get", GetFlightPlan.Request(plan_id=a["plan_id"]),
                                   timeout=60, retry_every=5.0)
            assert got_plan.found and got_plan.plan_text == plan_named(a["name"])
    finally:
        client.close()
        server.terminate()
        server.wait(20)
    index = json.loads((store / "index.json").read_text())
    for entry in index["plans"]:
        assert (store / f"{entry['plan_id']}.plan").read_text() == plan_named(entry["name"])
    print(f"\nplan store: {kills} server kills, {len(got)} answers, {len(accepted)} acknowledged, "
          f"{len(listed)} listed, all acknowledged present, 0 half-written")
