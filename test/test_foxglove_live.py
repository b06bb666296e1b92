"""`cinecopter graph up --foxglove PORT`: the live graph over Foxglove's WebSocket protocol, checked with an
independent client (the `websockets` package, test/foxglove_client.py) that decodes what it receives with rosbags
from the schemas the server advertised; bad clients are logged and ignored; a taken port is a clear error."""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from conftest import ROOT, fly_argv, fresh_domain_id, wait_until
from foxglove_client import FoxgloveClient

pytestmark = pytest.mark.graph  # starts DDS processes: not in scripts/test --fast

STREAMS = ("/drone/odom", "/tf", "/clock", "/camera/pose", "/camera/zoom")   # published continuously
LATCHED = ("/flight_plan/markers", "/flight_plan/active", "/tf_static")            # transient-local, once per change


def cinecopter(*args: str, env: dict, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cinecopter_ros.cli.main", *args], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def processes_of(rundir: Path) -> list[int]:
    """PIDs of live processes whose command line names a cinecopter node with this run directory's ROS domain."""
    return [int(p.read_text()) for p in rundir.glob("*.pid") if Path(f"/proc/{int(p.read_text())}").exists()]


@pytest.fixture(scope="module")
def live_graph(tmp_path_factory, ros_domain):
    """The default graph with the Foxglove bridge, and a plan submitted so the latched topics exist."""
    rundir = tmp_path_factory.mktemp("foxglove") / "run"
    env = dict(os.environ, CINECOPTER_RUN_DIR=str(rundir))
    port = free_port()
    up = cinecopter("graph", "up", "--foxglove", str(port), "--json", env=env)
    try:
        assert up.returncode == 0, up.stderr
        nodes = json.loads(up.stdout)["nodes"]
        assert nodes["foxglove_bridge"]["alive"], nodes
        submitted = cinecopter("plan", "submit", str(ROOT / "config/plans/example1.yaml"), "--activate", env=env)
        assert submitted.returncode == 0, submitted.stderr
        yield {"env": env, "port": port, "rundir": rundir, "plan_id": submitted.stdout.strip(),
               "url": f"ws://127.0.0.1:{port}", "pids": {n: i["pid"] for n, i in nodes.items()}}
    finally:
        cinecopter("graph", "down", env=env)


def bridge_log(graph) -> str:
    return (graph["rundir"] / "foxglove_bridge.log").read_text(errors="replace")


def test_client_sees_channels_subscribes_and_decodes(live_graph):
    client = FoxgloveClient(live_graph["url"])
    try:
        assert client.subprotocol in ("foxglove.sdk.v1", "foxglove.websocket.v1"), client.subprotocol
        wanted = STREAMS + LATCHED
        assert client.wait_for(lambda: all(client.channel(t) for t in wanted), timeout=30), \
            [t for t in wanted if not client.channel(t)]
        assert client.server_info is not None and "time" in client.server_info.get("capabilities", [])
        for ch in client.channels.values():   # every channel carries its ROS 2 schema, the custom types' too
            assert ch["encoding"] == "cdr" and ch["schemaEncoding"] == "ros2msg" and ch["schema"], ch
        assert client.channel("/flight_plan/active")["schemaName"] == "cinecopter_msgs/msg/FlightPlan"
        assert "MSG: cinecopter_msgs/" in client.channel("/flight_plan/active")["schema"]
        assert client.channel("/flight_plan/markers")["schemaName"] == "visualization_msgs/msg/MarkerArray"
        subs = client.subscribe([client.channel(t)["id"] for t in wanted])
        by_topic = {t: subs[client.channel(t)["id"]] for t in wanted}
        assert client.wait_for(lambda: all(len(client.messages[by_topic[t]]) >= 10 for t in STREAMS)
                               and all(client.messages[by_topic[t]] for t in LATCHED), timeout=60), \
            {t: len(client.messages[s]) for t, s in by_topic.items()}
        counts = {t: len(client.messages[s]) for t, s in by_topic.items()}
        print("messages received per channel:", counts)
        decoded = {t: [client.decode(s, payload) for _, payload in client.messages[s]] for t, s in by_topic.items()}
        odom = decoded["/drone/odom"]
        assert all(m.header.frame_id == "map" and m.child_frame_id == "base_link" for m in odom)
        # hovering at the configured home (config/simulator.yaml: [0, 0, 2])
        assert all(abs(m.pose.pose.position.z - 2.0) < 0.5 for m in odom), [m.pose.pose.position for m in odom[:3]]
        stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in odom]
        assert stamps == sorted(stamps) and stamps[-1] > stamps[0]   # forwarded in order, time advancing
        clock = [m.clock.sec + m.clock.nanosec * 1e-9 for m in decoded["/clock"]]
        assert clock == sorted(clock) and clock[-1] > clock[0]
        plan = decoded["/flight_plan/active"][-1]
        assert plan.plan_id == live_graph["plan_id"] and len(plan.waypoints) == 4
        markers = decoded["/flight_plan/markers"][-1].markers
        assert len(markers) >= 4 and all(m.header.frame_id == "map" for m in markers)
        assert client.times, "no time broadcast (Capability.Time)"
        # the viewer runs on the CPU the flight leaves: every thread of the bridge, the SDK's server ones too
        pid = live_graph["pids"]["foxglove_bridge"]
        policies = {int(t): os.sched_getscheduler(int(t)) for t in os.listdir(f"/proc/{pid}/task")}
        assert set(policies.values()) == {os.SCHED_IDLE}, policies
    finally:
        client.close()


def test_tf_frames_reach_the_client(live_graph):
    client = FoxgloveClient(live_graph["url"])
    try:
        assert client.wait_for(lambda: client.channel("/tf") and client.channel("/tf_static"), timeout=30)
        assert client.channel("/tf")["schemaName"] == "tf2_msgs/msg/TFMessage"
        subs = client.subscribe([client.channel(t)["id"] for t in ("/tf", "/tf_static")])
        tf, static = (subs[client.channel(t)["id"]] for t in ("/tf", "/tf_static"))
        assert client.wait_for(lambda: len(client.messages[tf]) >= 10 and client.messages[static], timeout=30), \
            (len(client.messages[tf]), len(client.messages[static]))
        frames = {(t.header.frame_id, t.child_frame_id) for s in (tf, static) for _, p in client.messages[s]
                  for t in client.decode(s, p).transforms}
        # the chain Foxglove's 3D panel draws: map -> base_link -> camera_link -> camera_optical
        assert {("map", "base_link"), ("base_link", "camera_link"), ("camera_link", "camera_optical")} <= frames, \
            frames
    finally:
        client.close()


def test_unsubscribe_stops_the_stream_and_the_ros_subscription(live_graph):
    client = FoxgloveClient(live_graph["url"])
    try:
        assert client.wait_for(lambda: client.channel("/camera/pose"), timeout=30)
        cid = client.channel("/camera/pose")["id"]
        sub = client.subscribe([cid])[cid]
        assert client.wait_for(lambda: len(client.messages[sub]) >= 10, timeout=30)
        client.unsubscribe([sub])
        client.pump(1.0)  # what was in flight
        n = len(client.messages[sub])
        client.pump(2.0)
        assert len(client.messages[sub]) == n, "messages kept coming after unsubscribe"
        # the bridge lets go of a topic no client wants (polled every 0.5 s)
        assert wait_until(lambda: "no client on /camera/pose: unsubscribed" in bridge_log(live_graph), timeout=10)
    finally:
        client.close()


def _half_frame(port: int) -> None:
    """A client that completes the handshake, starts a frame and vanishes mid-frame."""
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                  b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
                  b"Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n")
        assert b" 101 " in s.recv(4096).split(b"\r\n", 1)[0]
        # a masked text frame announcing 200 bytes, of which 10 arrive
        s.sendall(bytes([0x81, 0x80 | 126, 0, 200]) + b"\x01\x02\x03\x04" + b"0123456789")


def _misbehave(url: str, port: int) -> None:
    """Garbage, subscriptions to unknown channels, clients that vanish mid-frame or subscribed to everything."""
    bad = FoxgloveClient(url)
    bad.wait_for(lambda: bad.channel("/drone/odom"), timeout=30)
    for junk in ("not json at all", "{\"op\": \"frobnicate\"}", "{\"op\": \"subscribe\"}", "[1, 2, 3]",
                 json.dumps({"op": "subscribe", "subscriptions": [{"id": 77, "channelId": 987654}]}),
                 json.dumps({"op": "subscribe", "subscriptions": [{"id": "x", "channelId": None}]}),
                 json.dumps({"op": "unsubscribe", "subscriptionIds": [4242]}),
                 b"\x00\xff\xfe garbage binary", b"\x01"):
        try:
            bad.send(junk)
        except Exception:  # the server may close a connection that misbehaves: that is allowed
            break
    try:
        bad.pump(1.0)
    except Exception:
        pass
    bad.ws.close()
    for _ in range(3):
        _half_frame(port)
    # a client subscribed to everything that disconnects without a word
    rude = FoxgloveClient(url)
    rude.wait_for(lambda: rude.channel("/drone/odom"), timeout=30)
    rude.subscribe(list(rude.channels))
    rude.pump(0.5)
    rude.ws.socket.close()


def _caught(f, *args) -> list[BaseException]:
    try:
        f(*args)
    except BaseException as exc:  # noqa: BLE001 - reported by the test's thread
        return [exc]
    return []


def _misbehaviour_logged(log: str) -> None:
    """Every bad request was logged (by the SDK's server, into its node's log)."""
    assert log.count("Invalid message from") >= 6, log
    assert "unknown channel: 987654" in log, log
    assert log.count("Connection reset") >= 3, log  # the clients that vanished mid-frame or without a close


def test_garbage_unknown_channels_and_vanishing_clients_are_ignored(live_graph):
    log_before = len(bridge_log(live_graph))
    _misbehave(live_graph["url"], live_graph["port"])

    # the bridge and the graph go on: a new client is served as before
    pids = live_graph["pids"]
    assert all(Path(f"/proc/{pid}").exists() for pid in pids.values()), pids
    good = FoxgloveClient(live_graph["url"])
    try:
        assert good.wait_for(lambda: good.channel("/drone/odom"), timeout=30)
        cid = good.channel("/drone/odom")["id"]
        sub = good.subscribe([cid])[cid]
        assert good.wait_for(lambda: len(good.messages[sub]) >= 10, timeout=30), len(good.messages[sub])
        stamps = [good.decode(sub, p).header.stamp.sec for _, p in good.messages[sub]]
        assert stamps == sorted(stamps)
    finally:
        good.close()
    log = bridge_log(live_graph)[log_before:]
    print(log[-3000:])
    _misbehaviour_logged(log)  # and none reached the graph
    assert all(Path(f"/proc/{pid}").exists() for pid in pids.values()), pids


def test_port_in_use_is_a_clear_error_and_starts_nothing(tmp_path, ros_domain):
    env = dict(os.environ, CINECOPTER_RUN_DIR=str(tmp_path / "run"))
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        result = cinecopter("graph", "up", "--foxglove", str(port), env=env)
        assert result.returncode == 2, (result.stdout, result.stderr)
        assert f"127.0.0.1:{port}" in result.stderr and "in use" in result.stderr, result.stderr
        assert not list((tmp_path / "run").glob("*.pid")) and not processes_of(tmp_path / "run")
        # the same for a flight, before any node starts
        fly = cinecopter("fly", str(ROOT / "config/plans/example1.yaml"), "--bag", str(tmp_path / "f.mcap"),
                         "--foxglove", str(port), "--run-dir", str(tmp_path / "fly"), env=env)
        assert fly.returncode == 2 and f"127.0.0.1:{port}" in fly.stderr, fly.stderr
        assert not (tmp_path / "f.mcap").exists() and not list((tmp_path / "fly").glob("*.pid"))
        # the node alone (a port taken between the check and its bind) exits 2 and says why
        node = subprocess.run([sys.executable, "-m", "cinecopter_ros.nodes.foxglove_bridge", "--ros-args",
                               "-p", f"port:={port}"], env=env, cwd=ROOT, capture_output=True, text=True,
                              timeout=60)
        assert node.returncode == 2 and "in use" in node.stderr, (node.returncode, node.stderr[-2000:])
        # and a flight's recorder, which serves the flight's live view: no bag left behind either
        rec = subprocess.run([sys.executable, "-m", "cinecopter_ros.nodes.recorder_node", "--ros-args",
                              "-p", f"output:={tmp_path / 'r.mcap'}", "-p", f"foxglove_port:={port}"], env=env,
                             cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert rec.returncode == 2 and "in use" in rec.stderr, (rec.returncode, rec.stderr[-2000:])
        assert not (tmp_path / "r.mcap").exists()


def test_fly_with_foxglove_serves_the_flight_as_it_flies(tmp_path, ros_domain):
    port = free_port()
    run_dir = tmp_path / "run"
    # its own domain: the module's graph (live_graph) may still run on ros_domain
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    fly = subprocess.Popen(fly_argv(ROOT / "config/plans/example1.yaml", tmp_path / "f.mcap", "--run-dir",
                                    str(run_dir), "--foxglove", str(port), "--json"),
                           cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wanted = ("/mission/flat_setpoint", "/drone/odom", "/tf", "/flight_plan/markers", "/trajectory/path")
    client, misbehaving, failures = None, None, []
    subs: dict[str, int] = {}
    try:
        deadline = time.monotonic() + 120
        while client is None and time.monotonic() < deadline and fly.poll() is None:
            try:
                client = FoxgloveClient(f"ws://127.0.0.1:{port}", open_timeout=2)
            except OSError:
                time.sleep(0.2)
        assert client is not None, "the live view of the flight never listened"
        # the flight's recorder serves it: clients that misbehave meanwhile touch neither the flight nor its record
        misbehaving = threading.Thread(target=lambda: failures.extend(_caught(_misbehave, f"ws://127.0.0.1:{port}",
                                                                              port)), daemon=True)
        misbehaving.start()
        while fly.poll() is None and time.monotonic() < deadline + 300:
            try:
                client.pump(0.2)
            except Exception:  # the bridge stops with the flight
                break
            new = [t for t in wanted if t not in subs and client.channel(t)]
            if new:
                subs.update({t: s for t, s in zip(new, client.subscribe([client.channel(t)["id"] for t in new])
                                                  .values())})
        stdout, stderr = fly.communicate(timeout=120)
    finally:
        if fly.poll() is None:
            fly.kill()
        if client is not None:
            try:
                client.close()
            except Exception:
                pass
    assert fly.returncode == 0, stderr[-3000:]
    misbehaving.join(60)
    assert not misbehaving.is_alive() and not failures, failures
    plan_id = json.loads(stdout)["plan_id"]
    counts = {t: len(client.messages[s]) for t, s in subs.items()}
    print("received during the flight:", counts)
    assert set(subs) == set(wanted), counts
    setpoints = [client.decode(subs["/mission/flat_setpoint"], p) for _, p in client.messages[subs["/mission/flat_setpoint"]]]
    assert len(setpoints) >= 10 and {m.plan_id for m in setpoints} == {plan_id}
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in setpoints]
    assert stamps == sorted(stamps)                                   # forwarded in order
    assert max(m.trajectory_time for m in setpoints) > 10.0          # example 1's trajectory lasts ~18 s
    assert counts["/drone/odom"] >= 10 and counts["/tf"] >= 10 and counts["/trajectory/path"] >= 1
    # a flight records: its recorder serves the view from the subscriptions it records with (no bridge node)
    assert not (run_dir / "foxglove_bridge.log").exists()
    log = (run_dir / "recorder.log").read_text()
    assert "Foxglove server stopped:" in log and "frames forwarded, 0 dropped" in log, log[-2000:]
    _misbehaviour_logged(log)
    assert "wrote " in log and " messages on " in log, log[-2000:]  # the bag finalised
