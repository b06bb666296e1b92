"""What a node that serves the live view (``viz/foxglove_server.FoxgloveLive``) wires the same way: the bridge
(``nodes/foxglove_bridge.py``) and the recorder of a flight (``nodes/recorder_node.py``)."""
from __future__ import annotations

from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy


def is_latched(qos) -> bool:
    """A subscription that gets a publisher's last message when it joins (transient-local): its topic's last frame
    is kept for the clients that subscribe later."""
    return qos.durability == DurabilityPolicy.TRANSIENT_LOCAL


def serve_live(node, live, time_period: float, stats_period: float) -> None:
    """Timers on the steady clock (the view keeps being served while simulation time stands still): the node's
    clock broadcast to clients every ``time_period`` s, the frames dropped so far in its log every ``stats_period``
    s; and the address in the log."""
    wall = Clock(clock_type=ClockType.STEADY_TIME)
    clock = node.get_clock()
    node.create_timer(time_period, lambda: live.broadcast_time(clock.now().nanoseconds), clock=wall)

    def report_drops() -> None:
        for line in live.drop_reports():
            node.get_logger().warning(line)
    node.create_timer(stats_period, report_drops, clock=wall)
    node.get_logger().info(f"Foxglove WebSocket server listening on ws://{live.host}:{live.port}")
