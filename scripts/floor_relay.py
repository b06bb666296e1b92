#!/usr/bin/env python3
"""The rclpy floor of an on-board node: its topics and message rates, none of its computation.

    floor_relay.py ROLE OUT.json [--bare]   (ROLE: mission_executor, camera_controller or attitude_fusion)
    floor_relay.py sink               (takes every relay's topic, raw: a reader like the simulator or recorder)

A relay takes the same 100 Hz and 50 Hz streams as the node ROLE (the same types, QoS and raw decoding, on the same
EventsExecutor and garbage-collector settings) and, for each message of the stream that drives ROLE, publishes
messages of ROLE's output types (the stamp of the driving message, fields zero) on /floor/ROLE/...
(/floor_bare/ROLE/... for ``--bare``). Started beside a
flight at real time with two sinks, each of its publications has two readers in two other processes, as ROLE's own
have (the simulator and the recorder). What it costs is what any node of that shape costs in rclpy and Fast DDS
before it computes anything: the lower bound that `scripts/bench_graph.py --onboard` prints next to each node.
On SIGINT it writes its CPU time between the first and the last driving message, and that wall time, to OUT.json.
``--bare``: nothing decoded, and bytes serialized once at the start published each time (rclpy's raw publish), the
least any rclpy node with those streams can cost.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from geometry_msgs.msg import PoseStamped, QuaternionStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from cinecopter_msgs.msg import CameraReference, FlatSetpoint, HeadingReference
from cinecopter_ros.ros.cdr import subscribe_decoded
from cinecopter_ros.ros.qos import STREAM
from cinecopter_ros.ros.runner import run_node
from cinecopter_ros.ros.stamps import to_time_msg

#: role -> (the streams it takes, the one that drives its publications, what it publishes per driving message)
ROLES = {
    "mission_executor": ({"/clock": Clock, "/drone/odom": Odometry, "/camera/pose": PoseStamped,
                          "/camera/reference": CameraReference}, "/clock",
                         {"setpoint": MultiDOFJointTrajectory, "flat_setpoint": FlatSetpoint}),
    "camera_controller": ({"/mission/flat_setpoint": FlatSetpoint, "/camera/pose": PoseStamped},
                          "/mission/flat_setpoint",
                          {"heading_reference": HeadingReference, "camera_reference": CameraReference}),
    "attitude_fusion": ({"/mission/flat_setpoint": FlatSetpoint, "/camera/heading_reference": HeadingReference,
                         "/camera/reference": CameraReference}, "/mission/flat_setpoint",
                        {"attitude_reference": QuaternionStamped, "gimbal_command": JointState}),
}


#: bare or not -> the relay's namespace of topics (both kinds can run beside one flight)
PREFIXES = {False: "floor", True: "floor_bare"}


def _stamp_of(msg):
    return msg.clock if hasattr(msg, "clock") else msg.header.stamp


def _output(msg_type, stamp):
    msg = msg_type()
    if msg_type is MultiDOFJointTrajectory:
        msg.points = [MultiDOFJointTrajectoryPoint()]
    elif msg_type is JointState:
        msg.name, msg.position = ["gimbal_yaw", "gimbal_pitch", "gimbal_roll"], [0.0, 0.0, 0.0]
    msg.header.stamp, msg.header.frame_id = stamp, "map"
    return msg


class FloorRelay(Node):
    def __init__(self, role: str, out: Path, bare: bool):
        prefix = PREFIXES[bare]
        super().__init__(f"{prefix}_{role}")
        inputs, self.trigger, outputs = ROLES[role]
        self.out, self.bare = out, bare
        self.pubs = [(t, self.create_publisher(t, f"/{prefix}/{role}/{name}", STREAM)) for name, t in outputs.items()]
        self.serialized = [serialize_message(_output(t, Clock().clock)) for t, _ in self.pubs] if bare else []
        for topic, msg_type in inputs.items():
            callback = self.on_trigger if topic == self.trigger else self.on_input
            if bare:
                self.create_subscription(msg_type, topic, callback, STREAM, raw=True)
            else:
                subscribe_decoded(self, msg_type, topic, callback, STREAM)
        self.first = self.last = None  # (wall, cpu) at the first and the last driving message
        self.count = 0

    def on_input(self, msg) -> None:
        pass

    def on_trigger(self, msg) -> None:
        if self.bare:
            for (_, pub), data in zip(self.pubs, self.serialized):
                pub.publish(data)
        else:
            stamp = to_time_msg(_stamp_of(msg))
            for msg_type, pub in self.pubs:
                pub.publish(_output(msg_type, stamp))
        now = (time.monotonic(), time.process_time())
        self.first = self.first or now
        self.last, self.count = now, self.count + 1

    def close(self) -> None:
        if self.first is None:
            return
        wall, cpu = self.last[0] - self.first[0], self.last[1] - self.first[1]
        self.out.write_text(json.dumps({"messages": self.count, "wall_s": wall, "cpu_s": cpu}))


class Sink(Node):
    def __init__(self):
        super().__init__("floor_sink")
        for prefix in PREFIXES.values():
            for role, (_, _, outputs) in ROLES.items():
                for name, msg_type in outputs.items():
                    self.create_subscription(msg_type, f"/{prefix}/{role}/{name}", lambda data: None, STREAM,
                                             raw=True)


def main() -> int:
    if sys.argv[1:2] == ["sink"]:
        return run_node(Sink, args=[])
    role, out, bare = sys.argv[1], Path(sys.argv[2]), "--bare" in sys.argv[3:]
    return run_node(lambda: FloorRelay(role, out, bare), args=[])


if __name__ == "__main__":
    sys.exit(main())
