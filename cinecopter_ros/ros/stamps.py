"""builtin_interfaces/Time <-> seconds, for every node (rclpy messages and rosbags-decoded ones alike)."""
from __future__ import annotations

from builtin_interfaces.msg import Time


def stamp_seconds(stamp) -> float:
    """Seconds of a Time (any object with ``sec`` and ``nanosec``)."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_nanoseconds(stamp) -> int:
    """Integer nanoseconds of a Time (exact: bag log times and stamps compare equal on the 10 ms grid)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def time_msg(seconds: float) -> Time:
    """The Time of ``seconds``, rounded to the nanosecond (carries into ``sec`` when the fraction rounds up)."""
    sec, nanosec = divmod(int(round(seconds * 1e9)), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def to_time_msg(stamp) -> Time:
    """A decoded ``builtin_interfaces/Time`` as the rclpy message a publisher needs (an rclpy one is kept)."""
    if isinstance(stamp, Time):
        return stamp
    return Time(sec=int(stamp.sec), nanosec=int(stamp.nanosec))
