"""Start a node as its own process: rclpy init, spin, clean shutdown on SIGINT and SIGTERM (graph down)."""
from __future__ import annotations

import signal
import sys
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node


def run_node(factory: Callable[[], Node], args: list[str] | None = None, threads: int = 2) -> int:
    """Create the node with ``factory`` and spin it until SIGINT/SIGTERM; return the exit code."""
    rclpy.init(args=sys.argv if args is None else args)
    # SIGTERM is what `cinecopter graph down` sends: treat it like Ctrl-C so that nodes close files cleanly.
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    node = None
    code = 0
    try:
        node = factory()
        executor = MultiThreadedExecutor(num_threads=threads)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # a node that cannot start says why, and exits non-zero
        print(f"fatal: {type(exc).__name__}: {exc}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
