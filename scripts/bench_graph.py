#!/usr/bin/env python3
"""How fast the whole graph flies: `cinecopter fly` with the real-time factor unbounded (lockstep), per plan.

Prints the simulation time of the flight (first reference to the end of the trajectory), the wall time of the mission
(goal sent to result: a little longer), their ratio (real-time factor) and the CPU each node used (start-up included).
Not a test: numbers depend on the machine and its load (the load average is printed with them).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def fly(plan: str, extra: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-m", "cinecopter_ros.cli.main", "fly", str(ROOT / "config/plans" / plan),
                              "--bag", f"{tmp}/b.mcap", "--json", *extra], cwd=ROOT, capture_output=True, text=True)
        if out.returncode != 0:
            return {"error": out.stderr.strip().splitlines()[-1] if out.stderr.strip() else f"exit {out.returncode}"}
        return json.loads(out.stdout)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plans", nargs="+", default=["example1.yaml", "benchmark2.yaml"])
    ap.add_argument("--no-camera", action="store_true")
    ap.add_argument("--repeat", type=int, default=3, help="flights per plan; the row shows the median real-time factor")
    args = ap.parse_args()
    extra = ["--no-camera"] if args.no_camera else []
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    print(f"median of {args.repeat} flights per plan (all factors in brackets)")
    print(f"{'plan':<16} {'traj s':>7} {'sim s':>7} {'wall s':>7} {'x real':>7}  CPU s per node")
    for plan in args.plans:
        runs = [fly(plan, extra) for _ in range(max(1, args.repeat))]
        failed = [d for d in runs if "error" in d]
        if failed:
            print(f"{plan:<16} failed: {failed[0]['error']}")
            continue
        factor = lambda d: d["real_time_factor"]  # noqa: E731
        runs.sort(key=factor)
        d = runs[len(runs) // 2]
        s, wall = d["summary"], d.get("mission_wall_s", d["wall_time_s"])
        cpu = ", ".join(f"{k} {v:.1f}" for k, v in d["node_cpu_s"].items() if v is not None)
        print(f"{plan:<16} {s['trajectory_duration_s']:7.1f} {s['flight_sim_time_s']:7.1f} {wall:7.1f} "
              f"{factor(d):7.2f}  {cpu}  [{', '.join(f'{factor(r):.2f}' for r in runs)}]")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
