#!/usr/bin/env python3
"""Benchmark of the minimum-time B-spline planner (thesis ch. 4). Prints tables; not a test.

Per example plan (config/plans/*.yaml through cinecopter_ros.flightplan, or built-in equivalents when the files or
the parser are missing): solve time (median of 5 after one warm-up that builds the cached NLP; the first call is
shown too), IPOPT iterations, duration, duration / lower bound, worst verifier margin. Then: the 100 m line with
more control points (the time-optimal motion is about 104.3 s), one waypoint-horizon step (N_w = 3) on the 9-piece
plan, and peers on the same plans:
* toppra: time-optimal parameterisation of *our* path (arc length) with the same speed ν_i and acceleration limit.
  The acceleration bound is applied per axis (|a_x|, |a_y|, |a_z| ≤ a_max), a relaxation of ‖a‖ ≤ a_max, and the
  speed bound exactly (a dummy 4th axis q4 = s carries ṡ ≤ ν_i); TOPP-RA ignores jerk and snap: a lower bound.
* minsnap-trajectories: minimum-snap polynomials (degree 7, C^3) through the waypoints (sphere centres), times
  proportional to d_i/ν_i, then stretched uniformly until speed ν_i, a, j, s all hold (sampled every 10 ms).

Lower bound of a plan: Σ max(0, d_i − r_{i−1} − r_i)/ν_i + Σ holds (spheres let the path cut corners).
Usage: PYTHONPATH=. .venv/bin/python scripts/bench_bspline.py [--repeat 5] [--plans DIR] [--no-peers]
"""
from __future__ import annotations

import argparse
import importlib.metadata as md
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cinecopter_ros.flightplan.prepared import Limits, PreparedLeg, PreparedPlan, PreparedWaypoint  # noqa: E402
from cinecopter_ros.planning import BSplineOptions, duration_lower_bound, plan_bspline  # noqa: E402

PLAN_NAMES = ["example1", "benchmark1", "benchmark2", "line100", "panorama", "longlegs"]


def make_prepared(points, types, radii, speeds, corridors, limits=Limits(), holds=None):
    holds = holds or [0.0] * len(speeds)
    wps = [PreparedWaypoint(np.asarray(p, float), t, float(r), i) for i, (p, t, r) in enumerate(zip(points, types, radii))]
    legs = [PreparedLeg(float(s), float(c), float(h), i + 1) for i, (s, c, h) in enumerate(zip(speeds, corridors, holds))]
    return PreparedPlan(wps, legs, limits)


def builtin_plans() -> dict:
    """Equivalent geometry when config/plans is not available."""
    return {
        "example1": make_prepared([[0, 0, 2], [12, 4, 4], [20, 12, 4], [30, 12, 4]], ["stop", "sphere", "sphere", "stop"],
                                  [0, 1, 1, 0], [2, 2, 2], [1, 1, 1]),
        "benchmark1": make_prepared([[0, 0, 5], [30, 10, 5], [50, 40, 5], [20, 60, 5]],
                                    ["stop", "lock", "sphere", "stop"], [0, 0, 2, 0], [2, 3, 1], [1, 1, 1]),
        "benchmark2": make_prepared([[0, 0, 3], [15, 5, 6], [30, 0, 10], [42, 12, 12], [50, 30, 12], [40, 50, 15],
                                     [20, 55, 15], [5, 45, 10], [0, 30, 8], [0, 15, 4]],
                                    ["stop", "lock", "sphere", "sphere", "lock", "sphere", "sphere", "lock", "sphere",
                                     "stop"], [0, 0, 1, 1, 0, 1.5, 1.5, 0, 1, 0],
                                    [2, 3, 3, 2.5, 4, 4, 3, 2, 1.5], [1, 1.5, 1, 1, 2, 2, 1.5, 1, 1]),
        "line100": make_prepared([[0, 0, 2], [100, 0, 2]], ["stop", "stop"], [0, 0], [1], [1]),
        # Not an example file: legs of 25-60 m, for the toppra comparison on long legs (always built in).
        "longlegs": make_prepared([[0, 0, 5], [40, 0, 8], [70, 30, 10], [70, 90, 12], [30, 110, 10], [0, 85, 6]],
                                  ["stop", "sphere", "lock", "sphere", "sphere", "stop"], [0, 2, 0, 2, 2, 0],
                                  [3, 4, 5, 3, 2.5], [2, 2, 3, 2, 2]),
        "panorama": make_prepared([[0, 0, 2], [15, 0, 2], [15, 0, 2], [15, 15, 5]], ["stop", "stop", "stop", "stop"],
                                  [0, 0, 0, 0], [1.5, 0, 1.3], [1, 0, 1], holds=[0, 30, 0]),
    }


def load_plans(plan_dir: Path) -> tuple[dict, str]:
    plans, source = {}, {}
    builtin = builtin_plans()
    try:
        from cinecopter_ros.flightplan.api import parse_and_validate
    except ImportError:
        parse_and_validate = None
    for name in PLAN_NAMES:
        path = plan_dir / f"{name}.yaml"
        if parse_and_validate is not None and path.exists():
            v = parse_and_validate(path.read_text())
            if v.valid:
                plans[name], source[name] = v.prepared, str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)
                continue
        plans[name], source[name] = builtin[name], "built-in"
    return plans, source


def timed(prepared, options, repeat):
    t = time.perf_counter()
    first = plan_bspline(prepared, options)
    first_t = time.perf_counter() - t
    times, res = [], first
    for _ in range(repeat):
        t = time.perf_counter()
        res = plan_bspline(prepared, options)
        times.append(time.perf_counter() - t)
    return res, statistics.median(times), first_t


def table(header, rows):
    widths = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(header)]
    line = "  ".join(str(h).ljust(w) for h, w in zip(header, widths))
    print(line)
    print("-" * len(line))
    for r in rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(r, widths)))
    print()


# -- peers ------------------------------------------------------------------------------------------------------------

def _version(pkg):
    try:
        return md.version(pkg)
    except md.PackageNotFoundError:
        return None


def _stop_chunks(traj, prepared):
    """Groups of consecutive non-hold pieces between stops (each flown rest to rest)."""
    chunks, cur = [], []
    for p in traj.pieces:
        if p.kind == "hold":
            if cur:
                chunks.append(cur)
            cur = []
            continue
        cur.append(p)
        if prepared.waypoints[p.segment].type == "stop":
            chunks.append(cur)
            cur = []
    if cur:
        chunks.append(cur)
    return chunks


def toppra_duration(traj, prepared):
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    toppra.setup_logging("CRITICAL") if hasattr(toppra, "setup_logging") else None
    a_max = prepared.limits.max_acceleration
    total = sum(l.hold for l in prepared.legs)
    for chunk in _stop_chunks(traj, prepared):
        t = np.concatenate([np.linspace(p.t0, p.t1, 800, endpoint=False) for p in chunk] + [[chunk[-1].t1]])
        pos = traj.evaluate(t, 0)
        seg = np.array([traj.segment_at(x) for x in t])
        sigma = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))))
        keep = np.concatenate(([True], np.diff(sigma) > 1e-6))
        sigma, pos, seg = sigma[keep], pos[keep], seg[keep]
        q = np.column_stack([pos, sigma])  # dummy axis q4 = s: its speed is ṡ = the flight speed
        path = toppra.SplineInterpolator(sigma, q)
        nu = np.array([prepared.legs[s - 1].speed for s in seg])

        def vlim(s, sigma=sigma, nu=nu):
            v = nu[min(np.searchsorted(sigma, s), len(nu) - 1)]
            return np.array([[-1e6, 1e6]] * 3 + [[-v, v]])
        pc_v = constraint.JointVelocityConstraintVarying(vlim)
        pc_a = constraint.JointAccelerationConstraint(np.array([[-a_max, a_max]] * 3 + [[-1e6, 1e6]]))
        inst = algo.TOPPRA([pc_v, pc_a], path, gridpoints=np.linspace(0, sigma[-1], 1500), parametrizer="ParametrizeConstAccel")
        jt = inst.compute_trajectory(0, 0)
        if jt is None:
            return None
        total += float(jt.duration)
    return total


def minsnap_duration(prepared):
    import minsnap_trajectories as ms

    W = prepared.positions
    lim = prepared.limits
    total = 0.0
    for a, b in prepared.subplans():
        legs = prepared.legs[a:b]
        if b == a + 1 and legs[0].hold > 0:
            total += legs[0].hold
            continue
        d = np.linalg.norm(np.diff(W[a:b + 1], axis=0), axis=1)
        times = np.concatenate(([0.0], np.cumsum(d / np.array([l.speed for l in legs]))))
        refs = []
        for j, i in enumerate(range(a, b + 1)):
            rest = dict(velocity=np.zeros(3), acceleration=np.zeros(3), jerk=np.zeros(3)) if j in (0, b - a) else {}
            refs.append(ms.Waypoint(time=float(times[j]), position=W[i], **rest))
        poly = ms.generate_trajectory(refs, degree=7, idx_minimized_orders=4, num_continuous_orders=4,
                                      algorithm="closed-form")
        ts = np.arange(0.0, times[-1], 0.01)
        der = ms.compute_trajectory_derivatives(poly, ts, 5)
        seg = np.clip(np.searchsorted(times, ts, side="right") - 1, 0, len(legs) - 1)
        c = 1.0
        speed = np.linalg.norm(der[1], axis=1)
        nu = np.array([l.speed for l in legs])[seg]
        c = max(c, float(np.max(speed / nu)))
        for order, bound in ((2, lim.max_acceleration), (3, lim.max_jerk), (4, lim.max_snap)):
            c = max(c, float(np.max(np.linalg.norm(der[order], axis=1)) / bound) ** (1.0 / order))
        total += c * times[-1]
    return total


# -- main -------------------------------------------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--plans", type=Path, default=ROOT / "config" / "plans")
    ap.add_argument("--no-peers", action="store_true")
    args = ap.parse_args(argv)
    plans, source = load_plans(args.plans)

    import casadi
    print(f"casadi {casadi.__version__} (IPOPT, MUMPS), numpy {np.__version__}; median of {args.repeat}; "
          f"first call includes building the NLP\n")

    variants = [("prism8", BSplineOptions()), ("prism16", BSplineOptions(n_corr=16)),
                ("cylinder", BSplineOptions(corridor_shape="cylinder")),
                ("prism8+m8", BSplineOptions(initialization="smooth"))]
    results = {}
    rows = []
    for name, prep in plans.items():
        lb = duration_lower_bound(prep)
        for vname, opt in variants:
            res, med, first = timed(prep, opt, args.repeat)
            if vname == "prism8":
                results[name] = res
            worst = res.verification.worst(inequalities_only=True) if res.verification else ("-", float("nan"))
            jump = res.verification.max_error("continuity") if res.verification else float("nan")
            rows.append([name, vname, len(prep.legs), f"{med:.3f}", f"{first:.3f}", res.iterations,
                         f"{res.duration:.3f}", f"{res.duration / lb:.3f}" if lb > 0 else "-",
                         f"{worst[0]}={worst[1]:.2g}", f"{jump:.1e}",
                         "yes" if res.verification and res.verification.passed else "NO",
                         "yes" if res.fallback else "no"])
    print("Plans:", ", ".join(f"{k} ({v})" for k, v in source.items()))
    table(["plan", "options", "legs", "median s", "first s", "iter", "duration s", "T/LB", "worst inequality margin",
           "max C^3 jump", "verified", "fallback"], rows)

    # 100 m line: more control points.
    line = plans["line100"]
    rows = []
    for m in (11, 13, 15, 19, 23, 31):
        res, med, _ = timed(line, BSplineOptions(control_points=m), max(1, args.repeat // 2))
        rows.append([m, f"{res.duration:.3f}", f"{res.duration - 104.3:+.3f}", res.iterations, f"{med:.3f}",
                     "yes" if res.verification.passed else "NO", "yes" if res.fallback else "no"])
    print("100 m line at 1 m/s, a <= 1, j <= 0.3, s <= 0.5 (time-optimal about 104.3 s):")
    table(["control points", "duration s", "vs 104.3", "iter", "median s", "verified", "fallback"], rows)

    # Horizon steps on the 9-piece plan.
    b2 = plans["benchmark2"]
    rows = []
    for vname, base in (("prism8", BSplineOptions()), ("cylinder", BSplineOptions(corridor_shape="cylinder"))):
        opt = BSplineOptions(**{**base.__dict__, "horizon": 3})
        res, med, _ = timed(b2, opt, args.repeat)
        steps = [t for s in res.subplans for t in s.step_times_s]
        its = [i for s in res.subplans for i in s.step_iterations]
        rows.append([vname, len(steps), f"{statistics.median(steps) * 1000:.0f}", f"{max(steps) * 1000:.0f}",
                     f"{statistics.median(its):.0f}", f"{med:.3f}", f"{res.duration:.3f}",
                     f"{results['benchmark2'].duration:.3f}", "yes" if res.verification.passed else "NO",
                     "yes" if res.fallback else "no"])
    print("Waypoint horizon N_w = 3 on benchmark2 (goal: one step <= 150 ms; IPOPT time per step):")
    table(["options", "steps", "median step ms", "max step ms", "median iter", "total s", "duration s",
           "whole-plan s", "verified", "fallback"], rows)

    if args.no_peers:
        return 0
    tv, mv = _version("toppra"), _version("minsnap-trajectories")
    rows = []
    for name, prep in plans.items():
        res = results[name]
        tp = ms = "-"
        if tv:
            try:
                d = toppra_duration(res.trajectory, prep)
                tp = f"{d:.3f} (ours/toppra {res.duration / d:.3f})" if d else "failed"
            except Exception as exc:  # noqa: BLE001 - a peer failing must not stop the table
                tp = f"error: {type(exc).__name__}"
        else:
            tp = "not installed"
        if mv:
            try:
                d = minsnap_duration(prep)
                ms = f"{d:.3f} (ours/minsnap {res.duration / d:.3f})"
            except Exception as exc:  # noqa: BLE001
                ms = f"error: {type(exc).__name__}: {exc}"
        else:
            ms = "not installed"
        long_legs = all(np.linalg.norm(prep.positions[i] - prep.positions[i - 1]) >= 20
                        for i, l in enumerate(prep.legs, start=1) if l.hold == 0)
        rows.append([name, f"{res.duration:.3f}", tp, ms, "yes" if long_legs else "no"])
    print(f"Peers (toppra {tv or 'absent'}, minsnap-trajectories {mv or 'absent'}); the toppra ratio is judged "
          f"(goal <= 1.10) only on plans whose legs are all >= 20 m:")
    table(["plan", "ours s", "toppra along our path s", "min-snap time-scaled s", "legs >= 20 m"], rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
