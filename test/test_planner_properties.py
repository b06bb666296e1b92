"""Planner properties on generated valid plans, through the public entry points only (`plan_with`, the CLI).

For small seeded plans (2-4 waypoints, every waypoint type, hold legs, camera behaviours that cap speeds) and both
backends: planning returns a trajectory or none with a reason, never raises; a returned ``bspline`` trajectory passed
the verifier; a returned ``bilevel`` one ("checkpoints") passed its structural checks and reports its dense excess
truthfully. The samples are re-checked here from the exact pieces, independently of the planners' own verifier: a
different grid (random instants plus every connection), the true corridor cylinders, the per-leg speed ν_i, the
style bounds, C^3 continuity at connections, rest at both ends and on stop waypoints. `plan trajectory` is run on
generated plans too: exit 0 with the contract's samples, or exit 3 with the reason.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from hypothesis import given, settings

from conftest import run_cli
from plan_strategies import valid_plans
from test_fuzz_flightplan import examples  # noqa: F401  (loads the seeded Hypothesis profile)

from cinecopter_ros.flightplan.api import validate_data
from cinecopter_ros.planning.backends import PlannerSettings, plan_with

SMALL_PLANS = valid_plans(min_waypoints=2, max_waypoints=4, max_step=8.0, limits=False, max_speed=4.0)
SETTINGS = PlannerSettings(timeout_s=10.0)
TOL = 1e-6  # relative: rounding of the bounds the planners tighten by 1e-6 themselves


def leg_geometry(prepared, leg: int):
    a = np.asarray(prepared.waypoints[leg - 1].position, float)
    b = np.asarray(prepared.waypoints[leg].position, float)
    return a, b


def corridor_excess(points: np.ndarray, a: np.ndarray, b: np.ndarray, radius: float, eps: float = 1e-3) -> float:
    """How far (m) points leave the cylinder of radius ``radius`` around [a, b] (extended by eps along the axis)."""
    d = float(np.linalg.norm(b - a))
    u = (b - a) / d
    rel = points - a
    along = rel @ u
    lateral = np.linalg.norm(rel - along[:, None] * u, axis=1)
    return float(max(0.0, (lateral - radius).max(), (-eps - along).max(), (along - d - eps).max()))


#: Continuity order L of each backend: C^3 B-splines (thesis ch. 4), C^2 polynomials (thesis §3.5.3).
CONTINUITY = {"bspline": 3, "bilevel": 2}


def recheck(traj, prepared, rng, order: int, relative_excess: dict | None = None) -> dict:
    """Worst figures of the trajectory, recomputed from its pieces; asserts the bounds (with the allowed excess),
    rest (derivatives 1..order zero) on stop waypoints and C^order continuity at the connections."""
    allowed = relative_excess or {}
    lim = prepared.limits
    pieces = traj.pieces
    assert [p.segment for p in pieces] == list(range(1, len(prepared.legs) + 1))
    worst = {"corridor_m": 0.0, "speed": 0.0, "acceleration": 0.0, "jerk": 0.0, "continuity": 0.0}
    for piece in pieces:
        leg = prepared.legs[piece.segment - 1]
        t = np.concatenate(([piece.t0, piece.t1], rng.uniform(piece.t0, piece.t1, 1500)))
        a, b = leg_geometry(prepared, piece.segment)
        pos = piece.evaluate(t, 0)
        if leg.hold > 0:
            assert np.abs(pos - a).max() < 1e-9 and np.abs(piece.evaluate(t, 1)).max() < 1e-9
            assert abs((piece.t1 - piece.t0) - leg.hold) < 1e-9
            continue
        worst["corridor_m"] = max(worst["corridor_m"], corridor_excess(pos, a, b, leg.corridor_radius))
        for derivative, kind, bound in ((1, "speed", leg.speed), (2, "acceleration", lim.max_acceleration),
                                        (3, "jerk", lim.max_jerk)):
            ratio = float(np.linalg.norm(piece.evaluate(t, derivative), axis=1).max() / bound)
            worst[kind] = max(worst[kind], ratio)
            assert ratio <= 1.0 + TOL + allowed.get(kind, 0.0) * (1 + 1e-6), (kind, piece.segment, ratio)
        end = prepared.waypoints[piece.segment]
        if end.type == "stop":
            assert np.linalg.norm(piece.evaluate(piece.t1, 0) - end.position) < 1e-6
            assert max(np.linalg.norm(piece.evaluate(piece.t1, q)) for q in range(1, order + 1)) < 1e-6
        elif end.type == "lock":
            assert np.linalg.norm(piece.evaluate(piece.t1, 0) - end.position) < 1e-6
    for p, q in zip(pieces[:-1], pieces[1:]):
        assert abs(q.t0 - p.t1) < 1e-9
        jump = max(np.linalg.norm(p.evaluate(p.t1, k) - q.evaluate(q.t0, k)) for k in range(order + 1))
        worst["continuity"] = max(worst["continuity"], jump)
    assert worst["continuity"] < 1e-6, worst
    t0 = pieces[0].t0
    assert np.linalg.norm(traj.evaluate(t0, 0) - prepared.waypoints[0].position) < 1e-6
    # the contract's samples are the pieces evaluated at their instants
    samples = traj.sample(0.1)
    assert samples[0]["t"] == 0.0 and abs(samples[-1]["t"] - traj.duration) < 1e-12
    for s in samples[:: max(1, len(samples) // 50)]:
        ts = s["t"] + t0
        piece = pieces[traj.segment_at(ts) - 1]
        assert s["segment"] == piece.segment
        np.testing.assert_allclose(s["position"], piece.evaluate(ts, 0), atol=1e-9)
        np.testing.assert_allclose(s["velocity"], piece.evaluate(ts, 1), atol=1e-9)
    return worst


def check_outcome(backend: str, doc: dict):
    result = validate_data(doc)
    assert result.valid, result.errors
    outcome = plan_with(backend, result.prepared, SETTINGS)  # must not raise
    if outcome.trajectory is None:
        assert outcome.message.strip(), "no trajectory and no reason"
        return None
    traj = outcome.trajectory
    rng = np.random.default_rng(len(result.prepared.legs))
    if backend == "bspline":
        from cinecopter_ros.planning.verifier import verify_trajectory
        assert verify_trajectory(traj, result.prepared).passed, outcome.message
        worst = recheck(traj, result.prepared, rng, CONTINUITY[backend])
        assert worst["corridor_m"] <= 1e-6, worst
    else:
        worst = recheck(traj, result.prepared, rng, CONTINUITY[backend], outcome.dense_excess)
        # the corridor between checkpoints: no worse than the margin the backend reported (m, < 0 outside)
        reported = min(outcome.margins.get("corridor/grid", 0.0), 0.0)
        assert worst["corridor_m"] <= -reported + 1e-6, (worst, outcome.margins)
    return worst


@pytest.mark.timeout(300)
@settings(max_examples=examples(8))
@given(SMALL_PLANS)
def test_bspline_plans_generated_plans_or_says_why(doc):
    check_outcome("bspline", doc)


@pytest.mark.timeout(300)
@settings(max_examples=examples(6))
@given(SMALL_PLANS)
def test_bilevel_plans_generated_plans_or_says_why(doc):
    check_outcome("bilevel", doc)


@pytest.mark.parametrize("backend", ["bspline", "bilevel"])
def test_plan_trajectory_cli_on_a_generated_plan(backend, tmp_path):
    """The CLI on two seeded generated plans: exit 0 with samples inside the corridors and bounds, or exit 3."""
    doc = _seeded_plan(backend)
    path = tmp_path / "plan.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    out = tmp_path / "traj.json"
    proc = run_cli("plan", "trajectory", str(path), "--backend", backend, "--dt", "0.05", "--json", str(out))
    assert proc.returncode in (0, 3), proc.stderr
    assert "Traceback" not in proc.stderr
    if proc.returncode == 3:
        assert "no feasible trajectory: " in proc.stderr
        return
    traj = json.loads(out.read_text())
    prepared = validate_data(doc).prepared
    samples = traj["samples"]
    nu = traj["limits"]["max_speed_per_segment"]
    excess = traj["dense_excess"]
    for s in samples:
        leg = s["segment"]
        a, b = leg_geometry(prepared, leg)
        if prepared.legs[leg - 1].hold == 0:
            assert corridor_excess(np.array([s["position"]]), a, b, prepared.legs[leg - 1].corridor_radius) < 1e-3
            assert np.linalg.norm(s["velocity"]) <= nu[leg - 1] * (1 + TOL + excess["speed"])
        assert np.linalg.norm(s["acceleration"]) <= traj["limits"]["max_acceleration"] * (
            1 + TOL + excess["acceleration"])
    assert np.linalg.norm(samples[0]["velocity"]) < 1e-9 and np.linalg.norm(samples[-1]["velocity"]) < 1e-6


def _seeded_plan(backend: str) -> dict:
    """A fixed generated plan: Hypothesis' example() is not seeded, so draw with a seeded random instead."""
    from hypothesis import find, HealthCheck, settings as hsettings

    return find(SMALL_PLANS, lambda d: len(d["waypoints"]) == (4 if backend == "bspline" else 3),
                settings=hsettings(database=None, derandomize=True, max_examples=200,
                                   suppress_health_check=list(HealthCheck)))
