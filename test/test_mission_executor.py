"""Mission executor core: approach leg, flight, hold, cancel = smooth brake to hover (no ROS)."""
from __future__ import annotations

import numpy as np
import pytest

from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.flightplan.prepared import Limits
from cinecopter_ros.mission.executor import MissionExecutor
from cinecopter_ros.planning.backends import plan_with

from conftest import ROOT

LIMITS = Limits(1.0, 0.3, 0.5)


@pytest.fixture(scope="module")
def trajectory():
    result = parse_and_validate((ROOT / "config/plans/example1.yaml").read_text())
    outcome = plan_with("bspline", result.prepared)
    assert outcome.trajectory is not None, outcome.message
    return outcome.trajectory


def run(ex: MissionExecutor, t0: float, t1: float, dt: float = 0.01):
    refs = []
    for t in np.arange(t0, t1, dt):
        refs.append((t, ex.reference(t)))
    return refs


def test_far_start_flies_an_approach_leg_first(trajectory):
    ex = MissionExecutor(trajectory, LIMITS)
    w0 = trajectory.evaluate(trajectory.pieces[0].t0)
    drone = w0 + np.array([3.0, -2.0, 1.0])
    ex.start(100.0, drone, drone_heading=0.7)
    assert ex.phase == "approach"
    first = ex.reference(100.0)
    np.testing.assert_allclose(first.position, drone, atol=1e-9)
    assert first.heading == pytest.approx(0.7) and first.trajectory_time == 0.0
    approach = ex.motion.duration
    refs = run(ex, 100.0, 100.0 + approach + trajectory.duration + 2.0)
    phases = [r.phase for _, r in refs]
    assert phases[0] == "approach" and "flight" in phases and phases[-1] == "hold"
    speeds = np.array([np.linalg.norm(r.velocity) for _, r in refs])
    acc = np.array([np.linalg.norm(r.acceleration) for _, r in refs])
    assert speeds.max() <= 2.0 + 1e-6 and acc.max() <= LIMITS.max_acceleration + 1e-6
    # position continuous through the phase changes (no jump between approach, flight and hold)
    p = np.array([r.position for _, r in refs])
    assert np.linalg.norm(np.diff(p, axis=0), axis=1).max() < 2.0 * 0.01 + 1e-6
    end = refs[-1][1]
    np.testing.assert_allclose(end.position, trajectory.evaluate(trajectory.pieces[-1].t1), atol=1e-9)
    assert ex.finished and ex.progress(1e9) == 1.0
    assert ex.next_waypoint(trajectory.duration) == 3


def test_near_start_flies_at_once_and_reports_progress(trajectory):
    ex = MissionExecutor(trajectory, LIMITS)
    w0 = trajectory.evaluate(trajectory.pieces[0].t0)
    ex.start(5.0, w0 + np.array([0.2, 0.2, 0.1]), 0.0)  # 0.3 m away: no approach leg
    assert ex.phase == "flight"
    mid = ex.reference(5.0 + trajectory.duration / 2)
    assert mid.trajectory_time == pytest.approx(trajectory.duration / 2)
    assert ex.progress(5.0 + trajectory.duration / 2) == pytest.approx(0.5)
    assert ex.next_waypoint(0.0) == 1


def test_cancel_brakes_smoothly_to_a_hover(trajectory):
    ex = MissionExecutor(trajectory, LIMITS)
    w0 = trajectory.evaluate(trajectory.pieces[0].t0)
    ex.start(0.0, w0, 0.0)
    t_cancel = 6.0
    before = ex.reference(t_cancel)
    assert np.linalg.norm(before.velocity) > 0.5  # cancelled while moving
    ex.cancel(t_cancel)
    assert ex.phase == "braking" and ex.cancelled
    after = ex.reference(t_cancel)
    for name in ("position", "velocity", "acceleration"):  # the brake starts from the state being flown
        np.testing.assert_allclose(getattr(after, name), getattr(before, name), atol=1e-6)
    refs = run(ex, t_cancel, t_cancel + ex.motion.duration + 1.0)
    acc = np.array([np.linalg.norm(r.acceleration) for _, r in refs])
    jerk = np.array([np.linalg.norm(r.jerk) for _, r in refs])
    assert acc.max() <= LIMITS.max_acceleration + 1e-6 and jerk.max() <= LIMITS.max_jerk + 1e-6
    last = refs[-1][1]
    assert last.phase == "hold" and np.linalg.norm(last.velocity) == 0.0
    assert ex.finished
    assert 0.0 < ex.progress(t_cancel + 100) < 1.0  # a cancelled mission never reports completion
