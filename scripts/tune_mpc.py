#!/usr/bin/env python3
"""PSO tuning of the heading MPC (thesis §5.3.5, (5.28)-(5.29), undershoot penalty sign fixed) on a ramp (Fig. 5.5).

Usage: PYTHONPATH=. .venv/bin/python scripts/tune_mpc.py [--drone bebop2] [--particles 24] [--iterations 30]
       [--horizons 10x3,10x5,15x4,20x5] [--out config/camera_mpc.yaml]
For each (h_p, h_u) a particle swarm searches the four weights (log10 space); the lowest cost wins. The tuned
weights and horizons are written with the other NMFC settings into the YAML file the camera controller node reads
(parameter `mpc_config`, default config/camera_mpc.yaml), with a table of the costs per horizon pair.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import yaml

from cinecopter_ros.camera.tuning import RampScenario, simulate_scenario, tune
from cinecopter_ros.camera.virtual_model import identify_from_profile
from cinecopter_ros.profiles import load_profile

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drone", default="bebop2")
    ap.add_argument("--particles", type=int, default=24)
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--horizons", default="10x3,10x5,15x4,20x5", help="h_p x h_u pairs, comma separated")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "config" / "camera_mpc.yaml"))
    a = ap.parse_args(argv)
    try:
        horizons = [tuple(int(x) for x in h.lower().split("x")) for h in a.horizons.split(",")]
        if any(len(h) != 2 or not 1 <= h[1] <= h[0] for h in horizons):
            raise ValueError
    except ValueError:
        print(f"--horizons: expected pairs like 10x3,15x4 with 1 <= h_u <= h_p, got {a.horizons!r}", file=sys.stderr)
        return 2
    profile = load_profile(a.drone)
    model = identify_from_profile(profile)
    scenario = RampScenario()
    print(f"virtual model ({a.drone}): {model.to_dict()}", file=sys.stderr)
    t0 = time.perf_counter()
    best, table = tune(model, scenario, horizons, a.particles, a.iterations, a.seed,
                       log=lambda s: print(s, file=sys.stderr))
    elapsed = time.perf_counter() - t0
    res = simulate_scenario(model, best, scenario)
    psi, ideal = res["heading"], res["ideal"]
    report = {
        "drone": a.drone, "scenario": f"ramp {math.degrees(scenario.amplitude):.0f} deg at "
        f"{math.degrees(scenario.rate):.0f} deg/s, template +-{math.degrees(scenario.template):.1f} deg",
        "cost": {k: float(v) for k, v in res["cost"].items()},
        "max_error_to_ideal_deg": float(np.degrees(np.abs(psi - ideal).max())),
        "overshoot_deg": float(np.degrees(max(0.0, psi.max() - scenario.amplitude))),
        "undershoot_deg": float(np.degrees(max(0.0, -psi.min()))),
        "max_rate_deg_s": float(np.degrees(np.abs(res["yaw_rate"]).max())),
        "per_horizon": {f"{hp}x{hu}": float(f) for (hp, hu), (f, _) in table.items()},
        "pso": {"particles": a.particles, "iterations": a.iterations, "seed": a.seed, "seconds": round(elapsed, 1)},
    }
    doc = {"weights": best.to_dict(), "T_mpc": 0.1, "control_period": 0.01, "u_max": 3.0, "hold": "foh",
           "solver": "auto", "rate_reference": "zero", "smoothing_sigma": scenario.sigma, "rate_margin": 0.9,
           "tuning": report}
    header = ("# Heading MPC settings of the camera controller (thesis §5.3), written by scripts/tune_mpc.py.\n"
              "# weights: h_p, h_u and mu_psi, mu_r, mu_rdot, mu_du of (5.17)-(5.18), tuned by PSO (5.28)-(5.29).\n"
              "# T_mpc, control_period (s); u_max (rad/s^2) bound (5.19); hold foh|zoh; solver auto|explicit|osqp;\n"
              "# smoothing_sigma (s): non-causal low-pass of pitch/roll/zoom; rate_margin: fraction of the camera\n"
              "# rate the references are limited to. `tuning` is the report of the run (informative).\n")
    Path(a.out).write_text(header + yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    print(f"best {best.to_dict()} J={res['cost']['total']:.6g} -> {a.out} ({elapsed:.1f} s)", file=sys.stderr)
    print(yaml.safe_dump(report, sort_keys=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
