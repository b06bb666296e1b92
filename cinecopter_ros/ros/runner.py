"""Start a node as its own process: rclpy init, spin, clean shutdown on SIGINT and SIGTERM (graph down)."""
from __future__ import annotations

import contextlib
import os
import faulthandler
import gc
import signal
import sys
import threading
import traceback
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from cinecopter_ros.ros.scheduling import scheduling_error
from cinecopter_ros.ros.transport import use_graph_transport


def settle_garbage_collector() -> None:
    """After start-up: move what exists to the permanent generation and collect young objects 50x less often.

    Why: a node allocates a few hundred short-lived objects per message (none in cycles), so CPython's default
    threshold (700) runs a collection every few messages and rescans start-up objects (gain: docs/benchmarks.md).
    """
    gc.collect()
    gc.freeze()
    gc.set_threshold(35000, 50, 100)


def make_executor(kind: str | None = None, context=None):
    """The executor every node spins: rclpy's EventsExecutor unless ``kind`` (or $CINECOPTER_EXECUTOR) says "single".

    Why events: the SingleThreadedExecutor rebuilds its wait set in Python on every wake-up, which costs more than
    twice the CPU per received message of the EventsExecutor's C++ event queue (docs/benchmarks.md), and the lockstep
    graph moves ~30 messages per 10 ms step. It supports what the nodes use: sim-time timers, services, actions
    (checked by the graph tests). But it polls a pending coroutine in a busy loop (a full core), so no node
    keeps one waiting on it: the mission executor's action runs on its own SingleThreadedExecutor thread. Never the
    MultiThreadedExecutor: it hands a waiting coroutine to its pool on every wake-up and keeps each hand-out in a list
    it scans, which grows for as long as the coroutine waits.
    """
    kind = kind or os.environ.get("CINECOPTER_EXECUTOR", "events")
    if kind == "events":
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == "single":
        return SingleThreadedExecutor(context=context)
    raise ValueError(f"executor must be 'events' or 'single', got {kind!r}")


def run_node(factory: Callable[[], Node], args: list[str] | None = None, executor_kind: str | None = None) -> int:
    """Create the node with ``factory`` and spin it until SIGINT/SIGTERM; return the exit code."""
    return run_nodes([factory], args, executor_kind)


def run_nodes(factories: list[Callable[[], Node]], args: list[str] | None = None,
              executor_kind: str | None = None, started: Callable[[list[Node], object], None] | None = None) -> int:
    """Create the nodes in order and spin them on one executor until SIGINT/SIGTERM; return the exit code.

    One factory is a node's own process; several are a composed process (nodes/container.py). A node that fails
    to start, or a callback that raises, ends the whole process with the traceback and exit code 1: composed nodes
    go down together and loudly, so that whoever watches the process (``fly``, ``graph status``) sees them gone.
    ``started(nodes, executor)`` runs once all are built and added to the executor, before they spin.
    """
    faulthandler.register(signal.SIGUSR1)  # `kill -USR1 PID` prints every thread's stack: a hung node tells where
    error = scheduling_error()
    if error:
        print(f"fatal: {error}", file=sys.stderr)
        return 1
    use_graph_transport()
    rclpy.init(args=sys.argv if args is None else args)
    # rclpy's own handlers turn SIGINT and SIGTERM (what `cinecopter graph down` sends) into a context shutdown;
    # a Python-level handler would only run once the executor's wait returns. The loop re-checks the context
    # because an EventsExecutor's spin does not return on shutdown by itself.
    nodes: list[Node] = []
    code = 0
    executor = None
    try:
        for factory in factories:
            nodes.append(factory())
        settle_garbage_collector()
        executor = make_executor(executor_kind)
        for node in nodes:
            executor.add_node(node)
        if started is not None:
            started(nodes, executor)
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # a node that cannot start says why, and exits non-zero
        if not rclpy.ok():  # stopped under a callback's feet (SIGTERM mid-publish): the end, not a failure
            return code
        traceback.print_exc()
        print(f"fatal: {type(exc).__name__}: {exc}", file=sys.stderr)
        code = 1
    finally:
        for node in reversed(nodes):
            close = getattr(node, "close", None)
            if close is not None:
                close()
            if executor is not None:
                executor.remove_node(node)
        if executor is not None:
            executor.shutdown()
        for node in reversed(nodes):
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
        use_graph_transport()
        rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
        yield context, stop, owned.append
    finally:
        for node in owned:
            node.destroy_node()
        if context.ok():
            rclpy.shutdown(context=context)
        for s, h in previous.items():
            signal.signal(s, h)
