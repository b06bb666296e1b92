"""The independent verifier must catch each kind of violation (and report its margin)."""
import numpy as np
import pytest

from cinecopter_ros.flightplan.prepared import Limits, PreparedLeg, PreparedPlan, PreparedWaypoint
from cinecopter_ros.planning import BSplinePiece, PolynomialPiece, Trajectory, plan_bspline, verify_trajectory


def make_prepared(points, types, radii, speeds, corridors, limits=Limits()):
    wps = [PreparedWaypoint(np.asarray(p, dtype=float), t, float(r)) for p, t, r in zip(points, types, radii)]
    legs = [PreparedLeg(float(s), float(c)) for s, c in zip(speeds, corridors)]
    return PreparedPlan(wps, legs, limits)


PLAN = make_prepared([[0, 0, 5], [30, 10, 5], [50, 40, 5], [20, 60, 5]], ["stop", "lock", "sphere", "stop"],
                     [0, 0, 2, 0], [2.0, 3.0, 1.0], [2.0, 2.0, 2.0])


@pytest.fixture(scope="module")
def good():
    res = plan_bspline(PLAN)
    assert res.success and res.verification.passed, res.message
    return res.trajectory


def rebuild(traj, pieces, **kw):
    return Trajectory(pieces, speed_limits=traj.speed_limits, max_acceleration=traj.max_acceleration,
                      max_jerk=traj.max_jerk, max_snap=traj.max_snap, **kw)


def test_good_trajectory_reports_positive_margins(good):
    rep = verify_trajectory(good, PLAN)
    assert rep.passed
    for key in ("corridor/grid", "corridor/control_points", "speed/grid", "speed/control_points",
                "acceleration/control_points", "jerk/control_points", "snap/control_points",
                "waypoint_stop", "waypoint_lock", "waypoint_sphere", "continuity"):
        assert key in rep.margins and rep.margins[key] >= -1e-9, key
    # control points bound the curve: the grid margin is never worse than the control-point margin
    for name in ("speed", "acceleration", "jerk", "snap", "corridor"):
        assert rep.margins[f"{name}/grid"] >= rep.margins[f"{name}/control_points"] - 1e-12


def test_corridor_violation_is_caught(good):
    pieces = list(good.pieces)
    p = pieces[1]
    cps = p.control_points.copy()
    cps[5] += np.array([0.0, 0.0, 3.0])  # 3 m up, the corridor radius is 2 m
    pieces[1] = BSplinePiece(p.knots, cps, p.degree, p.segment)
    rep = verify_trajectory(rebuild(good, pieces), PLAN)
    assert not rep.passed
    assert rep.margins["corridor/control_points"] < -0.9
    assert any("corridor" in s for s in rep.problems)


def test_speeding_up_time_breaks_the_derivative_bounds(good):
    fast = [BSplinePiece(p.knots * 0.8, p.control_points, p.degree, p.segment) for p in good.pieces]
    rep = verify_trajectory(rebuild(good, fast), PLAN)
    assert not rep.passed
    assert rep.margins["speed/control_points"] < 0 or rep.margins["acceleration/control_points"] < 0


def test_discontinuity_and_missed_lock_are_caught(good):
    pieces = list(good.pieces)
    p = pieces[0]
    cps = p.control_points.copy()
    cps[-1] += np.array([0.0, 0.05, 0.0])  # end of leg 1 moved off the lock waypoint
    pieces[0] = BSplinePiece(p.knots, cps, p.degree, p.segment)
    rep = verify_trajectory(rebuild(good, pieces), PLAN)
    assert not rep.passed
    assert rep.margins["continuity"] < -0.04
    assert rep.margins["waypoint_lock"] < -0.04


def test_missed_sphere_is_caught():
    plan = make_prepared([[0, 0, 5], [10, 0, 5], [20, 0, 5]], ["stop", "sphere", "stop"], [0, 0.5, 0], [1, 1], [3, 3])
    # A polynomial path (bi-level style piece) passing 1 m beside the sphere: grid checks only.
    def leg(a, b, t0, T, seg):
        a, b = np.asarray(a, float), np.asarray(b, float)
        # quintic rest-to-rest: s(τ) = 10τ³ − 15τ⁴ + 6τ⁵
        c = np.zeros((6, 3))
        c[0] = a
        c[3], c[4], c[5] = 10 * (b - a) / T**3, -15 * (b - a) / T**4, 6 * (b - a) / T**5
        return PolynomialPiece(t0, t0 + T, c, seg)
    tr = Trajectory([leg([0, 0, 5], [10, 1.0, 5], 0, 30, 1), leg([10, 1.0, 5], [20, 0, 5], 30, 30, 2)],
                    guarantee="checkpoints", backend="bilevel", speed_limits=[1, 1], max_acceleration=1,
                    max_jerk=0.3, max_snap=0.5)
    rep = verify_trajectory(tr, plan)
    assert "speed/control_points" not in rep.margins  # polynomial pieces have no hull: grid only
    # closest approach: distance from (10, 0) to the line through (0, 0) and (10, 1)
    assert rep.margins["waypoint_sphere"] == pytest.approx(0.5 - 10 / np.sqrt(101), abs=1e-4)
    assert rep.margins["speed/grid"] > 0
    assert not rep.passed


def test_pieces_must_cover_every_leg(good):
    rep = verify_trajectory(rebuild(good, good.pieces[:2]), PLAN)
    assert not rep.passed and "legs" in rep.problems[0]
