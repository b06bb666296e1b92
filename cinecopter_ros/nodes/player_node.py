"""Player node: replays an MCAP bag (ours, or any rosbag2 MCAP whose types are installed) on the ROS graph
(thin rclpy adapter around ``cinecopter_ros.bag.player``).

One publisher per topic, with the QoS the bag's ``offered_qos_profiles`` call for; the serialized bytes
are published as recorded (no deserialization). Topics whose types are not installed are skipped with a
warning naming them. Optionally publishes ``/clock`` (``rosgraph_msgs/Clock``) with the bag time; the
bag's own ``/clock`` is then not replayed, so the graph has one time source.

Parameters: bag (string, required), rate (default 1.0), start_offset (s), loop (bool), topics (string[]),
clock (Hz, 0 = off), delay (s before the first message), wait_for_subscribers (s: wait up to this long
until every publisher has a subscriber; 0 = don't wait), wait_for_all_acked (s: after the last message, wait up
to this long until every reliable subscriber has acknowledged all of it; 0 = don't wait; default 10).
Exit codes: 0 ok, 1 invalid bag (or nothing playable), 2 bad parameters.
"""

from __future__ import annotations

import sys
import threading
import time

from rclpy.duration import Duration
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile

from cinecopter_ros.bag.errors import BagError
from cinecopter_ros.bag.player import PlaybackBag, PlayOptions, play
from cinecopter_ros.bag.ros_qos import rclpy_from_profile
from cinecopter_ros.bag.ros_types import message_class
from cinecopter_ros.bag.schema import UnknownMessageTypeError
from cinecopter_ros.ros.runner import scheduling_error, signal_stopped_context

NODE_NAME = "bag_player"
CLOCK_TOPIC = "/clock"

_PARAMS = {
    "bag": (Parameter.Type.STRING, ""),
    "rate": (Parameter.Type.DOUBLE, 1.0),
    "start_offset": (Parameter.Type.DOUBLE, 0.0),
    "loop": (Parameter.Type.BOOL, False),
    "topics": (Parameter.Type.STRING_ARRAY, []),
    "clock": (Parameter.Type.DOUBLE, 0.0),
    "delay": (Parameter.Type.DOUBLE, 0.0),
    "wait_for_subscribers": (Parameter.Type.DOUBLE, 0.0),
    "wait_for_all_acked": (Parameter.Type.DOUBLE, 10.0),
}


class PlayerNode(Node):
    def __init__(self, parameter_overrides: list[Parameter] | None = None, context=None):
        super().__init__(NODE_NAME, context=context, parameter_overrides=parameter_overrides or [])
        p = {}
        for name, (ptype, default) in _PARAMS.items():
            self.declare_parameter(name, ptype)
            try:
                value = self.get_parameter(name).value
            except ParameterUninitializedException:
                value = default
            p[name] = default if value is None else value
        if not p["bag"]:
            raise ValueError("bag: required (path of the .mcap file to play)")
        self.options = PlayOptions(rate=float(p["rate"]), start_offset=float(p["start_offset"]),
                                   loop=bool(p["loop"]), topics=list(p["topics"]) or None,
                                   clock_hz=float(p["clock"]), delay=float(p["delay"]))
        self.options.validate()
        self.wait_for_subscribers = float(p["wait_for_subscribers"])
        self.wait_for_all_acked = float(p["wait_for_all_acked"])
        if not self.wait_for_all_acked >= 0.0:
            raise ValueError(f"wait_for_all_acked: {self.wait_for_all_acked!r} s (expected >= 0)")
        self.bag = PlaybackBag(p["bag"], self.options.topics)
        log = self.get_logger()
        self.publishers_by_topic = {}
        for topic in self.bag.topics.values():
            if self.options.clock_hz > 0 and topic.name == CLOCK_TOPIC:
                log.info("the bag's /clock is not replayed: /clock comes from the player's bag time")
                continue
            try:
                cls = message_class(topic.type)
            except UnknownMessageTypeError as exc:
                log.warning(f"{topic.name}: skipped: {exc}")
                continue
            self.publishers_by_topic[topic.name] = self.create_publisher(
                cls, topic.name, rclpy_from_profile(topic.qos))
        if not self.publishers_by_topic:
            raise BagError(f"{p['bag']}: no topic of the bag can be played here "
                           f"(none selected, or their types are not installed)")
        self.clock_pub = None
        if self.options.clock_hz > 0:
            from rosgraph_msgs.msg import Clock
            self._clock_msg = Clock()
            self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=10))

    def publish(self, topic: str, data: bytes) -> None:
        self.publishers_by_topic[topic].publish(data)

    def publish_clock(self, t_ns: int) -> None:
        msg = self._clock_msg
        msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
        self.clock_pub.publish(msg)

    def wait_for_matches(self, stop: threading.Event) -> bool:
        """Wait until every publisher has at least one subscriber (or the timeout)."""
        end = time.monotonic() + self.wait_for_subscribers
        while time.monotonic() < end and not stop.is_set():
            if all(p.get_subscription_count() > 0 for p in self.publishers_by_topic.values()):
                return True
            stop.wait(0.05)
        return False

    def wait_until_acknowledged(self, stop: threading.Event) -> list[str]:
        """Wait up to ``wait_for_all_acked`` s until every reliable subscriber has acknowledged every message
        (what rosbag2's --wait-for-all-acked does): a reader that lags behind the replay would otherwise lose the
        samples still in this process's writer history when it exits. -> the topics still unacknowledged (none
        when told not to wait: 0 s is a choice, not a timeout to warn about)."""
        if self.wait_for_all_acked <= 0.0:
            return []
        end = time.monotonic() + self.wait_for_all_acked
        publishers = dict(self.publishers_by_topic)
        if self.clock_pub is not None:
            publishers[CLOCK_TOPIC] = self.clock_pub
        pending = list(publishers)
        while pending and not stop.is_set():
            left = end - time.monotonic()
            pending = [t for t in pending if not publishers[t].wait_for_all_acked(Duration(seconds=0))]
            if not pending or left <= 0:
                break
            stop.wait(min(0.05, left))
        return pending


def run(params: dict | None = None, args: list[str] | None = None) -> int:
    """Play the bag once (or in a loop until SIGINT/SIGTERM); ``params`` override ROS parameters."""
    overrides = [Parameter(k, value=v) for k, v in (params or {}).items()]
    error = scheduling_error()  # before rclpy starts its threads: they inherit the policy
    if error:
        print(f"bag play: {error}", file=sys.stderr)
        return 2
    with signal_stopped_context(args) as (context, stop, own):
        try:
            node = PlayerNode(overrides, context=context)
        except BagError as exc:
            print(f"bag play: {exc}", file=sys.stderr)
            return 1
        except ValueError as exc:
            print(f"bag play: {exc}", file=sys.stderr)
            return 2
        own(node)
        log = node.get_logger()
        if node.wait_for_subscribers > 0 and not node.wait_for_matches(stop):
            log.warning("not every topic has a subscriber yet; playing anyway")
        try:
            report = play(node.bag, node.options, node.publish,
                          node.publish_clock if node.clock_pub else None, stop=stop,
                          topics=list(node.publishers_by_topic))
        except BagError as exc:
            print(f"bag play: {exc}", file=sys.stderr)
            return 1
        total = sum(report.published.values())
        log.info(f"published {total} messages on {len(report.published)} topics in {report.passes} pass(es)"
                 f"{' (stopped)' if report.stopped else ''}; max lateness {report.max_lateness_s * 1e3:.2f} ms")
        pending = node.wait_until_acknowledged(stop)
        if pending:
            log.warning(f"not every subscriber acknowledged the replay within wait_for_all_acked = "
                        f"{node.wait_for_all_acked:g} s; it may miss the last messages of: {', '.join(pending)}")
        return 0


def main(argv: list[str] | None = None) -> None:
    sys.exit(run(args=sys.argv if argv is None else argv))


if __name__ == "__main__":
    main()
