"""The reference loop (the graph's chain in one process, no ROS) flies a plan as the graph does."""
from __future__ import annotations

from pathlib import Path

import pytest

from conftest import example_plan_params, plan_once

from cinecopter_ros.camera.controller import CameraControlConfig
from cinecopter_ros.flight_loop import fly_loop
from cinecopter_ros.flightplan.accepted import AcceptedPlan
from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.profiles import load_profile

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", example_plan_params(["example1", "orbit_poi"], slow={"orbit_poi"}))
def test_the_reference_loop_flies_the_plan_and_times_each_stage(name):
    r = parse_and_validate((ROOT / "config" / "plans" / f"{name}.yaml").read_text())
    traj = plan_once("bspline", r.prepared).trajectory
    run = fly_loop(AcceptedPlan("plan-0001", r.plan, r.prepared, r.drone), traj, load_profile(r.drone),
                   CameraControlConfig.from_yaml(ROOT / "config" / "camera_mpc.yaml"))
    print(f"{name}: {run.real_time_factor:.1f}x real time, per period {run.per_period_s}")
    assert run.succeeded
    # the trajectory, the pre-roll (orbit_poi's camera turns 90 deg first) and one second after the end
    assert traj.duration + 1.0 - 1e-6 <= run.sim_time <= traj.duration + 1.0 + 8.0
    assert run.periods == round(run.sim_time / 0.01)
    assert run.max_position_error < 0.15  # the graph's flights: 0.06 m on example1
    assert set(run.per_period_s) == {"executor", "camera", "fusion", "simulator"}
    assert all(v > 0 for v in run.per_period_s.values())
