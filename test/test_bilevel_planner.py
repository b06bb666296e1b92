"""Bi-level backend end to end (thesis §3.6–§3.7): required numbers, example plans, dense check, drag and wind,
horizon, variants, bad input."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import example_plan_params

from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.flightplan.prepared import Limits, PreparedLeg, PreparedPlan, PreparedWaypoint
from cinecopter_ros.planning.backends import PlannerSettings, plan_with
from cinecopter_ros.planning.bilevel import BilevelOptions
from cinecopter_ros.planning.bilevel.backend import plan, plan_detailed

ROOT = Path(__file__).resolve().parents[1]
PLANS = ROOT / "config" / "plans"
# Quintic speed 30 τ²(1−τ)² d/T: peak 1.875 d/T at τ = 1/2, largest on the grid j/9 at τ = 4/9: 12000/6561 d/T.
T_EXACT = 1.875 * 100.0
T_GRID = 12000.0 / 6561.0 * 100.0  # 182.8989...
EXCESS_LINE = 1.875 / (12000.0 / 6561.0) - 1.0  # 2.5156 %


def load(name):
    return parse_and_validate((PLANS / f"{name}.yaml").read_text()).prepared


def make_prepared(points, types, speeds, corridors, limits=Limits(), radii=None):
    radii = radii or [0.0] * len(points)
    wps = [PreparedWaypoint(np.asarray(p, dtype=float), t, float(r), i)
           for i, (p, t, r) in enumerate(zip(points, types, radii))]
    legs = [PreparedLeg(float(s), float(c), 0.0, i + 1) for i, (s, c) in enumerate(zip(speeds, corridors))]
    return PreparedPlan(wps, legs, limits)


def checkpoint_values(traj, prepared, drag=None, wind=None, count=10):
    """Speed / acceleration (or the (3.52) term) / jerk / snap at t_{i−1} + j/9 Δt_i, from the trajectory only."""
    out = []
    for p in traj.pieces:
        leg = prepared.legs[p.segment - 1]
        if leg.hold > 0:
            continue
        t = np.linspace(p.t0, p.t1, count)
        v, a, j, s = (p.evaluate(t, q) for q in (1, 2, 3, 4))
        if drag is not None:
            a = a + np.asarray(drag) * (v - np.asarray(wind))
        out.append((leg.speed, *(np.linalg.norm(x, axis=1).max() for x in (v, a, j, s))))
    return out


def assert_checkpoints_hold(traj, prepared, drag=None, wind=None):
    lim = prepared.limits
    for nu, v, a, j, s in checkpoint_values(traj, prepared, drag, wind):
        assert v <= nu * (1 + 1e-9)
        assert a <= lim.max_acceleration * (1 + 1e-9)
        assert j <= lim.max_jerk * (1 + 1e-9)
        assert s <= lim.max_snap * (1 + 1e-9)


def test_line_100m_gridded_duration_and_dense_excess():
    prep = load("line100")
    out = plan(prep, PlannerSettings())
    traj = out.trajectory
    assert traj is not None, out.message
    assert (traj.backend, traj.guarantee, traj.fallback) == ("bilevel", "checkpoints", False)
    assert traj.speed_limits == [1.0]
    assert traj.duration == pytest.approx(T_GRID, abs=1e-3)  # about 182.9 s (SQP tolerance 1e-7 relative)
    assert out.dense_excess["speed"] == pytest.approx(EXCESS_LINE, abs=1e-5)  # thesis: 2.5 % over the reference
    assert out.dense_excess["acceleration"] == 0.0 and out.dense_excess["jerk"] == 0.0
    # Peak speed between checkpoints, sampled independently of the planner: at T/2, 1.875 · 100 / T.
    t = np.linspace(0, traj.duration, 20001)
    speed = np.linalg.norm(traj.evaluate(t, 1), axis=1)
    assert speed.max() == pytest.approx(1.0 + EXCESS_LINE, rel=1e-6)
    assert t[np.argmax(speed)] == pytest.approx(traj.duration / 2, abs=0.02)
    assert out.iterations >= 1 and out.lower_bound_s == pytest.approx(100.0)


def test_line_100m_dense_safe_is_the_exact_quintic():
    bp = plan_detailed(load("line100"), PlannerSettings(dense_safe=True))
    traj = bp.outcome.trajectory
    assert traj.duration == pytest.approx(T_EXACT, abs=1e-3)  # 187.5 s
    assert bp.dense.passed and all(v <= 1e-9 for v in bp.outcome.dense_excess.values())
    assert bp.unsafe_duration_s == pytest.approx(T_GRID, abs=1e-3)
    assert "dense_safe passed" in bp.outcome.message
    rep = bp.dense.verification  # the shared verifier's dense grid: speed now within ν
    assert rep.margins["speed/grid"] >= -1e-9


@pytest.mark.parametrize("name", example_plan_params(["example1", "benchmark1", "benchmark2", "line100", "panorama"]))
def test_example_plans_hold_at_checkpoints(name):
    prep = load(name)
    bp = plan_detailed(prep, PlannerSettings())
    out = bp.outcome
    assert out.trajectory is not None, out.message
    assert not out.trajectory.fallback
    assert_checkpoints_hold(out.trajectory, prep)
    assert bp.dense.structural_ok, bp.dense.problems  # waypoints and C² continuity from the shared verifier
    assert out.trajectory.duration >= out.lower_bound_s
    # dense_excess is the exact supremum: a fine independent sampling never exceeds it, and gets close.
    for kind, order in (("speed", 1), ("acceleration", 2), ("jerk", 3)):
        worst = 0.0
        for p in out.trajectory.pieces:
            leg = prep.legs[p.segment - 1]
            if leg.hold > 0:
                continue
            bound = leg.speed if kind == "speed" else getattr(prep.limits, "max_" + kind)
            t = np.linspace(p.t0, p.t1, 4001)
            worst = max(worst, np.linalg.norm(p.evaluate(t, order), axis=1).max() / bound - 1.0)
        assert out.dense_excess[kind] >= worst - 1e-9
        assert out.dense_excess[kind] <= max(worst, 0.0) + 1e-4


@pytest.mark.parametrize("name", ["benchmark1", "example1"])
def test_dense_safe_passes_the_dense_check_and_costs_duration(name):
    prep = load(name)
    base = plan(prep, PlannerSettings())
    bp = plan_detailed(prep, PlannerSettings(dense_safe=True))
    assert bp.dense.passed
    rep = bp.dense.verification
    for key in ("speed/grid", "acceleration/grid", "jerk/grid", "snap/grid"):
        assert rep.margins[key] >= -1e-9
    assert_checkpoints_hold(bp.outcome.trajectory, prep)
    cost = bp.outcome.trajectory.duration - base.trajectory.duration
    assert cost >= -1e-3 * base.trajectory.duration  # tightening cannot make it much faster (local optima)
    if max(base.dense_excess.values()) > 1e-6:
        assert bp.dense_safe_rounds >= 1


def test_initializations_converge_to_close_durations():
    prep = load("benchmark1")
    res = {}
    for init in ("arbitrary", "constant_speed", "bob"):
        bp = plan_detailed(prep, PlannerSettings(), BilevelOptions(initialization=init))
        assert bp.outcome.trajectory is not None, bp.outcome.message
        res[init] = (bp.outcome.trajectory.duration, bp.outcome.iterations)
    durations = [d for d, _ in res.values()]
    assert max(durations) / min(durations) < 1.02  # local optima differ by < 2 % (thesis Table 3.1: 1.2 %)


def test_drag_and_wind_bound_the_drag_compensated_term():
    # Benchmark-3-like: a straight line where the acceleration limits, λ = (0.2, 0.2, 0.3) s⁻¹ from the profile.
    lim = Limits(1.0, 1.0, 2.0)
    prep = make_prepared([[0, 0, 5], [60, 0, 5]], ["stop", "stop"], [10.0], [2.0], lim)
    lam = np.array([0.2, 0.2, 0.3])
    durations = {}
    for wind in [(0, 0, 0), (0, 3, 0), (3, 0, 0), (-3, 0, 0)]:
        out = plan(prep, PlannerSettings(wind=wind))
        assert out.trajectory is not None, out.message
        drag = lam if any(wind) else np.zeros(3)
        assert_checkpoints_hold(out.trajectory, prep, drag, wind)
        durations[wind] = out.trajectory.duration
    # Cruise needs λ(v − w_x) ≤ a_max: a tailwind allows more speed than a headwind; a side wind costs too.
    assert durations[(3, 0, 0)] < durations[(-3, 0, 0)]
    assert durations[(0, 0, 0)] < durations[(0, 3, 0)]
    # Headwind 3 m/s: steady speed at most w + a_max/λ = 2 m/s, so at least 30 s for 60 m.
    assert durations[(-3, 0, 0)] > 30.0


def test_wind_too_strong_to_hover_is_a_clear_reason():
    prep = make_prepared([[0, 0, 5], [20, 0, 5]], ["stop", "stop"], [2.0], [1.0], Limits(1.0, 0.3, 0.5))
    out = plan(prep, PlannerSettings(wind=(0.0, 5.0, 0.0)))  # λ w = 1.0 = a_max
    assert out.trajectory is None
    assert "infeasible" in out.message and "wind" in out.message


def test_waypoint_horizon_steps_and_optimality_loss():
    prep = load("benchmark2")  # 9 pieces
    whole = plan_detailed(prep, PlannerSettings(horizon=0))
    hz = plan_detailed(prep, PlannerSettings(horizon=3))
    hr = hz.windows[0][2]
    assert len(hr.steps) == 9 - 3 + 1  # N − N_w + 1 = 7 steps (thesis Table 3.2)
    traj = hz.outcome.trajectory
    assert traj is not None and len(traj.pieces) == 9
    assert_checkpoints_hold(traj, prep)
    assert hz.dense.structural_ok, hz.dense.problems  # C² across the receding steps (constrained waypoints)
    assert abs(traj.duration / whole.outcome.trajectory.duration - 1.0) < 0.2


def test_contouring_variant_runs_and_differs():
    prep = load("benchmark1")
    mj = plan(prep, PlannerSettings())
    bp = plan_detailed(prep, PlannerSettings(), BilevelOptions(variant="contouring"))
    out = bp.outcome
    assert out.trajectory is not None, out.message
    assert_checkpoints_hold(out.trajectory, prep)  # with (3.48) added: the published speed limits hold
    assert bp.dense.structural_ok
    assert abs(out.trajectory.duration - mj.trajectory.duration) > 0.1


def test_iteration_limit_gives_best_iterate_or_flagged_fallback():
    prep = load("benchmark1")
    out = plan(prep, PlannerSettings(), BilevelOptions(max_iterations=1, initialization="constant_speed"))
    assert out.trajectory is not None, out.message
    assert_checkpoints_hold(out.trajectory, prep)
    if out.trajectory.fallback:
        assert out.message.startswith("fallback")


@pytest.mark.parametrize("mutate,expect", [
    (lambda p: p.waypoints.__setitem__(1, PreparedWaypoint(np.array([np.nan, 0, 0]), "stop")), "invalid plan"),
    (lambda p: p.legs.__setitem__(0, PreparedLeg(-1.0, 1.0)), "invalid plan"),
    (lambda p: p.waypoints.pop(), "invalid plan"),
])
def test_bad_input_never_raises(mutate, expect):
    prep = make_prepared([[0, 0, 5], [20, 0, 5]], ["stop", "stop"], [2.0], [1.0])
    mutate(prep)
    out = plan(prep, PlannerSettings())
    assert out.trajectory is None and expect in out.message


def test_bad_options_are_a_message():
    prep = load("line100")
    out = plan(prep, PlannerSettings(), BilevelOptions(variant="fastest"))
    assert out.trajectory is None and "variant" in out.message
    out = plan(prep, PlannerSettings(horizon=-1))
    assert out.trajectory is None and "horizon" in out.message


def test_dispatcher_and_command_line(tmp_path):
    out = plan_with("bilevel", load("line100"))
    assert out.trajectory is not None and out.trajectory.backend == "bilevel"
    dst = tmp_path / "line.json"
    proc = subprocess.run([sys.executable, "-m", "cinecopter_ros.cli.main", "plan", "trajectory",
                           str(PLANS / "line100.yaml"), "--backend", "bilevel", "--json", str(dst)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(dst.read_text())
    assert doc["backend"] == "bilevel" and doc["guarantee"] == "checkpoints" and doc["fallback"] is False
    assert doc["dense_excess"]["speed"] == pytest.approx(EXCESS_LINE, abs=1e-5)
    assert set(doc["dense_excess"]) == {"speed", "acceleration", "jerk", "corridor"}
    # the corridor excess is in metres: how far the trajectory leaves a corridor between checkpoints
    assert doc["dense_excess"]["corridor"] == pytest.approx(max(0.0, -out.margins["corridor/grid"]), abs=1e-9)
    assert doc["duration_s"] == pytest.approx(T_GRID, abs=1e-3)
    assert doc["limits"]["max_speed_per_segment"] == [1.0]
    assert doc["samples"][-1]["t"] == pytest.approx(doc["duration_s"])


def test_receding_replan_from_a_constrained_state_is_continuous():
    from cinecopter_ros.planning.bilevel.backend import replan_from_state

    prep = load("benchmark1")
    out = plan(prep, PlannerSettings())
    traj = out.trajectory
    t_k = traj.pieces[0].t0 + 0.6 * (traj.pieces[0].t1 - traj.pieces[0].t0)  # mid leg 1
    p, v, a = (traj.evaluate(t_k, q) for q in range(3))
    re = replan_from_state(prep, 1, p, np.array([v, a]), min_first_duration=2.0)
    assert re.trajectory is not None, re.message
    new = re.trajectory
    assert [pc.segment for pc in new.pieces] == [1, 2, 3]
    for q, ref in enumerate((p, v, a)):  # C² with the state it starts from
        assert np.linalg.norm(new.evaluate(0.0, q) - ref) < 1e-8
    assert new.pieces[0].t1 - new.pieces[0].t0 >= 2.0 - 1e-9
    assert np.linalg.norm(new.evaluate(new.duration, 0) - prep.waypoints[-1].position) < 1e-8
    assert_checkpoints_hold(new, prep)
    bad = replan_from_state(prep, 7, p, np.array([v, a]))
    assert bad.trajectory is None and "leg 7" in bad.message


def test_a_window_over_one_leg_less_keeps_its_start_and_rests_before_its_last_leg():
    """``shortened_window``, a horizon step's rescue when its N_w-leg SQP fails: its first N_w − 1 legs solved to rest
    on waypoint N_w − 1 from the constrained start, then a rest-to-rest last leg; every checkpoint bound holds.
    The window: legs 40-42 of the 50-waypoint walk of seed 1, from the state at waypoint 40 of its stream."""
    import dataclasses

    from cinecopter_ros.planning.bilevel.backend import options_from_settings, window_of
    from cinecopter_ros.planning.bilevel.basis import derivative_row
    from cinecopter_ros.planning.bilevel.solve import make_constraints, shortened_window
    from cinecopter_ros.planning.bilevel.window import Window
    from cinecopter_ros.planning.random_walk import walk_plan

    prep = walk_plan(50, 1)
    opts = dataclasses.replace(options_from_settings(PlannerSettings(horizon=3, timeout_s=300.0)), horizon=3)
    plan_window = window_of(prep, 0, len(prep.legs))
    idx = slice(39, 43)
    start = np.array([40.033, 81.13, 2.0])
    derivatives = np.array([[0.36847147159800125, 1.883212093403549, -0.10361688133184535],
                            [0.6810976900750964, 0.2850223264951904, 0.05607192340886855]])
    sub = Window(plan_window.waypoints[idx], ("constrained", "lock", "lock", "stop"), plan_window.radii[idx],
                 plan_window.corridor_radii[39:42], plan_window.speeds[39:42], (40, 41, 42), derivatives, start)
    r = shortened_window(sub, prep.limits, opts)
    assert r is not None and not r.fallback and r.dt.shape == (3,) and np.all(r.dt > 0)
    assert "solved over 2 legs to rest on waypoint 42" in r.notes[-1]
    n = r.coefficients.shape[2] - 1

    def state(piece, tau):
        c, d = r.coefficients[piece], r.dt[piece]
        return np.array([(c @ derivative_row(tau, q, n)) / d ** q for q in range(3)])

    np.testing.assert_allclose(state(0, 0.0), np.vstack([start, derivatives]), atol=1e-8)
    for piece, waypoint in ((1, 42), (2, 43)):  # at rest on waypoints 42 and 43, C² through 42
        np.testing.assert_allclose(state(piece, 1.0)[0], prep.waypoints[waypoint - 1].position, atol=1e-8)
        np.testing.assert_allclose(state(piece, 1.0)[1:], 0.0, atol=1e-8)
    np.testing.assert_allclose(state(2, 0.0), state(1, 1.0), atol=1e-8)
    np.testing.assert_allclose(state(1, 0.0), state(0, 1.0), atol=1e-7)
    assert make_constraints(sub, prep.limits, opts).evaluate(r.coefficients, r.dt).max_violation <= 0.0
