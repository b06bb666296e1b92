"""Several nodes composed into one process, on one executor: the ROS 2 component idea, for rclpy.

    python -m cinecopter_ros.nodes.container --node NAME MODULE PARAMS_FILE [ROS ARGS...] --node ...

Each ``--node`` segment is what `graph up` would give that node's own process: its name, the module whose ``NODE``
class it is, its parameter file and its ``-p``/``-r`` arguments. They become the node's own arguments
(``use_global_arguments=False``), so two nodes never see each other's parameters. The messages between them are
handed over as objects, without DDS (ros/intra_process.py), and fewer interpreters start: what composition buys
on the 100 Hz chain.
"""
from __future__ import annotations

import importlib
import sys
from functools import partial

from cinecopter_ros.nodes.segments import parse_segments
from cinecopter_ros.ros.intra_process import IntraProcessBus, composed_class
from cinecopter_ros.ros.runner import run_nodes

def node_factory(name: str, module: str, params: str, ros_args: list[str], bus: IntraProcessBus):
    """The factory of one composed node: its module's ``NODE`` class with its own arguments, on ``bus``."""
    cls = getattr(importlib.import_module(module), "NODE", None)
    if cls is None:
        raise ValueError(f"{module} has no NODE class to compose")
    cli_args = ["--ros-args", "-r", f"__node:={name}", "--params-file", params, *ros_args]
    return partial(composed_class(cls, bus), cli_args=cli_args, use_global_arguments=False)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    bus = IntraProcessBus()
    try:
        factories = [node_factory(*segment, bus) for segment in parse_segments(argv)]
    except (ValueError, ImportError) as exc:
        print(f"fatal: {exc}", file=sys.stderr)
        return 2
    return run_nodes(factories, args=[], started=lambda nodes, executor: bus.seal(executor))


if __name__ == "__main__":
    sys.exit(main())
