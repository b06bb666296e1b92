"""`cinecopter fly FILE --bag OUT.mcap`: a whole simulated flight on a private graph, recorded.

Starts the recorder and the nodes of config/graph.yaml — the simulator (hovering at waypoint 0, on simulation time),
the flight-plan server, the planner, the mission executor and, unless --no-camera, the camera controller and the
attitude fusion; submits and activates the plan, waits for its trajectory, flies the mission, stops the graph (the recorder last, so the bag is
finalized) and prints a summary computed from the bag.
"""
from __future__ import annotations

import json
import os
import random
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

from cinecopter_ros.cli.graph import (COMPOSED_NODES, CONTAINER, CONTAINER_SPEC, NodeSpec, add_composed_argument,
                                      add_foxglove_arguments, foxglove_recorder_args, load_graph, node_pid, start_nodes,
                                      stop_node, stop_nodes)
from cinecopter_ros.cli.inputs import parse_vector, read_plan_file
from cinecopter_ros.mission.autopilot_watch import AUTOPILOT_STATUS, REFUSED_FOR, refused_references
from cinecopter_ros.ros.scheduling import SCHEDULING_ENV, apply_scheduling
from cinecopter_ros.cli.exits import (EXIT_INFEASIBLE, EXIT_INVALID, EXIT_MISSION, EXIT_OK, EXIT_UNREACHABLE,
                                      EXIT_USAGE, fail, report_problems)

#: Without these the flight cannot go on (or its record is lost); the others may die mid-flight, the autopilot copes.
CRITICAL_NODES = ("simulator", "mission_executor", "recorder")
#: Left out with --no-camera: the simulator then flies the heading of the mission's setpoints.
CAMERA_NODES = ("camera_controller", "attitude_fusion")
#: Not in config/graph.yaml (`graph up` records only when asked): fly records every flight.
RECORDER = NodeSpec("recorder", "cinecopter_ros.nodes.recorder_node", "recorder.yaml")
#: Not in config/graph.yaml either: started for --target only, it plays the subjects' scripted paths.
TARGET_NODE = NodeSpec("target_node", "cinecopter_ros.nodes.target_node", "target_node.yaml")


def add_parser(sub) -> None:
    p = sub.add_parser("fly", help="plan, fly and record a flight plan in simulation")
    p.add_argument("file", type=Path)
    p.add_argument("--bag", type=Path, required=True, help="output MCAP bag")
    p.add_argument("--backend", choices=["bspline", "bilevel"], default="bspline")
    p.add_argument("--drone", default=None, help="drone profile (default: the plan's, else bebop2)")
    p.add_argument("--wind", default="0,0,0", help="mean wind VX,VY,VZ (m/s, ENU)")
    p.add_argument("--gusts", type=float, default=0.0, help="peak total wind speed of the seeded gust model (m/s)")
    p.add_argument("--turbulence", choices=["none", "light", "moderate", "severe"], default="none",
                   help="Dryden turbulence on top of the wind and gusts (MIL-F-8785C low-altitude intensities)")
    p.add_argument("--sensor", default="", help="sensor option of the drone profile (default: its own, e.g. fused; "
                   "gnss: GNSS-grade; perfect: the true state)")
    p.add_argument("--mismatch", default=None, help="relative errors MASS,DRAG,MOTOR of the autopilot's model "
                   "(default: config/simulator.yaml's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--target", action="append", default=[], metavar="NAME=PATH.yaml",
                   help="a subject to film: the target node plays PATH.yaml on /targets/NAME/pose (repeatable)")
    p.add_argument("--real-time-factor", type=float, default=0.0, help="<= 0: as fast as the graph allows")
    p.add_argument("--no-camera", action="store_true", help="fly without the camera controller and fusion nodes")
    p.add_argument("--run-dir", type=Path, default=None, help="node logs and PID files (default: next to the bag)")
    p.add_argument("--timeout", type=float, default=600.0, help="wall-clock limit of the whole flight (s)")
    p.add_argument("--json", action="store_true")
    add_composed_argument(p)
    add_foxglove_arguments(p)
    p.set_defaults(func=run)


def _start_camera_args(plan) -> list[str]:
    """The simulator starts as the plan's start_camera says: drone heading = its yaw, gimbal pitch and roll, zoom."""
    import math

    sc = plan.effective_start_camera()
    pitch, roll = math.radians(sc.effective("pitch")), math.radians(sc.effective("roll"))
    return ["-p", f"home_yaw:={math.radians(sc.effective('yaw'))!r}", "-p", f"home_camera:=[{pitch!r},{roll!r}]",
            "-p", f"home_zoom:={float(sc.effective('zoom'))!r}"]


def _nodes(args, home, drone: str, wind, run_dir: Path, camera: bool, plan=None,
           live: list[str] = ()) -> list[tuple[NodeSpec, list[str]]]:
    """The recorder, then the nodes of config/graph.yaml (without the camera nodes for --no-camera), each with the
    parameters of this flight; ``live``: the recorder's arguments to serve the live view."""
    fmt = lambda v: "[" + ",".join(repr(float(x)) for x in v) + "]"  # noqa: E731  (floats: "0.0", never "0")
    ros_args = {
        "recorder": ["-p", f"output:={args.bag.resolve()}", "-p", "overwrite:=true", "-p", "use_sim_time:=true",
                     *live],
        "simulator": ["-p", f"home:={fmt(home)}", "-p", f"drone:={drone}", "-p", f"wind:={fmt(wind)}",
                      "-p", f"gusts:={args.gusts}", "-p", f"seed:={args.seed}",
                      "-p", f"real_time_factor:={args.real_time_factor}",
                      "-p", f"turbulence:={getattr(args, 'turbulence', 'none')}"]
                     + (["-p", f"sensor:={args.sensor}"] if getattr(args, "sensor", "") else [])
                     + (["-p", f"mismatch:={fmt(args.mismatch)}"] if getattr(args, "mismatch", None) is not None
                        else [])
                     + (_start_camera_args(plan) if plan is not None else []),
        "flight_plan_server": ["-p", f"store_dir:={run_dir / 'plans'}", "-p", f"default_drone:={drone}"],
        "trajectory_planner": ["-p", f"backend:={args.backend}", "-p", f"wind:={fmt(wind)}"],
        "camera_controller": ["-p", f"drone:={drone}"],
        # in lockstep the clock waits for the executor, which waits for a planner behind (up to 20 s of wall time)
        "mission_executor": ["-p", f"planner_wait:={20.0 if args.real_time_factor <= 0 else 0.0!r}"],
        "attitude_fusion": ["-p", f"drone:={drone}"],
    }
    graph = [spec for spec in load_graph() if camera or spec.name not in CAMERA_NODES]
    if getattr(args, "target_paths", None):
        graph.append(TARGET_NODE)
        ros_args[TARGET_NODE.name] = ["-p", "targets:=[" + ",".join(repr(f"{n}={p}") for n, p in args.target_paths)
                                      + "]"]
    return [(spec, ros_args.get(spec.name, [])) for spec in [RECORDER, *graph]]


@dataclass
class FlightOutcome:
    """What `fly` reports (its --json document): fields still None when the flight stopped before them are left
    out."""

    plan: str
    bag: str
    drone: str
    backend: str
    scheduling: str
    plan_id: str | None = None
    planning: dict | None = None  # the planner's message and solve time, first trajectory and horizon steps
    provisional_tails: int | None = None  # times the executor flew a provisional tail (the planner was behind)
    nodes_died: list[str] | None = None  # non-critical nodes that died mid-flight
    mission_wall_s: float | None = None  # wall time from the mission goal to its result
    success: bool | None = None
    message: str | None = None
    node_cpu_s: dict | None = None  # per node: user + system CPU time
    node_cpu_flight_s: dict | None = None  # per node: CPU time from the mission goal to its result (no start-up)
    wall_time_s: float | None = None  # graph start to stop
    summary: dict | None = None  # mission/summary.flight_summary of the bag
    real_time_factor: float | None = None  # simulation time of the flight over mission_wall_s
    summary_error: str | None = None

    def failed(self, message: str, code: int, prefix: str = "") -> int:
        """Record why the flight stopped, say it, and give the exit code."""
        self.message = message
        return fail(prefix + message, code)

    def add_summary(self, bag: Path) -> None:
        from cinecopter_ros.mission.summary import flight_summary

        try:
            self.summary = flight_summary(bag)
            wall = self.mission_wall_s if self.mission_wall_s is not None else self.wall_time_s
            self.real_time_factor = self.summary["flight_sim_time_s"] / max(wall, 1e-9)
        except Exception as exc:  # the flight happened; a summary problem must not hide it
            self.summary_error = f"{type(exc).__name__}: {exc}"

    def to_json(self) -> dict:
        return {k: v for k, v in asdict(self).items() if v is not None}


def _flight_plan(args) -> tuple[str | None, object, int]:
    """The plan text to fly, its validation result and EXIT_OK, or (None, None, exit code) after saying why."""
    from cinecopter_ros.flightplan.api import parse_and_validate

    text, error = read_plan_file(args.file)
    if error:
        return None, None, fail(error, EXIT_INVALID)
    result = parse_and_validate(text, default_drone=args.drone)
    if args.drone and not result.errors and result.plan.drone and result.plan.drone != args.drone:
        # --drone flies the plan with another airframe: the plan is re-validated against that profile.
        from cinecopter_ros.flightplan.api import save

        print(f"warning: the plan names drone {result.plan.drone!r}; flying it with --drone {args.drone}",
              file=sys.stderr)
        result.plan.drone = args.drone
        text = save(result.plan)
        result = parse_and_validate(text)
    if result.errors:
        report_problems(result.errors)
        return None, None, EXIT_INVALID
    return text, result, EXIT_OK


def _graph_env(args, run_dir: Path) -> dict:
    """The nodes' environment: a private ROS domain on localhost, the run directory, the scheduling policy."""
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(101, 200)))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["CINECOPTER_RUN_DIR"] = str(run_dir)
    if args.real_time_factor <= 0:
        # in lockstep the graph is throughput-bound: no wake-up preemption between its nodes (ros/scheduling.py)
        env.setdefault(SCHEDULING_ENV, "batch")
    return env


def _run_dir(args) -> Path:
    run_dir = (args.run_dir or args.bag.with_name(args.bag.stem + ".run")).resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    for stale in run_dir.glob("*.pid"):
        stale.unlink()
    return run_dir


def run(args) -> int:
    try:
        wind = parse_vector(args.wind, "--wind")
    except ValueError as exc:
        return fail(str(exc), EXIT_USAGE)
    if not (args.gusts >= 0):
        return fail(f"--gusts must be >= 0, got {args.gusts}", EXIT_USAGE)
    if args.mismatch is not None:
        from cinecopter_ros.sim.mismatch import Mismatch
        try:
            args.mismatch = parse_vector(args.mismatch, "--mismatch")
            Mismatch(*args.mismatch)
        except ValueError as exc:
            return fail(f"--mismatch: {exc}", EXIT_USAGE)
    from cinecopter_ros.sim.subject_path import SubjectPathError, parse_targets

    try:  # read here, so a bad path file is a usage error before any node starts
        parse_targets(args.target)
        # absolute paths: the target node runs in its own process and directory
        args.target_paths = [(e.partition("=")[0], str(Path(e.partition("=")[2]).resolve())) for e in args.target]
    except (ValueError, SubjectPathError) as exc:
        return fail(f"--target: {exc}", EXIT_USAGE)
    text, result, code = _flight_plan(args)
    if text is None:
        return code
    drone = result.drone or args.drone or "bebop2"
    if args.sensor:
        from cinecopter_ros.profiles import load_profile
        from cinecopter_ros.sim.sensing import SensingError, sensor_spec
        try:
            sensor_spec(load_profile(drone).physical.get("sensing"), args.sensor)
        except SensingError as exc:
            return fail(f"--sensor: {exc}", EXIT_USAGE)
    home = [float(v) for v in result.plan.waypoints[0].position]
    args.bag.parent.mkdir(parents=True, exist_ok=True)
    run_dir = _run_dir(args)
    env = _graph_env(args, run_dir)
    try:
        apply_scheduling(env.get(SCHEDULING_ENV, ""))  # this process too: it takes the mission's feedback
    except ValueError as exc:
        return fail(str(exc), EXIT_USAGE)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    from cinecopter_ros.viz.foxglove_server import PortInUseError
    try:
        live = foxglove_recorder_args(args)  # checked before any node starts
    except PortInUseError as exc:
        return fail(str(exc), EXIT_USAGE)
    nodes = _nodes(args, home, drone, wind, run_dir, camera=not args.no_camera, plan=result.plan, live=live)
    started_at = time.monotonic()
    say = (lambda *_: None) if args.json else (lambda m: print(m, file=sys.stderr, flush=True))
    say(f"graph on ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, logs in {run_dir}")
    outcome = FlightOutcome(plan=str(args.file), bag=str(args.bag), drone=drone, backend=args.backend,
                            scheduling=env.get(SCHEDULING_ENV) or "inherited")
    code = EXIT_OK
    try:
        start_nodes(run_dir, nodes, env, composed=args.composed)
        code = _fly(text, nodes, run_dir, outcome, say, args.timeout - (time.monotonic() - started_at), args.composed)
    except KeyboardInterrupt:
        code = EXIT_MISSION
        outcome.message = "interrupted"
    finally:
        outcome.node_cpu_s = {name: _cpu_seconds(pid) for name, pid in
                              _by_process({spec.name: node_pid(run_dir, spec) for spec, _ in nodes}).items()}
        # the recorder last (it finalizes the bag when it stops), the simulator just before it: the bag also holds
        # what the autopilot did after a node died (its failsafe), and the teardown of the other nodes (together)
        last = [spec for spec, _ in nodes if spec.name in ("simulator", RECORDER.name)][::-1]
        stop_nodes(run_dir, [spec for spec, _ in reversed(nodes) if spec not in last], timeout=15.0)
        for spec in last:
            stop_node(run_dir, spec, timeout=15.0)
        stop_node(run_dir, CONTAINER_SPEC)  # its PID file (the process went with its first node)
    outcome.wall_time_s = time.monotonic() - started_at
    if code in (EXIT_OK, EXIT_MISSION) and args.bag.exists():
        outcome.add_summary(args.bag)
    if args.json:
        print(json.dumps(outcome.to_json()))
    else:
        _print_summary(outcome)
    return code


def _by_process(pids: dict[str, int | None]) -> dict[str, int | None]:
    """Node name -> PID, with the nodes that share a process (--composed) as one entry, the container's name."""
    shared = {pid for pid, n in Counter(pids.values()).items() if pid is not None and n > 1}
    out = {name: pid for name, pid in pids.items() if pid not in shared}
    out.update({CONTAINER: pid for pid in shared})
    return out


def _cpu_seconds(pid: int | None) -> float | None:
    """User + system CPU time of a process so far (what each node cost the flight)."""
    if pid is None:
        return None
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _fly(text: str, nodes, run_dir: Path, outcome: FlightOutcome, say, timeout: float, composed: bool) -> int:
    import rclpy

    from cinecopter_msgs.msg import PlanningStatus
    from cinecopter_msgs.srv import SubmitFlightPlan
    from cinecopter_ros.cli import mission
    from cinecopter_ros.cli.rosclient import Unreachable, call_service, client_node
    from cinecopter_ros.ros.qos import LATCHED

    deadline = time.monotonic() + timeout

    flying_pids: dict = {}  # critical node -> its PID when the mission started

    def dead(critical_only: bool = False) -> list[str]:
        # a critical node restarted mid-flight (another PID) has lost the mission's state: as dead as a missing one
        out = []
        for spec, _ in nodes:
            pid = node_pid(run_dir, spec)
            if (not critical_only or spec.name in CRITICAL_NODES) and (
                    pid is None or flying_pids.get(spec.name, pid) != pid):
                out.append(spec.name)
        return out

    with client_node("cinecopter_fly") as node:
        goals = mission.action_client(node)  # discovers the executor's action while the plan is planned
        try:
            response = call_service(node, SubmitFlightPlan, "/flight_plan/submit",
                                    SubmitFlightPlan.Request(plan_text=text, activate=True), timeout=60.0)
        except Unreachable as exc:
            return outcome.failed(f"{exc}; nodes not running: {dead()}", EXIT_UNREACHABLE)
        if not response.accepted:
            return outcome.failed("; ".join(response.errors), EXIT_INVALID, prefix="plan rejected: ")
        plan_id = outcome.plan_id = response.plan_id
        activated = time.monotonic()
        say(f"submitted {plan_id}; planning")
        status: dict = {}
        node.create_subscription(PlanningStatus, "/trajectory/status",
                                 lambda m: status.update({m.plan_id: m}) if m.plan_id == plan_id else None, LATCHED)
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            s = status.get(plan_id)
            if s is not None and s.state != PlanningStatus.STATE_PLANNING:
                break
            if dead():
                return outcome.failed(f"nodes died: {dead()} (see their logs in {run_dir})", EXIT_UNREACHABLE)
        s = status.get(plan_id)
        if s is None or s.state != PlanningStatus.STATE_READY:
            return outcome.failed(f"no trajectory: {s.message if s else 'the planner did not answer in time'}",
                                  EXIT_INFEASIBLE)
        # the first horizon window is out (interfaces.md §2.1); the planner goes on while the drone flies
        outcome.planning = {"message": s.message, "solve_time_s": s.solve_time,
                            "first_trajectory_s": time.monotonic() - activated, "horizon_steps": s.steps}
        say(f"trajectory ready: {s.message.split(';')[0]}; flying")
        # Fly only once the recorder listens to the mission's streams, so the bag holds the whole flight, and the
        # nodes' streams are discovered (as this node sees the graph): a gimbal that meets the camera references
        # only mid-shot, or a camera controller that never saw the actual camera, would jump on a loaded machine.
        # Composed nodes take these topics from each other in their process, with no discovery to wait for.
        names = {spec.name for spec, _ in nodes} - (set(COMPOSED_NODES) if composed else set())
        wanted = [(t, "recorder") for t in ("/mission/flat_setpoint", "/drone/odom")] + [
            (t, n) for t, n in (("/mission/flat_setpoint", "simulator"), ("/mission/flat_setpoint", "camera_controller"),
                                ("/camera/reference", "simulator"), ("/camera/heading_reference", "simulator"),
                                ("/camera/pose", "camera_controller")) if n in names]
        listening = time.monotonic() + 15.0
        while time.monotonic() < listening and not all(
                any(i.node_name == n for i in node.get_subscriptions_info_by_topic(t)) for t, n in wanted):
            rclpy.spin_once(node, timeout_sec=0.1)
        autopilot = _AutopilotWatch(node)
        flying_since = time.monotonic()
        pids = {spec.name: node_pid(run_dir, spec) for spec, _ in nodes}
        flying_pids.update({name: pid for name, pid in pids.items() if name in CRITICAL_NODES})
        pids = _by_process(pids)
        cpu_before = {name: _cpu_seconds(pid) for name, pid in pids.items()}
        try:
            ok, message, last = mission.start(
                node, plan_id, True, 30.0, result_timeout=max(10.0, deadline - time.monotonic()),
                check=lambda: (f"nodes died mid-flight: {', '.join(dead(True))} (see their logs in {run_dir})"
                               if dead(True) else autopilot.stuck()), client=goals)
            if dead():
                outcome.nodes_died = dead()
                if not ok and dead(True) and "simulator" not in dead():
                    _let_the_autopilot_react(node, AUTOPILOT_REACTION_S)
            outcome.mission_wall_s = time.monotonic() - flying_since
            cpu_after = {name: _cpu_seconds(pid) for name, pid in pids.items()}
            outcome.node_cpu_flight_s = {name: cpu_after[name] - before for name, before in cpu_before.items()
                                         if before is not None and cpu_after[name] is not None}
        except Unreachable as exc:
            return outcome.failed(str(exc), EXIT_UNREACHABLE)
        outcome.success, outcome.message = ok, message
        s = status.get(plan_id)  # the planner's last word on the plan: every horizon step published
        outcome.planning.update(horizon_steps=s.steps, total_solve_time_s=s.solve_time, final_message=s.message)
        outcome.provisional_tails = last.get("provisional_tails", 0)
        if not ok:
            return fail(f"mission failed: {message}", EXIT_MISSION)
        say(message)
        return EXIT_OK


#: Simulation seconds the graph keeps running after a critical node died mid-flight, before it is stopped: the
#: autopilot's hover failsafe engages 0.5 s after the last reference, and the bag must hold it (a teardown that
#: stops the simulator within 0.2 s of wall time at twice real time recorded no failsafe at all).
AUTOPILOT_REACTION_S = 1.0


def _let_the_autopilot_react(node, seconds: float, wall_limit: float = 5.0) -> None:
    """Spin ``node`` until ``seconds`` of simulation time (/clock) have passed, at most ``wall_limit`` s."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    from cinecopter_ros.ros.stamps import stamp_seconds

    seen: list[float] = []
    sub = node.create_subscription(Clock, "/clock", lambda m: seen.append(stamp_seconds(m.clock)),
                                   QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    deadline = time.monotonic() + wall_limit
    while time.monotonic() < deadline and not (seen and seen[-1] - seen[0] >= seconds):
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_subscription(sub)


class _AutopilotWatch:
    """The autopilot's /diagnostics during the mission, as the ground station sees them. The mission executor
    abandons a mission whose references the autopilot refuses (mission/autopilot_watch.py) after
    ``REFUSED_FOR``; `fly` gives up waiting for its result after three times that, should the executor itself be
    unable to (frozen, starved of CPU)."""

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray

        from cinecopter_ros.ros.qos import STREAM

        self.last = None
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on, STREAM)

    def _on(self, msg) -> None:
        for status in msg.status:
            if status.name == AUTOPILOT_STATUS:
                self.last = (status, msg.header.stamp)  # parsed only when checked (about once a second)

    def stuck(self) -> str | None:
        from cinecopter_ros.ros.stamps import stamp_seconds

        if self.last is None:
            return None
        status, stamp = self.last
        return refused_references({kv.key: kv.value for kv in status.values}, stamp_seconds(stamp), float("-inf"),
                                  3.0 * REFUSED_FOR)


def _print_summary(outcome: FlightOutcome) -> None:
    s = outcome.summary
    print(f"plan {outcome.plan_id or '?'} ({outcome.plan}) on {outcome.drone}, backend {outcome.backend}: "
          f"{outcome.message or ''}")
    if s:
        wall = outcome.mission_wall_s if outcome.mission_wall_s is not None else outcome.wall_time_s
        print(f"  trajectory {s['trajectory_duration_s']:.2f} s, flown in {s['flight_sim_time_s']:.2f} s of simulation "
              f"time ({wall:.1f} s wall: {outcome.real_time_factor:.1f}x real time)")
        print(f"  max position error {s['max_position_error_m']:.3f} m ({s['tracked']} vs reference), max thrust-direction "
              f"error {s['max_thrust_direction_error_rad']:.3f} rad, max ground angle {s['max_ground_angle_deg']:.1f} deg")
        print(f"  of which: estimate error max {s['max_estimate_error_m']:.3f} m (mean {s['mean_estimate_error_m']:.3f}), "
              f"control error max {s['max_control_error_m']:.3f} m (estimate vs reference)")
        if "max_camera_rate_deg_s" in s:
            print(f"  flown camera (/camera/pose): max rate {s['max_camera_rate_deg_s']:.1f} deg/s, max angular "
                  f"acceleration {s['max_camera_acceleration_deg_s2']:.0f} deg/s^2, framing on POI legs rms "
                  f"{s['poi_framing_rms_deg']:.2f} deg, max {s['poi_framing_max_deg']:.2f} deg")
    elif outcome.summary_error:
        print(f"  no summary: {outcome.summary_error}")
    print(f"  bag: {outcome.bag}")
