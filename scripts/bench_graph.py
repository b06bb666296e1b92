#!/usr/bin/env python3
"""How fast the whole graph flies: `cinecopter fly` with the real-time factor unbounded (lockstep), per plan.

Prints simulation time flown, wall time of the mission, their ratio (real-time factor) and the CPU each node used.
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
    args = ap.parse_args()
    extra = ["--no-camera"] if args.no_camera else []
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    print(f"{'plan':<16} {'traj s':>7} {'sim s':>7} {'wall s':>7} {'x real':>7}  CPU s per node")
    for plan in args.plans:
        d = fly(plan, extra)
        if "error" in d:
            print(f"{plan:<16} failed: {d['error']}")
            continue
        s, wall = d["summary"], d.get("mission_wall_s", d["wall_time_s"])
        cpu = ", ".join(f"{k} {v:.1f}" for k, v in d["node_cpu_s"].items() if v is not None)
        print(f"{plan:<16} {s['trajectory_duration_s']:7.1f} {s['mission_sim_time_s']:7.1f} {wall:7.1f} "
              f"{s['mission_sim_time_s'] / wall:7.2f}  {cpu}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
