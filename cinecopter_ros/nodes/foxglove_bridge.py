"""Foxglove bridge node: the live graph over Foxglove's WebSocket protocol (thin rclpy adapter around
``cinecopter_ros.viz.foxglove_server``).

It polls the graph for topics and advertises each with its full ROS 2 definition (the custom cinecopter_msgs types
too); it holds a raw (serialized CDR) subscription on a topic only while a client is subscribed to it, with QoS
matched to the publishers (transient-local when every publisher is, so a client joining late gets the latched plan,
markers and path), and stamps each frame with the node's clock (simulation time under ``use_sim_time``).

Parameters (``--ros-args -p name:=value`` or ``--params-file``, defaults in config/foxglove_bridge.yaml):
  host (default 127.0.0.1: this machine only), port (default 8765), queue_size (frames between the DDS callbacks and
  the server), message_backlog_size (frames buffered per client), poll_interval (s), time_period (s between clock
  broadcasts), stats_period (s between drop reports in the log), include_hidden (bool).
Exit codes: 0 ok, 2 the port cannot be listened on or bad parameters.
"""
from __future__ import annotations

import logging
import os
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from cinecopter_ros.bag.recorder import is_hidden
from cinecopter_ros.bag.ros_qos import profile_from_rclpy, subscription_qos
from cinecopter_ros.bag.ros_types import message_class
from cinecopter_ros.bag.schema import UnknownMessageTypeError
from cinecopter_ros.ros.cdr import decoder, take_over_sim_clock
from cinecopter_ros.ros.live_view import is_latched, serve_live
from cinecopter_ros.ros.runner import run_node
from cinecopter_ros.ros.scheduling import SCHEDULING_ENV
from cinecopter_ros.viz.foxglove_server import DEFAULT_HOST, DEFAULT_PORT, FoxgloveLive, PortInUseError

NODE_NAME = "foxglove_bridge"
# The subscriptions' history: a few periods of a 100 Hz stream; the frame queue behind it is the real buffer.
SUBSCRIPTION_DEPTH = 10
#: The bridge's CPU scheduling policy (ros/scheduling.py), whatever the graph's.
VIEWER_SCHEDULING = "idle"

_PARAMS = {
    "host": DEFAULT_HOST, "port": DEFAULT_PORT, "queue_size": 2000, "message_backlog_size": 1024,
    "poll_interval": 0.5, "time_period": 0.1, "stats_period": 5.0, "include_hidden": False,
}


class FoxgloveBridge(Node):
    def __init__(self):
        super().__init__(NODE_NAME)
        p = {name: self.declare_parameter(name, default).value for name, default in _PARAMS.items()}
        for name in ("poll_interval", "time_period", "stats_period"):
            if not p[name] > 0:
                raise ValueError(f"{name}: {p[name]!r}: must be > 0 s")
        self.params = p
        self.live = FoxgloveLive(str(p["host"]), int(p["port"]), name="cinecopter",
                                 queue_size=int(p["queue_size"]), message_backlog_size=int(p["message_backlog_size"]))
        self._subs: dict[str, object] = {}
        self._skipped: set[tuple[str, str]] = set()
        self._clock = self.get_clock()
        self._clock_forward = None  # set while a client wants /clock
        self._feed_clock = take_over_sim_clock(self)
        if self._feed_clock is not None:
            self._subscribe_sim_clock()
        wall = Clock(clock_type=ClockType.STEADY_TIME)  # the bridge keeps serving while simulation time stands still
        self.create_timer(float(p["poll_interval"]), self._poll_graph, clock=wall)
        serve_live(self, self.live, float(p["time_period"]), float(p["stats_period"]))
        self._poll_graph()

    def _poll_graph(self) -> None:
        present = {}
        for topic, types in self.get_topic_names_and_types():
            if not types or (is_hidden(topic) and not self.params["include_hidden"]):
                continue
            present[topic] = types[0]
            if len(types) > 1 and (topic, "multi") not in self._skipped:
                self._skipped.add((topic, "multi"))
                self.get_logger().warning(f"{topic}: offered with several types {types}: serving {types[0]}")
            try:
                if self.live.advertise(topic, types[0]):
                    self._drop_subscription(topic)  # a new type: a new subscription when a client wants it
            except UnknownMessageTypeError as exc:
                if (topic, types[0]) not in self._skipped:
                    self._skipped.add((topic, types[0]))
                    self.get_logger().warning(f"{topic}: not served: {exc}")
        for topic in set(self.live.topics()) - set(present):
            self._drop_subscription(topic)
            self.live.unadvertise(topic)
        wanted = self.live.wanted()
        for topic in set(self._subs) - wanted:
            self._drop_subscription(topic)
        for topic in wanted - set(self._subs):
            self._subscribe(topic, present.get(topic))

    def _subscribe_sim_clock(self) -> None:
        """On sim time, one raw /clock subscription sets the node's clock and feeds the clients that want /clock,
        instead of rclpy's own (message objects) plus a second one for the clients."""
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock as ClockMsg

        decode, feed = decoder(ClockMsg), self._feed_clock

        def on_clock(data: bytes) -> None:
            try:
                feed(decode(data).clock)
            except Exception:  # noqa: BLE001 - a malformed /clock is still forwarded as it came
                pass
            forward = self._clock_forward
            if forward is not None:
                forward(data, self._clock.now().nanoseconds)
        # rclpy's TimeSource QoS: best effort matches any publisher
        self.create_subscription(ClockMsg, "/clock", on_clock,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT), raw=True)

    def _subscribe(self, topic: str, msgtype: str | None) -> None:
        if topic == "/clock" and self._feed_clock is not None:
            if msgtype == "rosgraph_msgs/msg/Clock":
                self._clock_forward = self.live.forwarder(topic)
                self._subs[topic] = None  # the permanent subscription forwards it
                self.get_logger().info(f"forwarding {topic} [{msgtype}]")
            return
        infos = [i for i in self.get_publishers_info_by_topic(topic) if i.topic_type == msgtype]
        if msgtype is None or not infos:
            return  # no publisher yet: its QoS decides ours, try again at the next poll
        try:
            cls = message_class(msgtype)
        except UnknownMessageTypeError as exc:
            self.get_logger().warning(f"{topic}: not served: {exc}")
            return
        qos = subscription_qos([profile_from_rclpy(i.qos_profile) for i in infos], SUBSCRIPTION_DEPTH)
        forward = self.live.forwarder(topic, latched=is_latched(qos))
        now = self._clock.now

        def on_message(data: bytes) -> None:
            forward(data, now().nanoseconds)
        self._subs[topic] = self.create_subscription(cls, topic, on_message, qos, raw=True)
        self.get_logger().info(f"forwarding {topic} [{msgtype}]")

    def _drop_subscription(self, topic: str) -> None:
        if topic not in self._subs:
            return
        sub = self._subs.pop(topic)
        if sub is None:
            self._clock_forward = None
        else:
            self.destroy_subscription(sub)
        self.get_logger().info(f"no client on {topic}: unsubscribed")

    def close(self) -> None:
        # Python's logging: rclpy's context may already be shut down (SIGTERM) when the node closes
        logging.getLogger(NODE_NAME).info(f"stopped: {self.live.close()}")


def main(args: list[str] | None = None) -> int:
    failure: list[BaseException] = []

    def factory() -> FoxgloveBridge:
        try:
            return FoxgloveBridge()
        except (PortInUseError, ValueError) as exc:
            failure.append(exc)
            raise

    # the SDK logs through Python's logging: its warnings (a client's malformed request, a slow client's dropped
    # frames) land in this node's log next to rclpy's
    logging.basicConfig(level=logging.INFO, format="[%(levelname)s] [%(name)s]: %(message)s")
    import foxglove
    foxglove.set_log_level("INFO")
    # a viewer runs on the CPU time the flight leaves (ros/scheduling.py): the graph in lockstep keeps both cores of
    # a small machine busy, and every second the bridge took was a second the flight waited for
    os.environ[SCHEDULING_ENV] = VIEWER_SCHEDULING
    code = run_node(factory, args)
    if failure:
        print(f"foxglove_bridge: {failure[0]}", file=sys.stderr)
        return 2
    return code


if __name__ == "__main__":
    sys.exit(main())
