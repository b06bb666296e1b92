"""Minimum-time B-spline planner (thesis (4.49)): required numbers, example plans, horizon, bad input."""
from pathlib import Path

import numpy as np
import pytest

from conftest import example_plan_params

from cinecopter_ros.flightplan.prepared import Limits, PreparedLeg, PreparedPlan, PreparedWaypoint
from cinecopter_ros.planning import BSplineOptions, duration_lower_bound, plan_bspline, verify_trajectory

PLANS = Path(__file__).resolve().parents[1] / "config" / "plans"


def make_prepared(points, types, radii, speeds, corridors, limits=Limits(), holds=None):
    holds = holds or [0.0] * len(speeds)
    wps = [PreparedWaypoint(np.asarray(p, dtype=float), t, float(r), i)
           for i, (p, t, r) in enumerate(zip(points, types, radii))]
    legs = [PreparedLeg(float(s), float(c), float(h), i + 1) for i, (s, c, h) in enumerate(zip(speeds, corridors, holds))]
    return PreparedPlan(wps, legs, limits)


LINE = make_prepared([[0, 0, 2], [100, 0, 2]], ["stop", "stop"], [0, 0], [1.0], [1.0], Limits(1.0, 0.3, 0.5))


def assert_verified(res, continuity_tol=1e-9):
    assert res.success, res.message
    rep = res.verification
    assert rep.passed, rep.summary()
    for name, margin in rep.margins.items():
        assert margin >= -rep.ineq_tol, (name, margin)
    # continuity margin is eq_tol - max jump: the jumps themselves are below 1e-9
    assert rep.margins.get("continuity", continuity_tol) >= 0.0


def test_line_100m_duration_and_constraints():
    res = plan_bspline(LINE)
    assert_verified(res)
    assert not res.fallback
    assert res.duration <= 105.0
    assert res.duration == pytest.approx(104.78, abs=0.02)  # digest §4.3 careful re-solve
    assert res.duration > 104.29  # cannot beat the time-optimal motion (about 104.3 s)
    traj = res.trajectory
    v = traj.evaluate(np.linspace(0, traj.duration, 2001), 1)
    assert np.linalg.norm(v, axis=1).max() <= 1.0
    assert np.abs(traj.evaluate(traj.duration, 0) - [100, 0, 2]).max() < 1e-9
    # The verifier's control-point figures are the guarantees: every bound holds on the derivative control points.
    for name in ("speed", "acceleration", "jerk", "snap", "corridor"):
        assert res.verification.margins[f"{name}/control_points"] >= 0.0


def test_line_more_control_points_get_closer_to_time_optimal():
    d11 = plan_bspline(LINE).duration
    res = plan_bspline(LINE, BSplineOptions(control_points=19))
    assert_verified(res)
    assert res.duration < d11 - 0.4
    assert res.duration == pytest.approx(104.30, abs=0.02)  # the time-optimal motion for these bounds


def test_line_uniform_steps_would_be_much_slower():
    res = plan_bspline(LINE)
    steps = res.trajectory.pieces[0].knot_steps
    assert steps.max() / steps.min() > 50  # non-uniform: short acceleration phases, one long cruise


@pytest.mark.parametrize("name", example_plan_params(["example1", "benchmark1", "benchmark2", "line100", "panorama"]))
def test_example_plans_verify(name):
    from cinecopter_ros.flightplan.api import parse_and_validate

    v = parse_and_validate((PLANS / f"{name}.yaml").read_text())
    assert v.valid, v.errors
    prepared = v.prepared
    res = plan_bspline(prepared)
    assert_verified(res)
    assert not res.fallback
    assert res.duration >= duration_lower_bound(prepared) - 1e-9
    # Independent re-verification on a denser grid.
    rep = verify_trajectory(res.trajectory, prepared, samples_per_piece=1500)
    assert rep.passed, rep.summary()
    # Continuity at every connection within 1e-9 (position .. jerk).
    tr = res.trajectory
    for a, b in zip(tr.pieces[:-1], tr.pieces[1:]):
        for q in range(4):
            assert np.abs(a.evaluate(a.t1, q) - b.evaluate(b.t0, q)).max() <= 1e-9


def test_hold_leg_is_a_stationary_piece():
    p = make_prepared([[0, 0, 2], [10, 0, 2], [10, 0, 2], [10, 10, 2]], ["stop", "stop", "stop", "stop"],
                      [0, 0, 0, 0], [2.0, 0.0, 2.0], [1.0, 0.0, 1.0], holds=[0.0, 12.0, 0.0])
    res = plan_bspline(p)
    assert_verified(res)
    tr = res.trajectory
    hold = tr.pieces[1]
    assert hold.kind == "hold" and hold.t1 - hold.t0 == pytest.approx(12.0)
    t = np.linspace(hold.t0, hold.t1, 50)
    assert np.abs(tr.evaluate(t, 0) - [10, 0, 2]).max() < 1e-12
    assert np.abs(tr.evaluate(t, 1)).max() < 1e-12
    assert tr.segment_at(hold.t0 + 1.0) == 2
    assert res.lower_bound_s == pytest.approx(12.0 + 10 / 2 + 10 / 2)


def test_samples_follow_the_contract():
    res = plan_bspline(LINE)
    tr = res.trajectory
    samples = tr.sample(0.05)
    assert samples[0]["t"] == 0.0 and samples[-1]["t"] == pytest.approx(tr.duration, abs=0)
    assert all(s2["t"] > s1["t"] for s1, s2 in zip(samples[:-1], samples[1:]))
    assert set(samples[0]) == {"t", "segment", "position", "velocity", "acceleration", "jerk"}
    assert {s["segment"] for s in samples} == {1}
    doc = tr.to_contract(0.5, res.solve_time_s)
    assert doc["guarantee"] == "exact" and doc["backend"] == "bspline" and doc["fallback"] is False
    assert doc["limits"]["max_speed_per_segment"] == [1.0]
    assert doc["duration_s"] == pytest.approx(res.duration)


BENCH1 = make_prepared([[0, 0, 5], [30, 10, 5], [50, 40, 5], [20, 60, 5]], ["stop", "lock", "sphere", "stop"],
                       [0, 0, 2, 0], [2.0, 3.0, 1.0], [3.0, 3.0, 3.0])


def test_segment_at_uses_half_open_pieces():
    tr = plan_bspline(BENCH1).trajectory
    t1 = tr.pieces[0].t1
    assert tr.segment_at(t1 - 1e-6) == 1 and tr.segment_at(t1) == 2 and tr.segment_at(tr.duration) == 3
    np.testing.assert_array_equal(tr.segment_at(np.array([0.0, t1, tr.duration])), [1, 2, 3])


def test_all_derivatives_at_one_instant_match_per_order_evaluation():
    """The setpoint stream's fast path (Trajectory.derivatives) against scipy's evaluation, order by order, at
    knots and connections too (snap jumps there: both must take the same side), before 0 and after T."""
    from cinecopter_ros.planning.trajectory import PolynomialPiece, Trajectory

    tr = plan_bspline(BENCH1).trajectory
    knots = np.concatenate([p.knots for p in tr.pieces])
    times = np.concatenate([np.linspace(-1.0, tr.duration + 1.0, 701), knots])
    for t in times:
        fast = tr.derivatives(t, 5)
        slow = np.array([tr.evaluate(t, q) for q in range(5)])
        assert np.abs(fast - slow).max() <= 1e-9 * (1.0 + np.abs(slow).max())
    poly = Trajectory([PolynomialPiece(0.0, 2.0, np.array([[1, 2, 3], [0.5, 0, 0], [0, -1, 0], [0, 0, 0.25]]), 1)])
    for t in (-0.5, 0.0, 0.7, 2.0, 3.0):
        slow = np.array([poly.evaluate(t, q) for q in range(5)])
        assert np.abs(poly.derivatives(t, 5) - slow).max() < 1e-12


@pytest.mark.parametrize("horizon", [2, 3])
def test_waypoint_horizon_is_verified_and_close_to_whole(horizon):
    W = [[0, 0, 5], [20, 0, 5], [40, 5, 6], [60, 0, 8], [80, 5, 8], [100, 0, 5]]
    p = make_prepared(W, ["stop", "sphere", "lock", "sphere", "lock", "stop"], [0, 2, 0, 2, 0, 0],
                      [3, 3, 2, 3, 2], [2, 2, 2, 2, 2])
    # the reference: the whole plan with a generous time-out (in a loaded suite the default 10 s once cut IPOPT
    # at 217 iterations and the fallback, 86.4 s, was compared)
    whole = plan_bspline(p, BSplineOptions(timeout_s=120.0))
    res = plan_bspline(p, BSplineOptions(horizon=horizon))
    assert_verified(whole)
    assert not whole.fallback
    assert_verified(res)
    assert not res.fallback
    # (4.49) is non-convex: either may land in a slightly better local optimum, but they stay close.
    assert abs(res.duration - whole.duration) < 0.1 * whole.duration
    assert res.duration >= duration_lower_bound(p)
    assert len(res.subplans) == 1 and f"N_w={horizon}" in res.subplans[0].notes[0]


def test_smooth_initialization_method_8():
    res = plan_bspline(BENCH1, BSplineOptions(initialization="smooth"))
    assert_verified(res)
    assert "initialization smooth" in res.subplans[0].notes  # the method 8 guess passed the feasibility check
    bob = plan_bspline(BENCH1)
    assert res.duration == pytest.approx(bob.duration, rel=0.02)  # same problem, nearby local optimum
    # On the 100 m line method 8 starts almost at the optimum (the BOB start is 106.19 s).
    line = plan_bspline(LINE, BSplineOptions(initialization="smooth"))
    assert line.subplans[0].initial_duration < 104.8 and line.duration == pytest.approx(104.78, abs=0.02)


@pytest.mark.parametrize("case", ["short_legs", "corridor_narrower_than_sphere", "collinear", "vertical",
                                  "u_turn_lock", "u_turn_sphere", "high_limits"])
def test_bad_geometry_never_raises_and_is_feasible(case):
    plans = {
        "short_legs": make_prepared([[0, 0, 2], [0.3, 0, 2], [0.5, 0.2, 2], [0.6, 0.2, 2.1]],
                                    ["stop", "lock", "sphere", "stop"], [0, 0, 0.05, 0], [10, 10, 10], [0.5] * 3),
        "corridor_narrower_than_sphere": make_prepared([[0, 0, 2], [10, 0, 2], [10, 10, 2]],
                                                       ["stop", "sphere", "stop"], [0, 3.0, 0], [2, 2], [0.2, 0.2]),
        "collinear": make_prepared([[0, 0, 2], [10, 0, 2], [20, 0, 2], [30, 0, 2]],
                                   ["stop", "lock", "sphere", "stop"], [0, 0, 1, 0], [2, 3, 2], [1, 1, 1]),
        "vertical": make_prepared([[0, 0, 2], [0, 0, 12], [0, 0, 30]], ["stop", "lock", "stop"], [0, 0, 0],
                                  [1.5, 2], [1, 1]),
        "u_turn_lock": make_prepared([[0, 0, 2], [10, 0, 2], [0, 0, 2]], ["stop", "lock", "stop"], [0, 0, 0],
                                     [2, 2], [1, 1]),
        "u_turn_sphere": make_prepared([[0, 0, 2], [10, 0, 2], [0, 0.1, 2]], ["stop", "sphere", "stop"], [0, 1, 0],
                                       [2, 2], [1, 1]),
        "high_limits": make_prepared([[0, 0, 2], [15, 5, 2], [30, 0, 5]], ["stop", "sphere", "stop"], [0, 1, 0],
                                     [5, 5], [2, 2], Limits(4.0, 6.0, 0.3)),
    }
    res = plan_bspline(plans[case])
    assert_verified(res)
    assert res.duration >= duration_lower_bound(plans[case]) - 1e-9


def test_solver_timeout_gives_verified_fallback():
    res = plan_bspline(BENCH1, BSplineOptions(timeout_s=1e-4, max_iter=1))
    assert_verified(res)
    assert res.fallback and res.trajectory.fallback
    assert "fallback" in res.message
    # The fallback stops at every waypoint: zero speed at the lock waypoint.
    tr = res.trajectory
    assert np.linalg.norm(tr.evaluate(tr.pieces[0].t1, 1)) < 1e-9


def test_invalid_prepared_plan_is_a_failure_not_an_exception():
    bad = make_prepared([[0, 0, 2], [0, 0, 2]], ["stop", "stop"], [0, 0], [1.0], [1.0])
    res = plan_bspline(bad)
    assert not res.success and res.trajectory is None
    assert "leg 1: zero length" in res.message
    bad2 = make_prepared([[0, 0, 2], [5, 0, 2]], ["stop", "stop"], [0, 0], [-1.0], [1.0])
    res2 = plan_bspline(bad2)
    assert not res2.success and "speed must be > 0" in res2.message


def test_options_reject_bad_values():
    with pytest.raises(ValueError, match="control_points"):
        BSplineOptions(control_points=7)
    with pytest.raises(ValueError, match="initialization"):
        BSplineOptions(initialization="magic")
    with pytest.raises(ValueError, match="n_corr"):
        BSplineOptions(n_corr=2)


def test_cylinder_corridor_and_compact_form_options():
    cyl = plan_bspline(BENCH1, BSplineOptions(corridor_shape="cylinder"))
    assert_verified(cyl)
    assert not cyl.fallback
    prism = plan_bspline(BENCH1)
    assert cyl.duration <= prism.duration * 1.01  # the exact cylinder is less conservative than the prism
    # The thesis' compact decision vector (4.48) solved directly (no lifted variables) reaches the same line optimum.
    compact = plan_bspline(LINE, BSplineOptions(lifted=False))
    assert_verified(compact)
    assert compact.duration == pytest.approx(104.78, abs=0.02)


def _random_plan(rng):
    n = int(rng.integers(1, 6))
    pts = [rng.uniform(-20, 20, 3) + [0, 0, 30]]
    for i in range(n):
        d = rng.choice([0.2, 1.0, 5.0, 20.0, 60.0])
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        if rng.random() < 0.2:
            u = np.array([0.0, 0.0, rng.choice([-1.0, 1.0])])  # vertical leg
        if rng.random() < 0.15 and i > 0:
            u = -(pts[-1] - pts[-2]) / np.linalg.norm(pts[-1] - pts[-2])  # 180° turn
        pts.append(pts[-1] + d * u)
    types = ["stop"] + [str(rng.choice(["lock", "sphere", "stop"], p=[0.4, 0.45, 0.15])) for _ in range(n - 1)] + ["stop"]
    dist = [np.linalg.norm(pts[i + 1] - pts[i]) for i in range(n)]
    radii = [0.0] + [min(rng.uniform(0.1, 3), dist[i - 1] / 3, dist[i] / 3) if types[i] == "sphere" else 0.0
                     for i in range(1, n)] + [0.0]
    lim = Limits(*rng.choice([[1.0, 0.3, 0.5], [4.0, 4.0, 2.0], [2.0, 1.0, 0.2]]))
    return make_prepared(pts, types, radii, rng.uniform(0.5, 8, n), rng.uniform(0.1, 3, n), lim)


@pytest.mark.slow
def test_random_plans_are_verified():
    rng = np.random.default_rng(2024)
    for _ in range(10):
        p = _random_plan(rng)
        for horizon in ([0, 2] if len(p.legs) > 2 else [0]):
            res = plan_bspline(p, BSplineOptions(horizon=horizon))
            assert_verified(res)
            assert res.duration >= duration_lower_bound(p) - 1e-9
