#!/usr/bin/env python3
"""How fast the whole graph flies: `cinecopter fly` with the real-time factor unbounded (lockstep), per plan.

Prints the simulation time of the flight (first reference to the end of the trajectory), the wall time of the mission
(goal sent to result: a little longer), their ratio (real-time factor) and the CPU each node used (start-up included).
Beside it, flown in the same run (interleaved with the graph's flights, so both see the same machine), the same
plan through the reference loop (cinecopter_ros/flight_loop.py: the same core modules in one process, no ROS), and
the ratio of the two factors: how close the distributed graph comes to its own compute. Each mode of `--modes` is
flown in turn: ``separate`` (a process per node, the default graph) and ``composed`` (`fly --composed`: the 100 Hz
chain in one process).
Not a test: numbers depend on the machine and its load (the load average is printed with them).
"""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def fly(plan: str, extra: list[str], env: dict | None = None) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-m", "cinecopter_ros.cli.main", "fly", str(ROOT / "config/plans" / plan),
                              "--bag", f"{tmp}/b.mcap", "--json", *extra], cwd=ROOT, capture_output=True, text=True,
                             env=env)
        if out.returncode != 0:
            return {"error": out.stderr.strip().splitlines()[-1] if out.stderr.strip() else f"exit {out.returncode}"}
        return json.loads(out.stdout)


def loop(plan: str) -> dict:
    """The plan through the reference loop, planned offline with the graph's default backend."""
    from cinecopter_ros.camera.controller import CameraControlConfig
    from cinecopter_ros.flight_loop import fly_loop
    from cinecopter_ros.flightplan.accepted import AcceptedPlan
    from cinecopter_ros.flightplan.api import parse_and_validate
    from cinecopter_ros.planning.backends import plan_with
    from cinecopter_ros.profiles import load_profile

    r = parse_and_validate((ROOT / "config/plans" / plan).read_text())
    traj = plan_with("bspline", r.prepared).trajectory
    run = fly_loop(AcceptedPlan("plan-0001", r.plan, r.prepared, r.drone), traj, load_profile(r.drone),
                   CameraControlConfig.from_yaml(ROOT / "config" / "camera_mpc.yaml"))
    return {"real_time_factor": run.real_time_factor, "sim_s": run.sim_time, "wall_s": run.wall_time,
            "cpu_s": run.cpu_time, "succeeded": run.succeeded, "per_period_s": run.per_period_s}


#: Simulator.step (ms, fused sensing and mismatch) on the slow 2-core machine the on-board goal is set for.
REFERENCE_STEP_MS = 0.87
ONBOARD = ("mission_executor", "camera_controller", "attitude_fusion")


def onboard_row(plan: str, mode: str, step_ms: float) -> dict:
    """One flight at real time: each process's CPU from goal to result over that wall time, and the late periods
    (composed: the chain's one process, simulator included); ``step_ms``: this machine's Simulator.step."""
    d = fly(plan, ["--real-time-factor", "1"] + (["--composed"] if mode == "composed" else []))
    cpu = d.get("node_cpu_flight_s", {})
    return _real_time_row(plan, mode, d, step_ms, [n for n in ONBOARD if n in cpu] +
                          sorted(n for n in cpu if n not in ONBOARD))


def _real_time_row(plan: str, mode: str, d: dict, step_ms: float, names: list[str]) -> dict:
    """The row of a flight at real time (``fly --json``'s ``d``): CPU of the processes ``names`` from goal to
    result over that wall time, in % of one core, and the late periods."""
    if "error" in d:
        return {"plan": plan, "mode": mode, "error": d["error"]}
    wall, cpu = d["mission_wall_s"], d.get("node_cpu_flight_s", {})
    return {"plan": plan, "mode": mode, "mission_wall_s": wall, "late_periods": d["summary"].get("late_periods"),
            "cpu_percent": {n: 100.0 * cpu[n] / wall for n in names if n in cpu}, "simulator_step_ms": step_ms,
            "scale": max(1.0, REFERENCE_STEP_MS / step_ms)}


def floor_row(plan: str, step_ms: float) -> dict:
    """One more flight at real time (a process per node) with, beside it, two floor relays per on-board node
    (scripts/floor_relay.py: its streams and publications, no computation; one decodes and builds messages as the
    nodes do, one is bare: nothing decoded, bytes serialized once) and two sinks reading the relays: each node's CPU
    next to its floors', in % of one core. The relays' subscriptions add two readers to each stream they take, so
    the nodes publish a little more than in the row without them."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(random.SystemRandom().randint(101, 200)))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    script = [sys.executable, str(ROOT / "scripts" / "floor_relay.py")]
    kinds = {"floor": [], "bare floor": ["--bare"]}
    with tempfile.TemporaryDirectory() as tmp:
        procs = [subprocess.Popen(script + ["sink"], env=env, cwd=ROOT) for _ in range(2)]
        procs += [subprocess.Popen(script + [role, f"{tmp}/{role}.{i}.json", *flag], env=env, cwd=ROOT)
                  for role in ONBOARD for i, flag in enumerate(kinds.values())]
        time.sleep(3.0)  # discovered before the flight's streams start
        d = fly(plan, ["--real-time-factor", "1"], env)
        for p in procs:
            p.send_signal(signal.SIGINT)
        for p in procs:
            p.wait(timeout=30)
        floors = {kind: {} for kind in kinds}
        for role in ONBOARD:
            for i, kind in enumerate(kinds):
                path = Path(tmp) / f"{role}.{i}.json"
                if path.exists():
                    f = json.loads(path.read_text())
                    if f["wall_s"] > 0:
                        floors[kind][role] = {"percent": 100.0 * f["cpu_s"] / f["wall_s"], "messages": f["messages"]}
    row = _real_time_row(plan, "floors", d, step_ms, list(ONBOARD))
    return row if "error" in row else {**row, "floors": floors}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plans", nargs="+", default=["example1.yaml", "benchmark2.yaml"])
    ap.add_argument("--no-camera", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="flights per plan; the row shows the median real-time factor")
    ap.add_argument("--json", action="store_true", help="one JSON document instead of the table")
    ap.add_argument("--modes", nargs="+", choices=["separate", "composed"], default=["separate", "composed"],
                    help="graphs to fly side by side: a process per node, and the 100 Hz chain composed in one")
    ap.add_argument("--onboard", action="store_true",
                    help="also fly each plan once at real time: CPU per node, in %% of one core, and late periods")
    ap.add_argument("--floor", action="store_true",
                    help="with --onboard: one more flight at real time beside floor relays (scripts/floor_relay.py), "
                         "each on-board node's CPU next to the rclpy floor of its streams, decoded as the nodes "
                         "decode them and bare")
    args = ap.parse_args()
    extra = ["--no-camera"] if args.no_camera else []
    load_before = os.getloadavg()[0]
    rows = []
    for plan in args.plans:
        runs, loops = {m: [] for m in args.modes}, []
        for _ in range(max(1, args.repeat)):  # interleaved: a load change hits every mode and the loop
            for mode in args.modes:
                runs[mode].append(fly(plan, extra + (["--composed"] if mode == "composed" else [])))
            loops.append(loop(plan))
        factor = lambda d: d["real_time_factor"]  # noqa: E731
        loops.sort(key=factor)
        lp = loops[len(loops) // 2]
        for mode in args.modes:
            failed = [d for d in runs[mode] if "error" in d]
            if failed:
                rows.append({"plan": plan, "mode": mode, "error": failed[0]["error"]})
                continue
            flights = sorted(runs[mode], key=factor)
            d = flights[len(flights) // 2]
            rows.append({"plan": plan, "mode": mode, "trajectory_s": d["summary"]["trajectory_duration_s"],
                         "sim_s": d["summary"]["flight_sim_time_s"],
                         "wall_s": d.get("mission_wall_s", d["wall_time_s"]),
                         "graph_real_time_factor": factor(d), "graph_factors": [factor(r) for r in flights],
                         "loop_real_time_factor": factor(lp), "loop_factors": [factor(r) for r in loops],
                         "ratio": factor(d) / factor(lp), "node_cpu_s": d["node_cpu_s"]})
    onboard = []
    for plan in args.plans if args.onboard else []:
        step_ms = loop(plan)["per_period_s"]["simulator"] * 1e3  # once per plan, for every mode's row
        onboard += [onboard_row(plan, mode, step_ms) for mode in args.modes]
        if args.floor:
            onboard.append(floor_row(plan, step_ms))
    doc = {"load_average_before": load_before, "load_average_after": os.getloadavg()[0], "cores": os.cpu_count(),
           "repeat": args.repeat, "camera": not args.no_camera, "plans": rows, "onboard": onboard}
    if args.json:
        print(json.dumps(doc, indent=1))
        return 0
    print(f"load average before: {load_before:.2f} ({os.cpu_count()} cores)")
    print(f"median of {args.repeat} flights per plan (all factors in brackets); loop = the same chain in one process")
    print(f"{'plan':<16} {'mode':<9} {'traj s':>7} {'sim s':>7} {'wall s':>7} {'graph x':>8} {'loop x':>7} "
          f"{'ratio':>6}  CPU s per process")
    for row in rows:
        if "error" in row:
            print(f"{row['plan']:<16} {row['mode']:<9} failed: {row['error']}")
            continue
        cpu = ", ".join(f"{k} {v:.1f}" for k, v in row["node_cpu_s"].items() if v is not None)
        print(f"{row['plan']:<16} {row['mode']:<9} {row['trajectory_s']:7.1f} {row['sim_s']:7.1f} {row['wall_s']:7.1f} "
              f"{row['graph_real_time_factor']:8.2f} {row['loop_real_time_factor']:7.2f} {row['ratio']:6.2f}  {cpu}  "
              f"[graph {', '.join(f'{x:.2f}' for x in row['graph_factors'])}; "
              f"loop {', '.join(f'{x:.2f}' for x in row['loop_factors'])}]")
    if onboard:
        print(f"\non board, at real time (--real-time-factor 1): CPU per second of flight, % of one core; scaled = "
              f"on a machine whose Simulator.step takes {REFERENCE_STEP_MS} ms (ours: the loop's simulator stage)")
        print(f"{'plan':<16} {'mode':<10} {'process':<18} {'CPU %':>6} {'scaled %':>9}  late periods")
        for row in onboard:
            if "error" in row:
                print(f"{row['plan']:<16} {row['mode']:<10} failed: {row['error']}")
                continue
            for i, (name, pct) in enumerate(row["cpu_percent"].items()):
                late = f"{row['late_periods']} (simulator step {row['simulator_step_ms']:.3f} ms)" if i == 0 else ""
                print(f"{row['plan'] if i == 0 else '':<16} {row['mode'] if i == 0 else '':<10} {name:<18} "
                      f"{pct:6.2f} {pct * row['scale']:9.2f}  {late}")
                for kind, floors in row.get("floors", {}).items():
                    if name in floors:
                        f = floors[name]["percent"]
                        print(f"{'':<16} {'':<10} {'  its ' + kind:<18} {f:6.2f} {f * row['scale']:9.2f}  "
                              f"node / floor {pct / f:.2f} ({floors[name]['messages']} driving messages)")
    print(f"load average after: {doc['load_average_after']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
