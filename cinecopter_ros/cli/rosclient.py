"""A short-lived rclpy node for the ground-station commands; exit code 5 when the graph cannot be reached."""
from __future__ import annotations

import contextlib
import time

import rclpy
from rclpy.node import Node

from cinecopter_ros.ros.transport import use_graph_transport


class Unreachable(RuntimeError):
    """The service, action or topic the command needs is not on the graph."""


def open_client_node(name: str) -> Node:
    """A command's node, on the graph's own transport and discovery settings (ros/transport.py): with rmw's
    defaults a command started beside a starting graph met its last node's endpoints 4.0-4.2 s after the start
    in most runs, against 1.1-1.5 s (docs/benchmarks.md). Close it with :func:`close_client_node`."""
    use_graph_transport()
    rclpy.init(args=[])
    return Node(name, start_parameter_services=False)


def close_client_node(node: Node) -> None:
    node.destroy_node()
    rclpy.try_shutdown()


@contextlib.contextmanager
def client_node(name: str = "cinecopter_cli"):
    node = open_client_node(name)
    try:
        yield node
    finally:
        close_client_node(node)


def call_service(node: Node, srv_type, name: str, request, timeout: float = 10.0):
    """Call a service and wait for the answer; Unreachable when no server answers within ``timeout``."""
    client = node.create_client(srv_type, name)
    if not client.wait_for_service(timeout_sec=timeout):
        raise Unreachable(f"service {name} is not available (is the flight-plan server running? `cinecopter graph up`)")
    future = client.call_async(request)
    deadline = time.monotonic() + timeout
    while not future.done():
        rclpy.spin_once(node, timeout_sec=0.1)
        if time.monotonic() > deadline:
            raise Unreachable(f"service {name} did not answer within {timeout:.0f} s")
    return future.result()


