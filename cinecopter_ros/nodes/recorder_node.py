"""Recorder node: records the ROS graph's topics into a rosbag2-compatible MCAP file (thin rclpy adapter
around ``cinecopter_ros.bag.recorder``).

It polls the graph for topics as they appear, subscribes raw (serialized CDR, no deserialization) with
QoS matched to the publishers (transient-local when every publisher is, so latched topics published
before the recorder started are recorded too), stamps ``log_time`` with the node's clock (simulation
time under ``use_sim_time``) and finalizes the file on SIGINT/SIGTERM (or after ``duration`` s).

Parameters (``--ros-args -p name:=value`` or ``--params-file``):
  output (string, required), topics (string[]; empty = all), regex, exclude (strings, full-match),
  include_hidden (bool), compression (zstd|lz4|none), chunk_size (bytes), flush_interval (s, default 1),
  poll_interval (s of wall time, default 0.1), duration (s, 0 = until signalled), executor (events|single),
  depth (the subscriptions' history depth, default 1000: matching ignores it, a deep history absorbs
  bursts while Python is busy), overwrite (bool),
  foxglove_port (-1: off; otherwise the live graph is served to Foxglove on that port from the messages recorded,
  ``viz/foxglove_server.py``), foxglove_host (default 127.0.0.1), foxglove_queue_size, foxglove_backlog_size.
Why the recorder serves the live view when it runs: it already holds a subscription on every topic, so a client
costs the graph no second subscriber per topic (each publisher sends every message once more to a separate bridge:
the largest part of what a client cost the lockstep graph, docs/benchmarks.md).
Exit codes: 0 ok, 1 write failure (disk full...), 2 bad parameters or the Foxglove port cannot be listened on.
"""

from __future__ import annotations

import sys
import threading
import time

from rclpy.clock import Clock as RclpyClock
from rclpy.clock import ClockType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from rclpy.parameter import Parameter

from cinecopter_ros.bag.errors import BagError
from cinecopter_ros.bag.recorder import Recorder, TopicSelector
from cinecopter_ros.bag.ros_qos import RECORDER_DEPTH, profile_from_rclpy, subscription_qos
from cinecopter_ros.bag.ros_types import message_class
from cinecopter_ros.bag.schema import UnknownMessageTypeError
from cinecopter_ros.bag.writer import BagWriter
from cinecopter_ros.ros.cdr import decoder, take_over_sim_clock
from cinecopter_ros.ros.live_view import is_latched, serve_live
from cinecopter_ros.ros.runner import (make_executor, scheduling_error, settle_garbage_collector,
                                       signal_stopped_context)
from cinecopter_ros.viz.foxglove_server import DEFAULT_HOST, PortInUseError

NODE_NAME = "bag_recorder"

_PARAMS = {
    "output": (Parameter.Type.STRING, ""),
    "topics": (Parameter.Type.STRING_ARRAY, []),
    "regex": (Parameter.Type.STRING, ""),
    "exclude": (Parameter.Type.STRING, ""),
    "include_hidden": (Parameter.Type.BOOL, False),
    "compression": (Parameter.Type.STRING, "zstd"),
    "chunk_size": (Parameter.Type.INTEGER, 1 << 20),
    "flush_interval": (Parameter.Type.DOUBLE, 1.0),
    "poll_interval": (Parameter.Type.DOUBLE, 0.1),
    "duration": (Parameter.Type.DOUBLE, 0.0),
    "executor": (Parameter.Type.STRING, "events"),
    "depth": (Parameter.Type.INTEGER, RECORDER_DEPTH),
    "overwrite": (Parameter.Type.BOOL, False),
    "foxglove_port": (Parameter.Type.INTEGER, -1),
    "foxglove_host": (Parameter.Type.STRING, DEFAULT_HOST),
    "foxglove_queue_size": (Parameter.Type.INTEGER, 2000),
    "foxglove_backlog_size": (Parameter.Type.INTEGER, 1024),
}
#: s of wall time between the live view's clock broadcasts and between its drop reports
LIVE_TIME_PERIOD, LIVE_STATS_PERIOD = 0.1, 5.0


class RecorderNode(Node):
    def __init__(self, parameter_overrides: list[Parameter] | None = None, context=None,
                 stop: threading.Event | None = None):
        super().__init__(NODE_NAME, context=context, parameter_overrides=parameter_overrides or [])
        p = {}
        for name, (ptype, default) in _PARAMS.items():
            self.declare_parameter(name, ptype)
            try:
                value = self.get_parameter(name).value
            except ParameterUninitializedException:
                value = default
            p[name] = default if value is None else value
        if not p["output"]:
            raise ValueError("output: required (path of the .mcap file to write)")
        if p["poll_interval"] <= 0:
            raise ValueError(f"poll_interval: {p['poll_interval']!r}: must be > 0 s")
        if p["depth"] < 1:
            raise ValueError(f"depth: {p['depth']!r}: must be >= 1")
        if p["executor"] not in ("events", "single"):
            raise ValueError(f"executor: {p['executor']!r}: expected events or single")
        self.params = p
        # the server before the file: a port taken leaves no empty bag behind
        self.live = None
        if int(p["foxglove_port"]) >= 0:
            from cinecopter_ros.viz.foxglove_server import FoxgloveLive
            self.live = FoxgloveLive(str(p["foxglove_host"]), int(p["foxglove_port"]), name="cinecopter",
                                     queue_size=int(p["foxglove_queue_size"]),
                                     message_backlog_size=int(p["foxglove_backlog_size"]))
        selector = TopicSelector(p["topics"], p["regex"] or None, p["exclude"] or None, p["include_hidden"])
        try:
            writer = BagWriter(p["output"], compression=p["compression"], chunk_size=int(p["chunk_size"]),
                               flush_interval=float(p["flush_interval"]), overwrite=bool(p["overwrite"]))
        except BaseException:
            if self.live is not None:
                self.live.close()
            raise
        self.recorder = Recorder(writer, selector, warn=lambda m: self.get_logger().warning(m),
                                 info=lambda m: self.get_logger().info(m))
        self.stop = stop or threading.Event()
        self._subs: dict[str, object] = {}        # topic -> subscription
        self._seen: dict[str, str] = {}           # topic -> type handled (recorded or skipped)
        self._clock = self.get_clock()
        self._started = time.monotonic()
        # Discovery and the scheduled flush are wall-time duties: on simulation time with the clock standing still
        # (no simulator yet, or a dead one) node-clock timers never fire, so new topics went unrecorded and what
        # was recorded stayed unflushed, lost to a SIGKILL.
        steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(p["poll_interval"]), self._poll_graph, clock=steady)
        self.create_timer(0.25, self._tick, clock=steady)
        if self.live is not None:
            serve_live(self, self.live, LIVE_TIME_PERIOD, LIVE_STATS_PERIOD)
        self._poll_graph()
        self.get_logger().info(f"recording to {p['output']}")

    # graph discovery -------------------------------------------------------------------------------
    def _poll_graph(self) -> None:
        if self.recorder.failed:
            self.stop.set()
            return
        for topic, types in self.get_topic_names_and_types():
            if not self.recorder.wants(topic):
                continue
            recorded = self._seen.get(topic)
            if recorded is not None:
                if topic in self._subs:
                    for other in types:
                        if other != recorded:
                            self.recorder.offer(topic, other)  # warns once: type changed, refused
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # only subscribers so far: wait for a publisher to know its QoS
            msgtype = infos[0].topic_type
            offers = [profile_from_rclpy(i.qos_profile) for i in infos if i.topic_type == msgtype]
            self._seen[topic] = msgtype
            try:
                cls = message_class(msgtype)
            except UnknownMessageTypeError as exc:
                self.recorder.skip(topic, msgtype, f"topic {topic}: not recorded: {exc}")
                continue
            channel = self.recorder.offer(topic, msgtype, offers, str(infos[0].topic_type_hash))
            if channel is None:
                continue
            qos = subscription_qos(offers, int(self.params["depth"]))
            feed = None
            if topic == "/clock" and msgtype == "rosgraph_msgs/msg/Clock":
                # recorded anyway: let it set the graph clock too, instead of rclpy's second /clock subscription
                feed = take_over_sim_clock(self)
            self._subs[topic] = self.create_subscription(cls, topic, self._callback(channel, topic, feed,
                                                                                    self._live_forwarder(topic, msgtype, qos)),
                                                         qos, raw=True)
            self.get_logger().info(
                f"recording {topic} [{msgtype}] ({offers[0]['reliability']}, {offers[0]['durability']})")

    def _live_forwarder(self, topic: str, msgtype: str, qos):
        """The live view's callback for this topic's raw messages, or None without a live view."""
        if self.live is None:
            return None
        try:
            self.live.advertise(topic, msgtype)
        except UnknownMessageTypeError as exc:
            self.get_logger().warning(f"{topic}: recorded, not served live: {exc}")
            return None
        return self.live.forwarder(topic, latched=is_latched(qos))

    def _callback(self, channel: int, topic: str, feed_clock=None, forward=None):
        record = self.recorder.record
        clock = self._clock
        stop = self.stop
        decode = decoder(Clock) if feed_clock is not None else None

        def on_message(data: bytes) -> None:
            if feed_clock is not None:
                try:
                    feed_clock(decode(data).clock)
                except Exception:  # noqa: BLE001 - a malformed /clock is still recorded as it came
                    pass
            t = clock.now().nanoseconds
            if not record(channel, topic, data, t, t):
                stop.set()
            if forward is not None:
                forward(data, t)
        return on_message

    def _tick(self) -> None:
        self.recorder.tick()
        if self.recorder.failed:
            self.stop.set()
        duration = float(self.params["duration"])
        if duration > 0 and time.monotonic() - self._started >= duration:
            self.stop.set()

    def finish(self) -> int:
        self.recorder.close()
        stats = self.recorder.stats
        log = self.get_logger()
        if self.live is not None:
            log.info(f"Foxglove server stopped: {self.live.close()}")
        if self.recorder.failed:
            log.error(str(self.recorder.failed))
            return 1
        log.info(f"wrote {stats.messages} messages on {len(stats.topics)} topics to {self.params['output']}")
        for topic, n in stats.refused.items():
            log.warning(f"{topic}: {n} messages of a changed type refused")
        return 0


def run(params: dict | None = None, args: list[str] | None = None) -> int:
    """Record until SIGINT/SIGTERM or ``duration``; ``params`` override ROS parameters."""
    overrides = [Parameter(k, value=v) for k, v in (params or {}).items()]
    error = scheduling_error()  # before rclpy starts its threads: they inherit the policy
    if error:
        print(f"bag record: {error}", file=sys.stderr)
        return 2
    # Our handlers, from before the node exists until the file is closed: a signal at any point
    # ends the recording through finish(), never by the default action halfway through a write.
    with signal_stopped_context(args) as (context, stop, own):
        try:
            node = RecorderNode(overrides, context=context, stop=stop)
        except (ValueError, BagError, PortInUseError) as exc:
            print(f"bag record: {exc}", file=sys.stderr)
            return 1 if isinstance(exc, BagError) else 2
        own(node)
        settle_garbage_collector()
        executor = make_executor(node.params["executor"], context)
        executor.add_node(node)
        try:
            while not stop.is_set() and context.ok():
                executor.spin_once(timeout_sec=0.1)
        finally:
            executor.remove_node(node)
            executor.shutdown()
        return node.finish()


def main(argv: list[str] | None = None) -> None:
    sys.exit(run(args=sys.argv if argv is None else argv))


if __name__ == "__main__":
    main()
