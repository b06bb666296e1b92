"""`--composed`: the 100 Hz chain (simulator, executor, camera controller, fusion) in one process on one executor
(nodes/container.py), flown and stopped like the graph of one process per node, and a composed process that dies
ending the flight with a clear error."""
from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest
from mcap.reader import make_reader

from conftest import ROOT, fly, fly_argv, fresh_domain_id
from test_fly import PLANS, camera_rates_deg_s

from cinecopter_ros.cli.graph import COMPOSED_NODES, CONTAINER
from cinecopter_ros.nodes.container import main as container_main
from cinecopter_ros.nodes.container import parse_segments


def test_segments_name_each_node_its_module_file_and_arguments():
    argv = ["--node", "simulator", "cinecopter_ros.nodes.simulator", "sim.yaml", "-p", "seed:=3",
            "--node", "attitude_fusion", "cinecopter_ros.nodes.attitude_fusion_node", "fusion.yaml"]
    assert parse_segments(argv) == [
        ("simulator", "cinecopter_ros.nodes.simulator", "sim.yaml", ["-p", "seed:=3"]),
        ("attitude_fusion", "cinecopter_ros.nodes.attitude_fusion_node", "fusion.yaml", [])]


@pytest.mark.parametrize("argv, needle", [
    ([], "expected --node"),
    (["simulator"], "expected --node"),
    (["--node", "simulator", "cinecopter_ros.nodes.simulator"], "needs NAME MODULE PARAMS_FILE"),
    (["--node", "a", "m", "f", "--node", "a", "m", "f"], "appears twice"),
])
def test_bad_segments_are_named(argv, needle):
    with pytest.raises(ValueError, match=needle):
        parse_segments(argv)


@pytest.mark.parametrize("module, needle", [("cinecopter_ros.nodes.no_such_node", "no_such_node"),
                                            ("cinecopter_ros.angles", "has no NODE class")])
def test_a_module_that_is_not_a_node_is_a_usage_error(capsys, module, needle):
    assert container_main(["--node", "x", module, "x.yaml"]) == 2
    assert needle in capsys.readouterr().err


@pytest.mark.graph
def test_fly_composed_flies_example1_in_one_process_within_the_same_acceptance(tmp_path):
    run = tmp_path / "run"
    code, doc, err = fly(PLANS / "example1.yaml", tmp_path / "flight.mcap", "--composed", "--run-dir", str(run))
    assert code == 0, err
    assert doc["success"] is True
    # one process for the chain, its own for the planner, the server and the recorder
    processes = set(doc["node_cpu_s"])
    assert CONTAINER in processes and not processes & set(COMPOSED_NODES), processes
    assert {"trajectory_planner", "flight_plan_server", "recorder"} <= processes
    # each composed node's log is the container's, and all of them wrote to it
    log = (run / "simulator.log")
    assert log.is_symlink() and log.resolve() == (run / f"{CONTAINER}.log").resolve()
    text = log.read_text()
    for name in ("simulator", "mission_executor", "camera_controller", "attitude_fusion"):
        assert f"[{name}]" in text, name
    s = doc["summary"]
    print(f"composed: {doc['real_time_factor']:.2f}x real time, tracking {s['max_position_error_m']:.3f} m, "
          f"camera max {s['max_camera_rate_deg_s']:.1f} deg/s, POI rms {s['poi_framing_rms_deg']:.2f} deg")
    assert s["max_trajectory_time_s"] == pytest.approx(s["trajectory_duration_s"], abs=0.02)
    assert s["max_position_error_m"] < 0.15 and s["max_thrust_direction_error_rad"] < 0.25
    assert camera_rates_deg_s(tmp_path / "flight.mcap").max() <= 20.0
    assert s["poi_framing_rms_deg"] < 1.0


@pytest.mark.graph
def test_killing_the_composed_process_mid_flight_ends_the_flight_with_a_clear_error(tmp_path):
    run, bag = tmp_path / "run", tmp_path / "flight.mcap"
    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    proc = subprocess.Popen(fly_argv(PLANS / "benchmark2.yaml", bag, "--composed", "--run-dir", str(run),
                                     "--real-time-factor", "1"), cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for line in proc.stderr:  # fly says when the mission starts
            if "flying" in line:
                break
        time.sleep(3.0)
        pid = int((run / f"{CONTAINER}.pid").read_text())
        os.kill(pid, signal.SIGKILL)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0
    assert "nodes died mid-flight" in err and "simulator" in err and "mission_executor" in err, err
    # the recorder, a process of its own, kept what came before
    with open(bag, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count > 300


@pytest.mark.graph
def test_composed_nodes_hand_messages_over_as_objects_and_keep_dds_for_the_rest(ros_domain):
    """Two nodes on one bus: the subscriber of a composed publisher's topic gets the very message object on the
    executor's thread, with no DDS subscription; a topic nobody composed publishes stays on DDS; a latched one too."""
    import threading

    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from cinecopter_ros.ros.cdr import subscribe_decoded
    from cinecopter_ros.ros.intra_process import IntraProcessBus, LocalPublisher, composed_class, local_subscribers
    from cinecopter_ros.ros.qos import LATCHED, STREAM
    from cinecopter_ros.ros.runner import make_executor

    context = rclpy.Context()
    rclpy.init(context=context)
    bus = IntraProcessBus()
    try:
        talker = composed_class(Node, bus)("talker", context=context)
        listener = composed_class(Node, bus)("listener", context=context)
        got, decoded, threads = [], [], []
        pub = talker.create_publisher(Float64, "/intra/x", STREAM)
        latched = talker.create_publisher(Float64, "/intra/latched", LATCHED)
        listener.create_subscription(Float64, "/intra/x", lambda m: (got.append(m), threads.append(
            threading.get_ident())), STREAM)
        subscribe_decoded(listener, Float64, "/intra/x", decoded.append, STREAM)
        listener.create_subscription(Float64, "/intra/latched", got.append, LATCHED)
        listener.create_subscription(Float64, "/intra/outside", got.append, STREAM)
        executor = make_executor(context=context)
        executor.add_node(talker)
        executor.add_node(listener)
        bus.seal(executor)
        assert isinstance(pub, LocalPublisher) and not isinstance(latched, LocalPublisher)
        assert local_subscribers(talker, "/intra/x") == {("/", "listener")}
        assert listener.count_subscribers("/intra/x") == 0  # off DDS
        assert listener.count_subscribers("/intra/latched") == 1 and listener.count_subscribers("/intra/outside") == 1
        sent = [Float64(data=float(i)) for i in range(5)]
        worker = threading.Thread(target=lambda: [pub.publish(m) for m in sent])  # as the simulator's loop does
        worker.start()
        worker.join()
        deadline = 50
        while (len(got) < 5 or len(decoded) < 5) and deadline:
            executor.spin_once(timeout_sec=0.05)
            deadline -= 1
        assert [id(m) for m in got[:5]] == [id(m) for m in sent] and decoded == sent
        assert set(threads) == {threading.get_ident()}  # on the executor's thread, not the publisher's
        assert bus.delivered == 10
        executor.shutdown()
    finally:
        rclpy.shutdown(context=context)
