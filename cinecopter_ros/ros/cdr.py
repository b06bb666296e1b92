"""Raw subscriptions for the 100 Hz streams, decoded by rosbags' CDR deserializer.

Why: measured here, an rclpy subscription that hands its callback a message object costs ~150 µs of CPU per
message, a raw one ~65 µs, and rosbags decodes a FlatSetpoint in ~6 µs; the lockstep graph takes about fifteen
such messages per 10 ms step. The decoded objects carry the same field names as rclpy's classes (``msg.header.stamp
.sec``, ``msg.position.x``), so callbacks read them unchanged; they are plain data, not rclpy messages.
"""
from __future__ import annotations

import threading
from typing import Callable

from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from cinecopter_ros.bag.schema import full_definition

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
    return node.create_subscription(msg_type, topic, lambda data: callback(decode(data)), qos, raw=True, **kwargs)


def to_time_msg(stamp):
    """A decoded ``builtin_interfaces/Time`` as the rclpy message a publisher needs."""
    from builtin_interfaces.msg import Time
    return Time(sec=int(stamp.sec), nanosec=int(stamp.nanosec))
