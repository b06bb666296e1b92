"""The command line of a process that holds several nodes (nodes/container.py, nodes/forkserver.py):

    --node NAME MODULE PARAMS_FILE [ROS ARGS...] --node ...

and the command line each node would have in an interpreter of its own. No rclpy here: the launchers import it.
"""
from __future__ import annotations

FLAG = "--node"


def parse_segments(argv: list[str]) -> list[tuple[str, str, str, list[str]]]:
    """``[--node NAME MODULE PARAMS ARGS...]...`` -> [(name, module, params file, ros args)]; ValueError if bad."""
    if not argv or argv[0] != FLAG:
        raise ValueError(f"expected {FLAG} NAME MODULE PARAMS_FILE [ROS ARGS...], got {argv[:1]}")
    segments, current = [], None
    for arg in argv:
        if arg == FLAG:
            current = []
            segments.append(current)
        else:
            current.append(arg)
    out = []
    for seg in segments:
        if len(seg) < 3:
            raise ValueError(f"{FLAG} needs NAME MODULE PARAMS_FILE, got {seg}")
        out.append((seg[0], seg[1], seg[2], seg[3:]))
    names = [s[0] for s in out]
    if len(set(names)) != len(names):
        raise ValueError(f"a node name appears twice: {names}")
    return out


def segment_argv(name: str, module: str, params: str, ros_args: list[str]) -> list[str]:
    """One ``--node`` segment: what :func:`parse_segments` reads back as (name, module, params, ros_args)."""
    return [FLAG, name, module, params, *ros_args]


def node_argv(name: str, params: str, ros_args: list[str]) -> list[str]:
    """The arguments after ``python -m MODULE`` that start node ``name`` in its own interpreter."""
    return ["--ros-args", "-r", f"__node:={name}", "--params-file", params, *ros_args]
