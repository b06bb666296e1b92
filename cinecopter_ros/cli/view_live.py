"""`cinecopter view --live`: the running graph streamed to rerun (rclpy wiring of ``viz/rerun_live.LiveScene``)."""
from __future__ import annotations

import json
import sys
import time

from cinecopter_ros.cli.exits import EXIT_INVALID, EXIT_OK, fail


def _topics():
    """(topic, message class, latched?, LiveScene method name) the live view listens to."""
    from cinecopter_msgs.msg import CameraReference, FlatSetpoint, FlightPlan, Trajectory
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry, Path
    from std_msgs.msg import Float64

    return [("/flight_plan/active", FlightPlan, True, "on_plan"), ("/trajectory/path", Path, True, "on_path"),
            ("/trajectory/active", Trajectory, True, "on_trajectory"), ("/drone/odom", Odometry, False, "on_odom"),
            ("/mission/flat_setpoint", FlatSetpoint, False, "on_setpoint"),
            ("/camera/pose", PoseStamped, False, "on_camera_pose"), ("/camera/zoom", Float64, False, "on_zoom"),
            ("/camera/reference", CameraReference, False, "on_camera_reference")]


def _sink(rec, args, blueprint) -> str:
    """Where the stream goes: a file (-o), the web viewer (--serve) or a spawned native viewer."""
    if args.output is not None:
        rec.save(str(args.output), default_blueprint=blueprint)
        return str(args.output)
    if args.serve:
        import rerun as rr
        url = rec.serve_grpc(default_blueprint=blueprint)
        rr.serve_web_viewer(connect_to=url, open_browser=False)
        return url
    rec.spawn(default_blueprint=blueprint)
    return "rerun viewer"


def run_live(args) -> int:
    import rclpy
    import rerun as rr
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import QoSProfile

    from cinecopter_ros.cli.rosclient import close_client_node, open_client_node
    from cinecopter_ros.ros.cdr import decoder
    from cinecopter_ros.ros.qos import LATCHED, STREAM
    from cinecopter_ros.viz.rerun_live import LiveScene

    rec = rr.RecordingStream("cinecopter", recording_id=f"live-{int(time.time())}")
    scene = LiveScene(rec)
    try:
        where = _sink(rec, args, scene.default_blueprint())
    except Exception as exc:  # noqa: BLE001 - no viewer binary, a port taken...: say it, exit 1
        return fail(f"view --live: cannot open the rerun stream: {exc}", EXIT_INVALID)
    print(f"streaming the live graph to {where}", file=sys.stderr)
    node = open_client_node("cinecopter_view_live")
    bad: dict[str, int] = {}
    # a deep reader history absorbs bursts while rerun logging keeps this process busy (matching ignores depth)
    deep = QoSProfile(history=STREAM.history, depth=1000, reliability=STREAM.reliability,
                      durability=STREAM.durability)

    def callback(topic, decode, handle):
        def on_message(data: bytes) -> None:
            try:
                handle(decode(data))
            except Exception as exc:  # noqa: BLE001 - a message of another definition: skip it, say it once
                bad[topic] = bad.get(topic, 0) + 1
                if bad[topic] == 1:
                    node.get_logger().warning(f"{topic}: message not shown ({type(exc).__name__}: {exc})")
        return on_message

    for topic, cls, latched, method in _topics():
        node.create_subscription(cls, topic, callback(topic, decoder(cls), getattr(scene, method)),
                                 LATCHED if latched else deep, raw=True)
    from geometry_msgs.msg import PoseStamped

    from cinecopter_ros.viz.scene import subject_name

    subjects: set[str] = set()

    def follow_new_subjects() -> None:
        """Subjects appear when their tracker starts: subscribe to each /targets/NAME/pose the graph offers."""
        for topic, types in node.get_topic_names_and_types():
            name = subject_name(topic)
            if name and name not in subjects and "geometry_msgs/msg/PoseStamped" in types:
                subjects.add(name)
                node.create_subscription(PoseStamped, topic, callback(
                    topic, decoder(PoseStamped), lambda msg, n=name: scene.on_subject(n, msg)), deep, raw=True)

    deadline = time.monotonic() + args.duration if args.duration > 0 else None
    next_look = 0.0
    try:
        while rclpy.ok() and (deadline is None or time.monotonic() < deadline):
            if time.monotonic() >= next_look:
                follow_new_subjects()
                next_look = time.monotonic() + 1.0
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        close_client_node(node)
        rec.flush()
        rec.disconnect()
    if args.json:
        print(json.dumps({"sink": where, "messages": scene.counts, "not_shown": bad}))
    else:
        print(f"{sum(scene.counts.values())} messages streamed: "
              + ", ".join(f"{t} {n}" for t, n in sorted(scene.counts.items())), file=sys.stderr)
    return EXIT_OK
