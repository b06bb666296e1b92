"""rclpy QoSProfile <-> rosbag2 profile dicts (``qos.py``); the only QoS code that imports rclpy."""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)

from . import qos as qosmod

# The recorder's own history depth: it does not affect matching, and a deep reader history absorbs
# bursts while the Python side is busy (compressing a chunk, polling the graph).
RECORDER_DEPTH = 1000


def _ns(value: dict) -> int:
    return int(value["sec"]) * 1_000_000_000 + int(value["nsec"])


def profile_from_rclpy(q: QoSProfile) -> dict:
    """An rclpy profile (e.g. a publisher's, from the graph) -> rosbag2 dict."""
    return qosmod.profile(
        history=HistoryPolicy(q.history).name.lower(), depth=int(q.depth),
        reliability=ReliabilityPolicy(q.reliability).name.lower(),
        durability=DurabilityPolicy(q.durability).name.lower(),
        deadline=qosmod.duration(q.deadline.nanoseconds), lifespan=qosmod.duration(q.lifespan.nanoseconds),
        liveliness=LivelinessPolicy(q.liveliness).name.lower(),
        liveliness_lease_duration=qosmod.duration(q.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions))


def _duration(value: dict) -> Duration:
    if value == qosmod.INFINITE:
        return Duration.Infinite() if hasattr(Duration, "Infinite") else Duration(nanoseconds=2**63 - 1)
    return Duration(nanoseconds=_ns(value))


def rclpy_from_profile(p: dict) -> QoSProfile:
    """A rosbag2 dict -> rclpy profile (what the player offers)."""
    history = HistoryPolicy[p["history"].upper()]
    if history not in (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL):
        history = HistoryPolicy.KEEP_LAST
    q = QoSProfile(history=history, depth=max(1, int(p["depth"])),
                   reliability=ReliabilityPolicy[p["reliability"].upper()],
                   durability=DurabilityPolicy[p["durability"].upper()],
                   liveliness=LivelinessPolicy[p["liveliness"].upper()],
                   avoid_ros_namespace_conventions=bool(p["avoid_ros_namespace_conventions"]))
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        if p[key] != qosmod.INFINITE and _ns(p[key]) > 0:
            setattr(q, key, _duration(p[key]))
    return q


def subscription_qos(offers: list[dict], depth: int = RECORDER_DEPTH) -> QoSProfile:
    """What the recorder requests so it matches every publisher (transient-local when all are)."""
    reliability, durability = qosmod.request_for_offers(offers)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy[reliability.upper()],
                      durability=DurabilityPolicy[durability.upper()])
