"""The hover failsafe on the whole length of a plan: references cut at every instant, the drone stops inside the
corridor of the leg it was flying (the chaos flights' property: never more than 0.5 m out).

Found by the chaos flights (a planner or camera controller restarted at twice real time starved the executor, the
references lapsed 0.5 s at a corner): the failsafe then rode out the lapse at full speed and braked towards a hover
point placed straight ahead at the 1 m/s^2 stopping distance, which the controller first accelerated towards. On
example 1 with the references cut at 6.5 s that left the corridor by 1.74 m (1.99 m in chaos flight 405). The
guard now slows down at 4 m/s^2 (ramped up over 0.1 s) along the setpoint's own path once samples have been missing for 0.1 s, and
brakes at 4 m/s^2 on a braking trajectory (sim/failsafe.py).
"""
from __future__ import annotations

import copy

import numpy as np
import pytest

from conftest import ROOT, FAST_TIER

from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.planning.backends import plan_with
from cinecopter_ros.planning.random_walk import walk_plan
from cinecopter_ros.profiles import load_profile
from cinecopter_ros.sim.controller import FlatSetpoint
from cinecopter_ros.sim.failsafe import HOVER_STALE
from cinecopter_ros.sim.mismatch import Mismatch
from cinecopter_ros.sim.sensing import sensor_spec
from cinecopter_ros.sim.simulator import Simulator
from cinecopter_ros.viz.metrics import segment_distance

LIMIT_M = 0.5  # scripts/chaos_bag.py's corridor tolerance
AT_REST = 0.02  # m/s: a cut's flight ends there, the stop done


def cut_sweep(prepared, drone: str, every: float, after: float = 3.0, seed: int = 0) -> list[tuple]:
    """Fly the plan's trajectory on the drone's fused estimate with the model mismatch; at each cut instant (every
    ``every`` s) a copy of the flight goes on without references until the failsafe has stopped it (``AT_REST``),
    at most ``after`` s. Per cut: (excess over the leg's
    corridor of the true position, cut time, leg, reference speed, failsafe engaged)."""
    traj = plan_with("bspline", prepared).trajectory
    profile = load_profile(drone)
    wps = prepared.waypoints
    sim = Simulator.from_dict(profile.physical, home=list(wps[0].position), period=0.01, seed=seed,
                              sensing=sensor_spec(profile.physical.get("sensing"), ""),
                              mismatch=Mismatch(0.03, 0.05, 0.05))
    cuts = list(np.arange(every, traj.duration - every / 2, every))
    out = []
    while cuts:
        t = sim.time
        if t >= cuts[0] - 1e-9:
            cuts.pop(0)
            seg = int(traj.segment_at(t))
            leg = prepared.legs[seg - 1]
            if leg.corridor_radius > 0:
                lone = copy.deepcopy(sim)
                a, b = np.asarray(wps[seg - 1].position), np.asarray(wps[seg].position)
                excess, failsafe = 0.0, False
                while lone.time < t + after - 1e-9:
                    status = lone.step(0.01).status
                    failsafe |= status == HOVER_STALE
                    excess = max(excess, float(segment_distance(lone.state.position[None], a, b)[0])
                                 - leg.corridor_radius)
                    if failsafe and np.linalg.norm(lone.state.velocity) < AT_REST:
                        break  # stopped: hovering from here on, it moves no further out
                out.append((excess, t, seg, float(np.linalg.norm(traj.evaluate(t, 1))), failsafe))
        sim.autopilot.submit_flat_setpoint(FlatSetpoint(*[np.asarray(traj.evaluate(t, k), float).reshape(3)
                                                          for k in range(5)]), t)
        sim.step(0.01)
    return out


def report(name: str, cuts: list[tuple]) -> float:
    worst = max(cuts)
    print(f"{name}: {len(cuts)} cuts, worst corridor excess {max(0.0, worst[0]):.3f} m (cut at {worst[1]:.2f} s on "
          f"leg {worst[2]}, {worst[3]:.2f} m/s)")
    assert all(c[4] for c in cuts)  # every cut did engage the hover failsafe
    return worst[0]


def test_references_cut_anywhere_on_example1_stop_the_drone_inside_the_corridor():
    r = parse_and_validate((ROOT / "config/plans/example1.yaml").read_text())
    # every 0.5 s, and every second in the fast tier
    assert report("example1 bebop2", cut_sweep(r.prepared, "bebop2", every=1.0 if FAST_TIER else 0.5)) <= LIMIT_M


@pytest.mark.slow
@pytest.mark.parametrize("seed, drone", [(0, "bebop2"), (1, "anafi"), (2, "bebop2"), (3, "anafi")])
def test_references_cut_anywhere_on_random_walks_stop_the_drone_inside_the_corridor(seed, drone):
    assert report(f"walk6 seed {seed} {drone}", cut_sweep(walk_plan(6, seed), drone, every=0.25, seed=seed)) <= LIMIT_M
