"""Chaos flights: `cinecopter fly` on the example plans while a random node dies and comes back.

Each flight (seeded): `cinecopter fly PLAN --bag B --json` runs the whole graph; this harness, a second ROS client on
the same domain, SIGKILLs one node (any but the simulator and the recorder, which is the instrument) at a random
trajectory time, restarts it after a random delay with its exact command line and environment, and meanwhile sends
random /flight_plan/submit requests (example plans, garbage, activate or not) and /mission/execute goals. The
properties are then checked from the bag:
* the drone never leaves the corridor of the leg it flies by more than 0.5 m (hold legs: 0.5 m from the point);
* it never descends below 0.5 m;
* after the reference stream stops, the autopilot's hover failsafe engages within 0.5 s of simulation time
  (measured to the next /diagnostics sample: 0.1 s resolution);
* the mission succeeds or ends with a clear result (fly's exit code and message);
* the restarted node rejoins: the planner republishes the active plan's trajectory, the server the active plan,
  the camera controller its references without a jump (angle to the flown camera orientation at resumption), the
  executor serves /mission/execute again, the fusion republishes /attitude/reference.

Usage: python scripts/chaos_flights.py N [--seed S] [--real-time-factor R] [--out DIR] [--json]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from chaos_bag import (CORRIDOR_TOLERANCE_M, DIAGNOSTICS_PERIOD_S, HOVER_WITHIN_S,  # noqa: E402
                       MIN_ALTITUDE_M, check_flight)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from cinecopter_ros.nodes.forkserver import own_command  # noqa: E402

PLANS = ("example1", "panorama", "benchmark1")
FAULTS = ("kill", "freeze")
KILLABLE = ("flight_plan_server", "trajectory_planner", "mission_executor", "camera_controller", "attitude_fusion")


@dataclass
class Kill:
    node: str
    at_trajectory_time: float
    delay_s: float
    killed_sim_s: float = math.nan  # simulation time of the kill (latest reference stamp seen)
    restarted_sim_s: float = math.nan
    restarted: bool = False  # restarted, or resumed (a freeze)
    note: str = ""
    fault: str = "kill"  # "kill": SIGKILL, restarted after delay_s; "freeze": SIGSTOP for delay_s, then SIGCONT


@dataclass
class FlightResult:
    seed: int
    plan: str
    kill: Kill
    exit_code: int = -1
    message: str = ""
    second_client: dict = field(default_factory=dict)
    figures: dict = field(default_factory=dict)
    violations: list = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def outcome(self) -> str:
        return {0: "succeeded", 4: "ended: mission failed/aborted", 3: "ended: no trajectory",
                5: "ended: graph unreachable", 1: "ended: plan invalid"}.get(self.exit_code, f"exit {self.exit_code}")


# ------------------------------------------------------------------------------------------ node processes
def _pid(run_dir: Path, name: str) -> int | None:
    try:
        pid = int((run_dir / f"{name}.pid").read_text().strip())
        os.kill(pid, 0)
        return pid
    except (OSError, ValueError):
        return None


def _not_running(name: str, fly: subprocess.Popen) -> str:
    """Why the fault could not be applied: fly had already ended (it stops every node), or the node alone is gone."""
    code = fly.poll()
    return f"{name} not running" if code is None else f"fly had ended before the fault (exit {code})"


def _process_snapshot(pid: int) -> tuple[list[str], dict, str]:
    """The command line, environment and working directory of a running process, to restart it identically."""
    cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")[:-1]
    env_items = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
    env = dict(item.decode(errors="replace").split("=", 1) for item in env_items if b"=" in item)
    return [c.decode() for c in cmd], env, os.readlink(f"/proc/{pid}/cwd")


class Restarter:
    """Kills a node of fly's graph and starts the same process again; tracks what it started."""

    def __init__(self, run_dir: Path):
        self.run_dir = run_dir
        self.started: list[subprocess.Popen] = []

    def kill_and_restart(self, name: str, delay_s: float, fly: subprocess.Popen) -> str:
        pid = _pid(self.run_dir, name)
        if pid is None:
            return _not_running(name, fly)
        cmd, env, cwd = _process_snapshot(pid)
        cmd = own_command(cmd, name)  # a node forked from a fork server restarts in an interpreter of its own
        try:
            os.killpg(pid, signal.SIGKILL)  # fly starts every node in its own session
        except ProcessLookupError:
            return f"{name} exited before the kill"
        time.sleep(delay_s)
        if fly.poll() is not None:
            return "fly had ended: not restarted"
        with open(self.run_dir / f"{name}.log", "ab") as log:
            log.write(b"\n--- chaos: killed with SIGKILL and restarted ---\n")
            proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, env=env,
                                    cwd=cwd, start_new_session=True)
        self.started.append(proc)
        (self.run_dir / f"{name}.pid").write_text(f"{proc.pid}\n")
        return ""

    def freeze(self, name: str, seconds: float, fly: subprocess.Popen) -> str:
        """Stop the node's processes for ``seconds`` (a stall: swapped out, a debugger, a slow disk), then let them
        go on where they were, their sockets' queues full of what they missed."""
        pid = _pid(self.run_dir, name)
        if pid is None:
            return _not_running(name, fly)
        try:
            os.killpg(pid, signal.SIGSTOP)
        except ProcessLookupError:
            return f"{name} exited before the freeze"
        time.sleep(seconds)
        os.killpg(pid, signal.SIGCONT)
        return "" if fly.poll() is None else "fly had ended during the freeze"

    def cleanup(self) -> None:
        """Stop what this harness started if fly did not (it stops nodes by their PID files)."""
        for proc in self.started:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                    proc.wait(10)
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    try:
                        os.killpg(proc.pid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass
                    proc.wait(5)


# -------------------------------------------------------------------------------------------- the client
class ChaosClient:
    """The harness' ROS side: follows the reference stream (trajectory and sim time) and plays the second client."""

    def __init__(self, rng: random.Random):
        import rclpy
        from rclpy.action import ActionClient
        from rclpy.executors import SingleThreadedExecutor

        from cinecopter_msgs.action import ExecuteMission
        from cinecopter_msgs.msg import FlatSetpoint
        from cinecopter_msgs.srv import SubmitFlightPlan
        from cinecopter_ros.ros.qos import STREAM

        self.rng = rng
        self.context = rclpy.Context()
        rclpy.init(context=self.context, args=[])
        self.node = rclpy.create_node("chaos_client", context=self.context, start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.trajectory_time = -1.0
        self.sim_time = math.nan
        self.node.create_subscription(FlatSetpoint, "/mission/flat_setpoint", self._on_setpoint, STREAM)
        self.submit = self.node.create_client(SubmitFlightPlan, "/flight_plan/submit")
        self.action = ActionClient(self.node, ExecuteMission, "/mission/execute")
        self.SubmitFlightPlan, self.ExecuteMission = SubmitFlightPlan, ExecuteMission
        self.calls = {"submit_sent": 0, "submit_accepted": 0, "submit_rejected": 0, "submit_unanswered": 0,
                      "execute_sent": 0, "execute_rejected": 0, "execute_accepted": 0, "execute_unanswered": 0}
        self.pending: list = []
        self.plans = {name: (ROOT / "config" / "plans" / f"{name}.yaml").read_text() for name in PLANS}

    def _on_setpoint(self, msg) -> None:
        self.trajectory_time = msg.trajectory_time
        self.sim_time = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
            self._collect()

    def _collect(self) -> None:
        still = []
        for kind, future, sent in self.pending:
            if future.done():
                res = future.result()
                if kind == "submit":
                    self.calls["submit_accepted" if res.accepted else "submit_rejected"] += 1
                    assert res.accepted or res.errors, "a rejected plan must say why"
                else:
                    self.calls["execute_accepted" if res.accepted else "execute_rejected"] += 1
                    if res.accepted:  # a mission started by the second client: leave it to end on its own
                        pass
            elif time.monotonic() - sent > 10.0:
                self.calls[f"{kind}_unanswered"] += 1
            else:
                still.append((kind, future, sent))
        self.pending = still

    def act(self) -> None:
        """One random call from the second client (never waits for the answer)."""
        if self.rng.random() < 0.6:
            if not self.submit.service_is_ready():
                self.calls["submit_unanswered"] += 1
                return
            choice = self.rng.random()
            if choice < 0.2:
                text = "format: cinecopter/flight-plan/v1\nname: [broken\n"
            elif choice < 0.35:
                text = self.plans[self.rng.choice(PLANS)].replace("speed: 2.0", "speed: .nan", 1)
            else:
                text = self.plans[self.rng.choice(PLANS)]
            # activating another plan mid-flight is allowed: it takes effect for the next mission (§2)
            req = self.SubmitFlightPlan.Request(plan_text=text, activate=self.rng.random() < 0.3)
            self.pending.append(("submit", self.submit.call_async(req), time.monotonic()))
            self.calls["submit_sent"] += 1
        else:
            if not self.action.server_is_ready():
                self.calls["execute_unanswered"] += 1
                return
            goal = self.ExecuteMission.Goal(plan_id=self.rng.choice(["", "plan-0001", "plan-9999"]))
            self.pending.append(("execute", self.action.send_goal_async(goal), time.monotonic()))
            self.calls["execute_sent"] += 1

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


# ------------------------------------------------------------------------------------------------ flights
def expected_duration(plan: str) -> float:
    """Trajectory duration of the plan (offline, the same planner as the node), to place the kill instant."""
    from cinecopter_ros.flightplan.api import parse_and_validate
    from cinecopter_ros.planning.planner import duration_lower_bound

    result = parse_and_validate((ROOT / "config" / "plans" / f"{plan}.yaml").read_text())
    return duration_lower_bound(result.prepared)


def fly_one(seed: int, out_dir: Path, real_time_factor: float = 1.0, timeout: float = 300.0,
            node: str | None = None, plan: str | None = None, fault: str = "kill") -> FlightResult:
    """One chaos flight; ``fault``: "kill", "freeze" or "mixed" (a third of the seeds freeze, drawn apart so
    that a seed's plan, victim, instant and second client are the same whatever the fault)."""
    rng = random.Random(seed)
    plan = plan or rng.choice(PLANS)
    victim = node or rng.choice(KILLABLE)
    if fault == "mixed":
        fault = "freeze" if random.Random(seed * 7919 + 1).random() < 1 / 3 else "kill"
    if fault not in FAULTS:
        raise ValueError(f"fault: expected one of {', '.join(FAULTS)} or mixed, got {fault!r}")
    # in the first half of the flight, so that the restarted node has time to rejoin before the mission ends
    kill = Kill(victim, at_trajectory_time=rng.uniform(0.5, 0.5 * expected_duration(plan)),
                delay_s=rng.uniform(0.2, 3.0), fault=fault)
    result = FlightResult(seed, plan, kill)
    flight_dir = out_dir / f"flight-{seed:04d}"
    flight_dir.mkdir(parents=True, exist_ok=True)
    bag, run_dir = flight_dir / "flight.mcap", flight_dir / "run"
    env = dict(os.environ, ROS_DOMAIN_ID=str(101 + (seed * 37 + os.getpid()) % 99),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    started = time.monotonic()
    fly = subprocess.Popen([sys.executable, "-m", "cinecopter_ros.cli.main", "fly",
                            str(ROOT / "config" / "plans" / f"{plan}.yaml"), "--bag", str(bag), "--run-dir",
                            str(run_dir), "--json", "--seed", str(seed), "--real-time-factor", str(real_time_factor),
                            "--timeout", str(timeout)], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                           stderr=open(flight_dir / "fly.stderr", "wb"))
    restarter = Restarter(run_dir)
    client = ChaosClient(rng)
    next_call = time.monotonic() + rng.expovariate(1 / 2.0)
    try:
        while fly.poll() is None and time.monotonic() - started < timeout + 60:
            client.spin(0.05)
            if client.trajectory_time >= 0 and time.monotonic() >= next_call:
                client.act()
                next_call = time.monotonic() + rng.expovariate(1 / 2.0)
            if not kill.restarted and not kill.note and client.trajectory_time >= kill.at_trajectory_time:
                kill.killed_sim_s = client.sim_time
                # the restart waits in a thread so that this client keeps spinning (and calling) meanwhile
                box: dict = {}
                act = restarter.freeze if kill.fault == "freeze" else restarter.kill_and_restart
                worker = threading.Thread(target=lambda: box.update(note=act(victim, kill.delay_s, fly)))
                worker.start()
                while worker.is_alive():
                    client.spin(0.05)
                kill.note = box.get("note", "")
                kill.restarted = not kill.note
                kill.restarted_sim_s = client.sim_time
                if kill.restarted and victim == "mission_executor":
                    kill.note = "rejoined" if client.action.wait_for_server(timeout_sec=20.0) else "action not served"
        stdout = fly.communicate(timeout=120)[0]
    finally:
        if fly.poll() is None:
            fly.kill()
            fly.wait()
        client.close()
        restarter.cleanup()
    result.wall_s = time.monotonic() - started
    result.exit_code = fly.returncode
    try:
        doc = json.loads(stdout.decode().strip().splitlines()[-1])
        result.message = doc.get("message", "")
    except (ValueError, IndexError):
        result.message = "fly printed no JSON"
    result.second_client = dict(client.calls)
    if not kill.restarted and not kill.note:
        kill.note = "the flight ended before the kill instant"
    if bag.exists():
        log = (run_dir / f"{victim}.log").read_text(errors="replace").rsplit("--- chaos:", 1)[-1]
        restarted = kill.restarted and kill.fault == "kill"
        result.figures, result.violations = check_flight(bag, kill, log if restarted else "")
    else:
        result.violations.append("no bag")
    if result.exit_code not in (0, 4) or not result.message:
        result.violations.append(f"unclear mission result: exit {result.exit_code}, {result.message!r}")
    return result


def table(results: list[FlightResult]) -> str:
    lines = [f"{len(results)} flights; faults per node:"]
    for name in KILLABLE:
        mine = [r for r in results if r.kill.node == name]
        if mine:
            rejoined = sum(1 for r in mine if r.figures.get("rejoined"))
            observed = sum(1 for r in mine if r.figures.get("rejoined") is not None)
            frozen = sum(1 for r in mine if r.kill.fault == "freeze")
            lines.append(f"  {name:<20} {len(mine) - frozen:>3} kills, {frozen:>3} freezes, restarted or resumed "
                         f"{sum(r.kill.restarted for r in mine):>3}, rejoin observed {observed:>3}, "
                         f"rejoined {rejoined:>3}")
    outcomes: dict = {}
    for r in results:
        outcomes[r.outcome] = outcomes.get(r.outcome, 0) + 1
    lines.append("outcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(outcomes.items())))

    def worst(key, fn=max, fault=None):
        vals = [r.figures[key] for r in results if isinstance(r.figures.get(key), (int, float))
                and math.isfinite(r.figures[key]) and fault in (None, r.kill.fault)]
        return fn(vals) if vals else float("nan")

    lines.append(f"worst corridor excess {worst('corridor_excess_m'):.3f} m (limit {CORRIDOR_TOLERANCE_M}), "
                 f"lowest altitude {worst('min_altitude_m', min):.3f} m (limit {MIN_ALTITUDE_M}), "
                 f"slowest hover failsafe {worst('hover_after_s'):.3f} s (limit {HOVER_WITHIN_S} s + one "
                 f"autopilot step; {DIAGNOSTICS_PERIOD_S} s resolution in bags without the failsafe's own times), "
                 f"largest camera jump at a restart's first reference "
                 f"{worst('camera_jump_deg', fault='kill'):.2f} deg (a frozen controller resumes from where it was, "
                 f"the gimbal rejoins it), fastest flown camera around a camera controller's fault "
                 f"{worst('camera_rate_at_rejoin_deg_s'):.1f} deg/s (limit 20)")
    calls: dict = {}
    for r in results:
        for k, v in r.second_client.items():
            calls[k] = calls.get(k, 0) + v
    lines.append("second client: " + ", ".join(f"{k} {v}" for k, v in calls.items()))
    bad = [r for r in results if r.violations]
    lines.append(f"flights with a violated property: {len(bad)}")
    for r in bad:
        lines.append(f"  seed {r.seed} ({r.plan}, {r.kill.node}): {'; '.join(r.violations)}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("flights", type=int, nargs="?", default=100)
    ap.add_argument("--table-from", type=Path, default=None, help="print the table of a --json file and exit")
    ap.add_argument("--seed", type=int, default=1, help="first seed (flight k uses seed + k)")
    ap.add_argument("--real-time-factor", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=None, help="bags and logs (default: a temporary directory)")
    ap.add_argument("--json", type=Path, default=None, help="write every flight's figures to this file")
    ap.add_argument("--node", choices=KILLABLE, default=None, help="always kill this node (default: a random one)")
    ap.add_argument("--fault", choices=FAULTS + ("mixed",), default="kill",
                    help="kill and restart the node, freeze it (SIGSTOP, then SIGCONT), or a third of them frozen")
    args = ap.parse_args(argv)
    if args.table_from:
        docs = json.loads(args.table_from.read_text())
        print(table([FlightResult(**{**d, "kill": Kill(**d["kill"])}) for d in docs]))
        return 0
    out = args.out or Path(tempfile.mkdtemp(prefix="chaos-"))
    print(f"chaos flights in {out} (load average {os.getloadavg()[0]:.1f})", flush=True)
    results = []
    for k in range(args.flights):
        r = fly_one(args.seed + k, out, args.real_time_factor, node=args.node, fault=args.fault)
        results.append(r)
        verb = "froze" if r.kill.fault == "freeze" else "killed"
        print(f"[{k + 1}/{args.flights}] seed {r.seed} {r.plan}: {verb} {r.kill.node} at t={r.kill.at_trajectory_time:.1f} s "
              f"(+{r.kill.delay_s:.1f} s, {r.kill.note or 'restarted'}) -> {r.outcome}: {r.message[:70]}; "
              f"{', '.join(f'{k2} {v:.3g}' for k2, v in r.figures.items() if isinstance(v, float))}"
              + (f"; VIOLATIONS: {r.violations}" if r.violations else ""), flush=True)
        if args.json:
            args.json.write_text(json.dumps([{**vars(x), "kill": vars(x.kill)} for x in results], indent=1,
                                            default=str))
    print()
    print(table(results))
    return 1 if any(r.violations for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
