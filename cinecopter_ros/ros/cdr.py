"""Raw subscriptions for the 100 Hz streams, decoded by rosbags' CDR deserializer.

Why: an rclpy subscription that hands its callback a message object costs about twice the CPU of a raw one, and
rosbags decodes a FlatSetpoint in a fraction of either (docs/benchmarks.md); the lockstep graph takes about fifteen
such messages per 10 ms step. The decoded objects carry the same field names as rclpy's classes (``msg.header.stamp
.sec``, ``msg.position.x``), so callbacks read them unchanged; they are plain data, not rclpy messages.
"""
from __future__ import annotations

import threading
from typing import Callable

from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from cinecopter_ros.bag.schema import full_definition
from cinecopter_ros.ros.stamps import to_time_msg

_STORE = None
_LOCK = threading.Lock()


def type_name(msg_type) -> str:
    """``pkg/msg/Type`` of an rclpy message class."""
    pkg, kind = msg_type.__module__.split(".")[:2]
    return f"{pkg}/{kind}/{msg_type.__name__}"


def decoder(msg_type) -> Callable[[bytes], object]:
    """bytes (CDR, as a raw subscription delivers them) -> the decoded message."""
    global _STORE
    name = type_name(msg_type)
    with _LOCK:
        if _STORE is None:
            _STORE = get_typestore(Stores.ROS2_JAZZY)
        if name not in _STORE.fielddefs:  # our own interfaces: from the installed .msg files
            _STORE.register(get_types_from_msg(full_definition(name), name))
    store = _STORE
    return lambda data: store.deserialize_cdr(data, name)


def subscribe_decoded(node, msg_type, topic: str, callback, qos, **kwargs):
    """``node.create_subscription`` whose callback gets the rosbags-decoded message (see the module docstring)."""
    decode = decoder(msg_type)
    make = lambda: node.create_subscription(  # noqa: E731
        msg_type, topic, lambda data: callback(decode(data)), qos, raw=True, **kwargs)
    bus = getattr(node, "intra_process", None)  # composed (ros/intra_process.py): message objects, same fields
    return make() if bus is None else bus.subscribe(node, node.resolve_topic_name(topic), callback, qos, make)


class _ClockMessage:
    __slots__ = ("clock",)

    def __init__(self, clock):
        self.clock = clock


def take_over_sim_clock(node) -> Callable[[object], None] | None:
    """When the node runs on sim time, drop rclpy's own /clock subscription and return ``feed(stamp)``, which sets
    the node's clock from a /clock message the node takes anyway (decoded or raw); None on wall time.

    Why: the node then takes each /clock message once instead of twice (rclpy's TimeSource subscribes for itself,
    with message objects); at 100 Hz of sim time in lockstep that is a measurable share of a step. Uses rclpy's
    TimeSource internals (``_time_source``, ``_clock_sub``); if they are not there, rclpy's subscription stays and
    ``feed`` only repeats what it does.
    """
    source = getattr(node, "_time_source", None)
    if source is None or not source.ros_time_is_active:
        return None
    sub = getattr(source, "_clock_sub", None)
    if sub is not None:
        node.destroy_subscription(sub)
        source._clock_sub = None
    return lambda stamp: source.clock_callback(_ClockMessage(to_time_msg(stamp)))
