"""Target node: plays scripted subject paths (contract §2.2) on /targets/NAME/pose at 30 Hz of simulation time.

Each ``targets`` entry is ``NAME=PATH.yaml`` (``{frame: map, points: [{t, position}, ...]}``, read once by
:mod:`cinecopter_ros.sim.subject_path`). The path's time starts at the mission's first reference (the first
/mission/flat_setpoint); before it the subject stands at the path's start. Each pose is stamped with the simulation
time of the /clock message it is computed for, so its stamp is the instant the position is true at.
"""
from __future__ import annotations

import sys

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from cinecopter_msgs.msg import FlatSetpoint
from cinecopter_ros.ros.cdr import subscribe_decoded, take_over_sim_clock
from cinecopter_ros.ros.qos import STREAM
from cinecopter_ros.ros.runner import run_node
from cinecopter_ros.ros.stamps import stamp_seconds, to_time_msg
from cinecopter_ros.sim.subject_path import SubjectPathError, parse_targets


class TargetNode(Node):
    def __init__(self, **options):
        super().__init__("target_node", **options)
        entries = [str(e) for e in self.declare_parameter("targets", [""]).value]
        rate = float(self.declare_parameter("rate", 30.0).value)
        if not rate > 0:
            raise ValueError(f"parameter rate: must be > 0 Hz, got {rate}")
        try:
            self.paths = parse_targets(entries)
        except (ValueError, SubjectPathError) as exc:
            raise ValueError(f"targets: {exc}") from exc
        self.period = 1.0 / rate
        self.pubs = {n: self.create_publisher(PoseStamped, f"/targets/{n}/pose", STREAM) for n in self.paths}
        self.mission_start: float | None = None
        self.next_pub = float("-inf")
        self.feed_clock = take_over_sim_clock(self)
        subscribe_decoded(self, Clock, "/clock", self.on_clock, STREAM)
        subscribe_decoded(self, FlatSetpoint, "/mission/flat_setpoint", self.on_setpoint, STREAM)
        self.get_logger().info(f"playing {', '.join(f'{n} ({p.duration:.1f} s)' for n, p in self.paths.items()) or 'nothing'}"
                               f" at {rate:g} Hz of simulation time")

    def on_setpoint(self, msg) -> None:
        if self.mission_start is None:
            self.mission_start = stamp_seconds(msg.header.stamp)
            self.get_logger().info(f"mission's first reference at t = {self.mission_start:.2f} s: paths start")

    def on_clock(self, msg) -> None:
        now = stamp_seconds(msg.clock)
        if self.feed_clock is not None:
            self.feed_clock(msg.clock)
        if now + 1e-9 < self.next_pub and now > self.next_pub - 2 * self.period:
            return
        self.next_pub = now + self.period
        t = 0.0 if self.mission_start is None else max(0.0, now - self.mission_start)
        stamp = to_time_msg(msg.clock)
        for name, path in self.paths.items():
            p = path.position(t)
            pose = PoseStamped()
            pose.header.stamp, pose.header.frame_id = stamp, "map"
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in p)
            pose.pose.orientation.w = 1.0
            self.pubs[name].publish(pose)


#: The class nodes/container.py builds when it composes this node into one process with others.
NODE = TargetNode


def main(args=None) -> int:
    return run_node(TargetNode, args)


if __name__ == "__main__":
    sys.exit(main())
