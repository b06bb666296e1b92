"""Shared test fixtures: an isolated ROS 2 graph per test module (own ROS_DOMAIN_ID, localhost-only discovery)."""
from __future__ import annotations

import contextlib
import io
import hashlib
import os
import pickle
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYTHON = sys.executable

# Localhost-only discovery for everything this test run starts, including rclpy clients in this process.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
os.environ.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")

_domain_counter = [0]

#: Fixtures that put a test on a DDS graph: such a test must be marked `graph` (pytest.ini) to stay out of --fast.
GRAPH_FIXTURES = {"ros_domain", "start_node", "ros_client"}


def pytest_collection_modifyitems(config, items):
    unmarked = [item.nodeid for item in items
                if GRAPH_FIXTURES & set(getattr(item, "fixturenames", ())) and item.get_closest_marker("graph") is None]
    if unmarked:
        raise pytest.UsageError(f"tests on a DDS graph without @pytest.mark.graph: {', '.join(unmarked)}")


#: The example plan whose closed loop is the longest (47 s of flight): sweeps over the example plans fly it in the
#: whole suite only (marked slow), the others in the fast tier too.
LONG_PLANS = frozenset({"benchmark2"})
#: Set by `scripts/test --fast`: sweeps that sample a quantity densely sample it more coarsely there.
FAST_TIER = os.environ.get("CINECOPTER_FAST_TIER") == "1"


def example_plan_params(items, slow=LONG_PLANS) -> list:
    """``items`` (plan names, file names or paths) for a parametrize, those named in ``slow`` marked slow."""
    return [pytest.param(x, marks=pytest.mark.slow) if Path(str(x)).stem in slow else x for x in items]


_PLANNED: dict = {}


def plan_once(backend: str, prepared, settings=None):
    """``plan_with``, solved once per test process for the same plan and settings (keyed by their pickled
    content): the example plans are planned by a dozen test files, and an outcome is never modified. A test of
    the planner itself calls plan_with."""
    from cinecopter_ros.planning.backends import plan_with

    key = hashlib.sha256(pickle.dumps((backend, prepared, settings))).hexdigest()
    if key not in _PLANNED:
        _PLANNED[key] = plan_with(backend, prepared, settings)
    return _PLANNED[key]


def fly_argv(plan, bag, *args: str) -> list[str]:
    """The command line of `cinecopter fly PLAN --bag BAG ARGS` in this interpreter (run from ROOT)."""
    return [sys.executable, "-m", "cinecopter_ros.cli.main", "fly", str(plan), "--bag", str(bag), *args]


def fly(plan, bag, *args: str, timeout: float = 900) -> tuple[int, dict, str]:
    """`cinecopter fly PLAN --bag BAG --json ARGS` as a process on a fresh domain: (exit code, JSON, stderr)."""
    import json

    env = dict(os.environ, ROS_DOMAIN_ID=str(fresh_domain_id()))
    result = subprocess.run(fly_argv(plan, bag, "--json", *args), cwd=ROOT, env=env, capture_output=True, text=True,
                            timeout=timeout)
    doc = json.loads(result.stdout) if result.stdout.strip() else {}
    return result.returncode, doc, result.stderr


_FLOWN: dict = {}


def fly_once(tmp_path_factory, plan, *args: str) -> tuple[int, dict, str, Path]:
    """The lockstep flight of ``plan`` with ``args``, flown once per test process for the tests of any module that
    judge the same flight (the example plans are judged on their tracking and on their camera): (exit code, JSON,
    stderr, bag). The bag is never modified; a test that needs a flight of its own calls ``fly``."""
    key = (str(Path(plan).resolve()), args)
    if key not in _FLOWN:
        bag = tmp_path_factory.mktemp(Path(plan).stem) / "flight.mcap"
        _FLOWN[key] = (*fly(plan, bag, *args), bag)
    return _FLOWN[key]


def run_cli(*args: str) -> subprocess.CompletedProcess:
    """`cinecopter ARGS` in this process, as a subprocess would give it (exit code, stdout, stderr) without paying
    an interpreter and its imports per call; the installed entry points themselves run as processes in
    test_packaging.py and the graph tests."""
    from cinecopter_ros.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(list(args))
        except SystemExit as exc:  # argparse's usage errors
            rc = exc.code if isinstance(exc.code, int) else 1
    return subprocess.CompletedProcess(["cinecopter", *args], rc, out.getvalue(), err.getvalue())


def cli_on_a_copy(tmp_path_factory, command: str, bag: Path, name: str):
    """`cinecopter COMMAND COPY` without -o, COPY a copy of ``bag`` named ``name`` in a fresh directory (where the
    command writes by default): (that directory, the CompletedProcess)."""
    copy = tmp_path_factory.mktemp(command) / name
    copy.write_bytes(bag.read_bytes())
    return copy.parent, run_cli(command, str(copy))


def fresh_domain_id() -> int:
    """A ROS_DOMAIN_ID no other test module of this run uses (and unlikely to collide with another run). Two pytest
    runs side by side (scripts/test) keep apart by their CINECOPTER_TEST_DOMAINS, "FIRST-LAST" (default 1-100)."""
    _domain_counter[0] += 1
    first, last = (int(v) for v in os.environ.get("CINECOPTER_TEST_DOMAINS", "1-100").split("-"))
    return first + (os.getpid() * 7 + _domain_counter[0]) % (last - first + 1)


@pytest.fixture(scope="module")
def ros_domain():
    """Isolate this module's graph: set ROS_DOMAIN_ID for this process and the children it starts."""
    previous = os.environ.get("ROS_DOMAIN_ID")
    domain = fresh_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    yield domain
    if previous is None:
        os.environ.pop("ROS_DOMAIN_ID", None)
    else:
        os.environ["ROS_DOMAIN_ID"] = previous


class NodeProcess:
    """A node started as its own process (python -m MODULE --ros-args ...), logs kept for failure messages."""

    def __init__(self, module: str, ros_args: list[str], log_path: Path, env: dict | None = None):
        self.module, self.ros_args, self.log_path = module, ros_args, log_path
        self.env = dict(os.environ if env is None else env)
        self.proc: subprocess.Popen | None = None

    def start(self) -> "NodeProcess":
        self.log = open(self.log_path, "ab")
        self.proc = subprocess.Popen([PYTHON, "-m", self.module, "--ros-args", *self.ros_args],
                                     stdout=self.log, stderr=subprocess.STDOUT, env=self.env, cwd=ROOT)
        return self

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def kill(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)

    def stop(self, timeout: float = 10.0) -> int | None:
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self.log.close()
        return self.proc.returncode

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")


@pytest.fixture
def start_node(tmp_path):
    """Factory: start_node(module, *ros_args) -> NodeProcess; every node is stopped at the end of the test."""
    started: list[NodeProcess] = []

    def factory(module: str, *ros_args: str, env: dict | None = None) -> NodeProcess:
        proc = NodeProcess(module, list(ros_args), tmp_path / f"{module.rsplit('.', 1)[-1]}-{len(started)}.log", env)
        started.append(proc.start())
        return proc

    yield factory
    for proc in started:
        proc.stop()


def wait_until(predicate, timeout: float = 20.0, period: float = 0.05):
    """Poll ``predicate`` until it returns a truthy value (returned) or ``timeout`` seconds pass (None)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    return None


class RosClient:
    """An rclpy node in the test process, in its own context, with blocking helpers."""

    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, args=[])
        self.node = rclpy.create_node("test_client", context=self.context, start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.05)

    def call(self, srv_type, name: str, request, timeout: float = 20.0, retry_every: float | None = None):
        """Call a service; with ``retry_every`` (idempotent requests only) resend when no answer comes in time,
        which a restarted server needs: discovery may still hold the dead server's endpoints for a while."""
        deadline = time.monotonic() + timeout
        while True:
            client = self.node.create_client(srv_type, name)
            try:
                if not client.wait_for_service(timeout_sec=max(0.1, deadline - time.monotonic())):
                    raise TimeoutError(f"service {name} not available within {timeout} s")
                future = client.call_async(request)
                wait = deadline - time.monotonic() if retry_every is None else retry_every
                self.executor.spin_until_future_complete(future, timeout_sec=max(0.1, wait))
                if future.done():
                    return future.result()
                if retry_every is None or time.monotonic() > deadline:
                    raise TimeoutError(f"service {name} did not answer within {timeout} s")
            finally:
                self.node.destroy_client(client)

    def collect(self, msg_type, topic: str, qos, until, timeout: float = 20.0) -> list:
        """Subscribe and spin until ``until(messages)`` is true or ``timeout``; return the messages."""
        received: list = []
        sub = self.node.create_subscription(msg_type, topic, received.append, qos)
        try:
            deadline = time.monotonic() + timeout
            while not until(received) and time.monotonic() < deadline:
                self.executor.spin_once(timeout_sec=0.05)
        finally:
            self.node.destroy_subscription(sub)
        return received

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


@pytest.fixture
def ros_client(ros_domain):
    client = RosClient()
    yield client
    client.close()
