"""Start a node as its own process: rclpy init, spin, clean shutdown on SIGINT and SIGTERM (graph down)."""
from __future__ import annotations

import contextlib
import faulthandler
import signal
import sys
import threading
import traceback
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions


def run_node(factory: Callable[[], Node], args: list[str] | None = None, threads: int = 1) -> int:
    """Create the node with ``factory`` and spin it until SIGINT/SIGTERM; return the exit code.

    ``threads`` > 1: a MultiThreadedExecutor; 1: a SingleThreadedExecutor, for nodes whose long waits are coroutines
    (the multi-threaded executor hands a pending coroutine to its pool on every wake-up and keeps each hand-out in a
    list it scans, which grows for as long as the coroutine waits)."""
    faulthandler.register(signal.SIGUSR1)  # `kill -USR1 PID` prints every thread's stack: a hung node tells where
    rclpy.init(args=sys.argv if args is None else args)
    # rclpy's own handlers turn SIGINT and SIGTERM (what `cinecopter graph down` sends) into a shutdown that wakes
    # the executor; a Python-level handler would only run once the executor's wait returns, i.e. never.
    node = None
    code = 0
    try:
        node = factory()
        executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # a node that cannot start says why, and exits non-zero
        traceback.print_exc()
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


@contextlib.contextmanager
def signal_stopped_context(args: list[str] | None = None):
    """An rclpy context whose SIGINT/SIGTERM only set an event, for nodes that must finish their own work (close a
    bag, deliver the last samples) instead of being shut down under their feet.

    Yields (context, stop event, own) where ``own(node)`` hands a node over to be destroyed on exit; the previous
    signal handlers are restored and the context shut down whatever happens.
    """
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    context = rclpy.Context()
    owned: list[Node] = []
    try:
        rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
        yield context, stop, owned.append
    finally:
        for node in owned:
            node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
        for s, h in previous.items():
            signal.signal(s, h)
