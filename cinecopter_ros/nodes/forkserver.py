"""Several nodes started from one interpreter that imported them first: a process per node, forked.

    python -m cinecopter_ros.nodes.forkserver --node NAME MODULE PARAMS_FILE [ROS ARGS...] --node ...

The ``--node`` segments are the container's (nodes/segments.py). Why: seven interpreters importing NumPy, SciPy,
rclpy and CasADi side by side cost a starting graph about 4 s of CPU, 2 s of wall time on two cores, before any node
could be discovered; imported once here and forked, the nodes of `fly` cost 1.1-1.5 s of CPU (docs/benchmarks.md).

Each child is what ``python -m MODULE --ros-args -r __node:=NAME --params-file PARAMS_FILE ...`` would be: its own
session (a terminal's Ctrl-C does not reach it), its log in the run directory (stdout and stderr, appended), stdin
from /dev/null, the run directory as working directory, that ``sys.argv``, the module run as ``__main__``. Nothing
here starts rclpy, DDS or a thread of its own before forking: each child starts its own.

This process stays the children's parent: it reaps each one, appends how it ended to its log, and exits once the
last has. On stdout, one line per node, ``NAME PID``, or ``NAME failed`` when its module cannot be imported (the
caller then starts that node in an interpreter of its own, whose log shows the traceback), then ``ready``.
"""
from __future__ import annotations

import importlib
import os
import runpy
import sys
import traceback
from pathlib import Path

from cinecopter_ros.nodes.segments import FLAG, node_argv, parse_segments

READY = "ready"
FAILED = "failed"
MODULE = "cinecopter_ros.nodes.forkserver"


def own_command(cmdline: list[str], name: str) -> list[str]:
    """Node ``name``'s command line in an interpreter of its own, from the command line of the process it runs in:
    a fork server's (``python -m cinecopter_ros.nodes.forkserver --node ...``) gives ``python -m MODULE`` and the
    node's segment; any other is returned unchanged. What restarts one node of a forked graph
    (scripts/chaos_flights.py)."""
    if cmdline[1:3] == ["-m", MODULE] and FLAG in cmdline:
        for seg_name, module, params, ros_args in parse_segments(cmdline[cmdline.index(FLAG):]):
            if seg_name == name:
                return [cmdline[0], "-m", module, *node_argv(seg_name, params, ros_args)]
    return cmdline


def _child(name: str, module: str, argv: list[str], rundir: Path) -> None:
    """Become the node: never returns."""
    code = 1
    try:
        os.setsid()
        log = os.open(rundir / f"{name}.log", os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(log, 1)
        os.dup2(log, 2)
        os.close(log)
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.close(null)
        os.chdir(rundir)
        sys.argv = [module, *argv]
        # run as __main__ from its source, as `python -m` does; what it imports stays imported (the point)
        sys.modules.pop(module, None)
        try:
            runpy.run_module(module, run_name="__main__", alter_sys=True)
            code = 0
        except SystemExit as exc:  # what the interpreter makes of sys.exit(x): an int, None (0), else printed (1)
            if exc.code is None or isinstance(exc.code, int):
                code = exc.code or 0
            else:
                print(exc.code, file=sys.stderr)
                code = 1
    except BaseException:  # noqa: BLE001 - the node's own traceback belongs in its log, as in its own interpreter
        traceback.print_exc()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:  # noqa: BLE001 - a closed log must not keep the exit code from the parent
                pass
        os._exit(code)


def _ended(status: int) -> str:
    if os.WIFSIGNALED(status):
        return f"killed by signal {os.WTERMSIG(status)}"
    return f"exited with code {os.waitstatus_to_exitcode(status)}"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    try:
        members = parse_segments(argv)
    except ValueError as exc:
        print(f"fatal: {exc}", file=sys.stderr)
        return 2
    rundir = Path(os.environ.get("CINECOPTER_RUN_DIR", os.getcwd()))
    importable = []
    for name, module, params, ros_args in members:
        try:
            importlib.import_module(module)
            importable.append((name, module, params, ros_args))
        except BaseException:  # noqa: BLE001 - reported; the caller starts it alone, which logs the traceback
            print(f"{name} {FAILED}", flush=True)
    children: dict[int, str] = {}
    for name, module, params, ros_args in importable:
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:
            _child(name, module, node_argv(name, params, ros_args), rundir)
        children[pid] = name
        print(f"{name} {pid}", flush=True)
    print(READY, flush=True)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)  # the caller stops reading: a later write must not raise SIGPIPE here
    os.close(null)
    while children:
        try:
            pid, status = os.wait()
        except ChildProcessError:
            break
        except InterruptedError:
            continue
        name = children.pop(pid, None)
        if name is not None:
            try:
                with open(rundir / f"{name}.log", "a") as log:
                    log.write(f"[forkserver] {name} (pid {pid}) {_ended(status)}\n")
            except OSError:
                pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
