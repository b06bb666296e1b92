"""`cinecopter graph up|down|status`: the node graph without a launch system.

Each node runs as its own process (own session, so that a terminal's Ctrl-C does not reach it), with its parameter
file from config/, its log and its PID file in the run directory. `status` trusts a PID file only while the process
with that PID is alive and still runs the node's module, so a recycled PID is never mistaken for a node.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from cinecopter_ros.nodes import forkserver
from cinecopter_ros.nodes.segments import node_argv, segment_argv
from cinecopter_ros.paths import config_dir, run_dir
from cinecopter_ros.ros.scheduling import SCHEDULING_ENV


@dataclass
class NodeSpec:
    name: str
    module: str
    params: str  # parameter file name in config/
    extra_args: tuple[str, ...] = ()


#: The Foxglove bridge, started only on request (`--foxglove [PORT]`): a live view costs the graph nothing otherwise.
FOXGLOVE_BRIDGE = NodeSpec("foxglove_bridge", "cinecopter_ros.nodes.foxglove_bridge", "foxglove_bridge.yaml")


def add_composed_argument(p) -> None:
    """`--composed`, the same on `graph up` and `fly`."""
    p.add_argument("--composed", action="store_true",
                   help="run the 100 Hz chain (" + ", ".join(COMPOSED_NODES) + ") in one process on one executor "
                        "instead of a process per node")


def add_foxglove_arguments(p) -> None:
    """`--foxglove [PORT]` and `--foxglove-host`, the same on `graph up` and `fly`."""
    from cinecopter_ros.viz.foxglove_server import DEFAULT_HOST, DEFAULT_PORT
    p.add_argument("--foxglove", nargs="?", type=int, const=DEFAULT_PORT, default=None, metavar="PORT",
                   help=f"serve the live graph to Foxglove over its WebSocket protocol (default port {DEFAULT_PORT})")
    p.add_argument("--foxglove-host", default=DEFAULT_HOST,
                   help=f"address the Foxglove server binds to (default {DEFAULT_HOST}: this machine only; "
                        f"0.0.0.0 opens it to the network)")


def _foxglove_address(args) -> tuple[str, int] | None:
    """(host, port) of ``--foxglove``, checked to be listenable (PortInUseError names the cause); None without it."""
    if getattr(args, "foxglove", None) is None:
        return None
    from cinecopter_ros.viz.foxglove_server import check_port
    check_port(args.foxglove_host, args.foxglove)
    return args.foxglove_host, args.foxglove


def foxglove_recorder_args(args) -> list[str]:
    """The recorder's ROS arguments that make it serve the live view itself for ``--foxglove`` (``fly``, which
    always records: no separate bridge subscribes to every topic a second time); none without ``--foxglove``."""
    address = _foxglove_address(args)
    return [] if address is None else ["-p", f"foxglove_host:={address[0]}", "-p", f"foxglove_port:={address[1]}"]


def foxglove_node(args) -> tuple[NodeSpec, list[str]] | None:
    """The bridge and its ROS arguments for ``--foxglove`` on a graph without a recorder, or None without
    ``--foxglove``."""
    address = _foxglove_address(args)
    return None if address is None else (FOXGLOVE_BRIDGE, ["-p", f"host:={address[0]}", "-p", f"port:={address[1]}"])


def load_graph(path: Path | None = None) -> list[NodeSpec]:
    doc = yaml.safe_load((path or config_dir() / "graph.yaml").read_text())
    return [NodeSpec(n["name"], n["module"], n["params"], tuple(n.get("args", ()))) for n in doc["nodes"]]


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def node_pid(rundir: Path, spec: NodeSpec) -> int | None:
    """PID of the running node, or None when it is not running."""
    pid_file = rundir / f"{spec.name}.pid"
    try:
        pid = int(pid_file.read_text().strip())
    except (OSError, ValueError):
        return None
    return pid if spec.module in _cmdline(pid) else None


def start_node(rundir: Path, spec: NodeSpec, env: dict | None = None, extra_ros_args: list[str] | None = None) -> int:
    """Start one node process; return its PID (an already running node is left alone)."""
    pid = node_pid(rundir, spec)
    if pid is not None:
        return pid
    cmd = [sys.executable, "-m", spec.module, *spec.extra_args,
           *node_argv(spec.name, str(config_dir() / spec.params), list(extra_ros_args or []))]
    pid = _spawn(rundir, spec.name, cmd, env)
    (rundir / f"{spec.name}.pid").write_text(f"{pid}\n")
    return pid


def _node_env(rundir: Path, env: dict | None) -> dict:
    rundir.mkdir(parents=True, exist_ok=True)
    node_env = dict(os.environ if env is None else env)
    node_env.setdefault("CINECOPTER_RUN_DIR", str(rundir))
    node_env["PYTHONUNBUFFERED"] = "1"
    return node_env


def _spawn(rundir: Path, name: str, cmd: list[str], env: dict | None) -> int:
    """A node process in its own session (a terminal's Ctrl-C does not reach it), logging to ``name``.log."""
    node_env = _node_env(rundir, env)
    with open(rundir / f"{name}.log", "ab") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                env=node_env, start_new_session=True, cwd=rundir)
    return proc.pid


#: "0": start each node in an interpreter of its own instead of forking them from one (nodes/forkserver.py).
FORK_ENV = "CINECOPTER_FORK"
#: Wall-clock limit for the fork server to import the nodes and report their PIDs; past it they start one by one.
FORKSERVER_TIMEOUT_S = 60.0


def forking(env: dict | None = None) -> bool:
    """Whether nodes start forked from one interpreter (the default where the OS forks)."""
    return hasattr(os, "fork") and (os.environ if env is None else env).get(FORK_ENV, "1") != "0"


def start_forked(rundir: Path, members: list[tuple[NodeSpec, list[str]]], env: dict | None = None) -> dict[str, int]:
    """Start ``members`` (none already running, none with module arguments) from one interpreter that imports their
    modules once and forks a process per node (nodes/forkserver.py); write their PID files, return name -> PID.
    Nodes it could not start (a module that fails to import, the server itself failing) are missing from the
    result: the caller starts them on their own."""
    import selectors

    cmd = [sys.executable, "-m", forkserver.MODULE]
    for spec, ros_args in members:
        cmd += segment_argv(spec.name, spec.module, str(config_dir() / spec.params), ros_args)
    node_env = _node_env(rundir, env)
    with open(rundir / "forkserver.log", "ab") as log:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, stdin=subprocess.DEVNULL,
                                env=node_env, start_new_session=True, cwd=rundir)
    pids: dict[str, int] = {}
    names = {spec.name for spec, _ in members}
    deadline = time.monotonic() + FORKSERVER_TIMEOUT_S
    buffer = b""
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        done = False
        while not done and time.monotonic() < deadline:
            if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
                break
            chunk = os.read(proc.stdout.fileno(), 4096)
            if not chunk:
                break  # the server ended (its reason is in forkserver.log)
            buffer += chunk
            *lines, buffer = buffer.split(b"\n")
            for line in lines:
                word = line.decode(errors="replace").split()
                if word == [forkserver.READY]:
                    done = True
                elif len(word) == 2 and word[0] in names and word[1].isdigit():
                    pids[word[0]] = int(word[1])
                    (rundir / f"{word[0]}.pid").write_text(f"{word[1]}\n")
    proc.stdout.close()
    return pids


#: The nodes `--composed` runs in one process: the 100 Hz chain between the clock and the references it waits for
#: (and the subjects it films). The planner and the server stay apart (an IPOPT solve holds Python's interpreter lock
#: for up to seconds, which would stall the chain), the recorder too (its bag survives whatever kills the others).
COMPOSED_NODES = ("simulator", "mission_executor", "camera_controller", "attitude_fusion", "target_node")
#: The composed process's own name: its log and PID file in the run directory.
CONTAINER = "flight_chain"
#: The container as a node spec: `graph down` and `status` find and stop it by its PID file like any node.
CONTAINER_SPEC = NodeSpec(CONTAINER, "cinecopter_ros.nodes.container", "")


def start_composed(rundir: Path, members: list[tuple[NodeSpec, list[str]]], env: dict | None = None) -> int:
    """Start ``members`` in one process (nodes/container.py); return its PID.

    Each member gets a PID file with that PID (the container's command line names every member's module, so
    :func:`node_pid` finds each as running) and a log that is a link to the container's: everything that finds a
    node by name (`graph status`, `fly`'s watch, the chaos tools) works unchanged, and stopping any member stops
    them all.
    """
    pids = [node_pid(rundir, spec) for spec, _ in members]
    if pids and all(pid is not None and pid == pids[0] for pid in pids):
        return pids[0]
    cmd = [sys.executable, "-m", CONTAINER_SPEC.module]
    for spec, ros_args in members:
        if spec.extra_args:
            raise ValueError(f"{spec.name}: module arguments {spec.extra_args} cannot be composed")
        cmd += segment_argv(spec.name, spec.module, str(config_dir() / spec.params), ros_args)
    pid = _spawn(rundir, CONTAINER, cmd, env)
    for spec, _ in [(CONTAINER_SPEC, None), *members]:
        (rundir / f"{spec.name}.pid").write_text(f"{pid}\n")
        if spec is not CONTAINER_SPEC:
            link = rundir / f"{spec.name}.log"
            link.unlink(missing_ok=True)
            link.symlink_to(f"{CONTAINER}.log")
    return pid


def start_nodes(rundir: Path, nodes: list[tuple[NodeSpec, list[str]]], env: dict | None = None,
                composed: bool = False) -> dict[str, int]:
    """Start each node in its own process, or with ``composed`` the :data:`COMPOSED_NODES` among them in one;
    return each node's PID. The processes are forked from one interpreter that imported the nodes' modules once
    (:func:`start_forked`) unless ``$CINECOPTER_FORK`` is "0"; an already running node is left alone."""
    chain = [(spec, a) for spec, a in nodes if composed and spec.name in COMPOSED_NODES]
    pids = {}
    if chain:
        pid = start_composed(rundir, chain, env)
        pids.update({spec.name: pid for spec, _ in chain})
    rest = [(spec, a) for spec, a in nodes if spec.name not in pids]
    pids.update({spec.name: pid for spec, _ in rest if (pid := node_pid(rundir, spec)) is not None})
    fork = [(spec, a) for spec, a in rest if spec.name not in pids and not spec.extra_args]
    if len(fork) > 1 and forking(env):
        pids.update(start_forked(rundir, fork, env))
    for spec, ros_args in nodes:
        if spec.name not in pids:
            pids[spec.name] = start_node(rundir, spec, env=env, extra_ros_args=ros_args)
    return pids


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # A zombie child of ours is dead for our purposes.
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
        return state != "Z"
    except OSError:
        return False


def stop_node(rundir: Path, spec: NodeSpec, timeout: float = 10.0) -> bool:
    """SIGTERM the node (its whole process group), SIGKILL after ``timeout``; True if it was running."""
    return stop_nodes(rundir, [spec], timeout)[spec.name]


def stop_nodes(rundir: Path, specs, timeout: float = 10.0) -> dict[str, bool]:
    """Stop several nodes at once: SIGTERM to every one, then wait for them all (SIGKILL to those still alive after
    ``timeout``). A node's shutdown (rclpy, its DDS participant) takes about 0.15 s; one after another, the five
    nodes `fly` stops before the simulator and the recorder took 0.75 s. Name -> whether it was running."""
    pids = {}
    for spec in specs:
        pid = node_pid(rundir, spec)
        (rundir / f"{spec.name}.pid").unlink(missing_ok=True)
        pids[spec.name] = pid
    alive = {pid for pid in pids.values() if pid is not None}
    for sig, wait in ((signal.SIGTERM, timeout), (signal.SIGKILL, 5.0)):
        for pid in list(alive):
            try:
                os.killpg(pid, sig)
            except ProcessLookupError:
                alive.discard(pid)
        deadline = time.monotonic() + wait
        while alive and time.monotonic() < deadline:
            for pid in list(alive):
                try:
                    os.waitpid(pid, os.WNOHANG)
                except ChildProcessError:
                    pass
                if not _alive(pid):
                    alive.discard(pid)
            if alive:
                time.sleep(0.02)
        if not alive:
            break
    return {name: pid is not None for name, pid in pids.items()}


def up(specs: list[NodeSpec], rundir: Path, extra_ros_args: dict[str, list[str]] | None = None,
       composed: bool = False) -> dict[str, int]:
    # the default graph runs the simulator in lockstep, as `fly` does: the same scheduling policy (ros/scheduling.py)
    env = dict(os.environ)
    env.setdefault(SCHEDULING_ENV, "batch")
    extra = extra_ros_args or {}
    return start_nodes(rundir, [(spec, extra.get(spec.name, [])) for spec in specs], env, composed)


def down(specs: list[NodeSpec], rundir: Path) -> dict[str, bool]:
    # every PID is read before any node is signalled: composed nodes, sharing a process, all count as running
    return stop_nodes(rundir, list(reversed(specs)))


def status(specs: list[NodeSpec], rundir: Path) -> dict[str, int | None]:
    return {spec.name: node_pid(rundir, spec) for spec in specs}


def add_parser(sub) -> None:
    p = sub.add_parser("graph", help="start, stop or inspect the node graph (one process per node)")
    p.add_argument("action", choices=["up", "down", "status"])
    p.add_argument("--run-dir", type=Path, default=None, help="PID files and logs (default: $CINECOPTER_RUN_DIR or ./runs/graph)")
    p.add_argument("--graph", type=Path, default=None, help="graph file (default: config/graph.yaml)")
    p.add_argument("--json", action="store_true")
    add_composed_argument(p)
    add_foxglove_arguments(p)
    p.set_defaults(func=run)


def _bridge_listening(rundir: Path, log_offset: int, timeout: float = 30.0) -> bool:
    """Wait until the bridge says it listens (True) or exits (False: the port was taken meanwhile...)."""
    log = rundir / f"{FOXGLOVE_BRIDGE.name}.log"
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with open(log, "rb") as f:
                f.seek(log_offset)
                if b"Foxglove WebSocket server listening on" in f.read():
                    return True
        except OSError:
            pass
        pid = node_pid(rundir, FOXGLOVE_BRIDGE)
        if pid is None or not _alive(pid):
            return False
        time.sleep(0.1)
    return False


def _graph_specs(args, rundir: Path) -> list[NodeSpec]:
    """The graph's nodes, plus the Foxglove bridge when it runs (`down` and `status` find it by its PID file)."""
    specs = load_graph(args.graph)
    if args.action != "up":
        specs += [s for s in (FOXGLOVE_BRIDGE, CONTAINER_SPEC) if (rundir / f"{s.name}.pid").exists()]
    return specs


def run(args) -> int:
    from cinecopter_ros.viz.foxglove_server import PortInUseError

    rundir = (args.run_dir or run_dir()).resolve()
    specs = _graph_specs(args, rundir)
    if args.action == "up":
        try:
            bridge = foxglove_node(args)
        except PortInUseError as exc:  # before any node starts: nothing half-started to clean up
            print(f"error: {exc}", file=sys.stderr)
            return 2
        extra = {}
        if bridge is not None:
            specs.append(bridge[0])
            extra[bridge[0].name] = bridge[1]
        bridge_log = rundir / f"{FOXGLOVE_BRIDGE.name}.log"
        log_offset = bridge_log.stat().st_size if bridge_log.exists() else 0
        result = up(specs, rundir, extra, composed=args.composed)
        if bridge is not None and not _bridge_listening(rundir, log_offset):
            down(specs, rundir)  # no half-started graph: the user asked for a live view and gets a clear error
            print(f"error: the Foxglove bridge did not start on {args.foxglove_host}:{args.foxglove}, graph stopped; "
                  f"see {rundir / (FOXGLOVE_BRIDGE.name + '.log')}", file=sys.stderr)
            return 2
        time.sleep(0.5)
        dead = [name for name, pid in status(specs, rundir).items() if pid is None or not _alive(pid)]
        for name in dead:
            print(f"{name}: exited at start, see {rundir / (name + '.log')}", file=sys.stderr)
        report = {name: {"pid": pid, "alive": name not in dead} for name, pid in result.items()}
        code = 1 if dead else 0
    elif args.action == "down":
        stopped = down(specs, rundir)
        report = {name: {"stopped": was} for name, was in stopped.items()}
        code = 0
    else:
        now = status(specs, rundir)
        report = {name: {"pid": pid, "alive": pid is not None and _alive(pid)} for name, pid in now.items()}
        code = 0
    if args.json:
        print(json.dumps({"run_dir": str(rundir), "nodes": report}))
    else:
        for name, info in report.items():
            if "stopped" in info:
                print(f"{name}: {'stopped' if info['stopped'] else 'was not running'}")
            else:
                print(f"{name}: {'alive, pid ' + str(info['pid']) if info['alive'] else 'not running'}")
    return code
