"""One representation of a plan in flight: the FlightPlan message read back through the one converter gives the plan
the server validated (same camera references, same planner input), and the live-amendment rules on it (no ROS
graph: messages built in process)."""
from __future__ import annotations

import numpy as np
import pytest

from cinecopter_ros.camera.track import camera_references
from cinecopter_ros.flightplan.accepted import disagreement
from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.mission.amendment import splice_point
from cinecopter_ros.mission.splice_timing import PUBLISH_MARGIN, SPLICE_BUDGETS_S, MissionClock, splice_budget
from cinecopter_ros.mission.updates import TrajectoryUpdate
from cinecopter_ros.profiles import load_profile
from cinecopter_ros.ros.flightplan_msgs import plan_from_msg, plan_to_msg

from conftest import ROOT, example_plan_params, plan_once


def accepted(name: str, edit=None, plan_id: str = "plan-0001"):
    text = (ROOT / "config/plans" / name).read_text()
    result = parse_and_validate(text)
    assert result.valid, result.errors
    if edit is not None:
        edit(result.plan)
        from cinecopter_ros.flightplan.api import save
        result = parse_and_validate(save(result.plan))
        assert result.valid, result.errors
    return result, plan_from_msg(plan_to_msg(result, plan_id, text))


@pytest.mark.parametrize("name", example_plan_params(["example1.yaml", "benchmark2.yaml", "panorama.yaml"]))
def test_the_message_gives_back_the_validated_plan(name):
    result, plan = accepted(name)
    assert plan.plan_id == "plan-0001" and plan.drone == result.drone
    a, b = result.prepared, plan.prepared
    np.testing.assert_allclose(a.positions, b.positions)
    assert [w.type for w in a.waypoints] == [w.type for w in b.waypoints]
    assert [(l.speed, l.corridor_radius, l.hold) for l in a.legs] == [(l.speed, l.corridor_radius, l.hold) for l in b.legs]
    assert a.limits == b.limits
    traj = plan_once("bspline", a).trajectory
    profile = load_profile(result.drone)
    ref, got = camera_references(result.plan, traj, profile), camera_references(plan.plan, traj, profile)
    for axis in ("yaw", "pitch", "roll", "zoom", "raw_yaw"):
        np.testing.assert_allclose(getattr(got, axis), getattr(ref, axis), atol=1e-9, err_msg=axis)


def _approx_tree(obj):
    if isinstance(obj, dict):
        return {k: _approx_tree(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_approx_tree(v) for v in obj]
    return pytest.approx(obj, abs=1e-9) if isinstance(obj, (int, float)) and not isinstance(obj, bool) else obj


@pytest.mark.parametrize("name", sorted(p.name for p in (ROOT / "config/plans").glob("*.yaml")))
def test_every_camera_behaviour_survives_the_message(name):
    """Each axis of each leg, written back as the plan writes it: kind, values, point or not, followed subject."""
    result, plan = accepted(name)
    for i, (w, v) in enumerate(zip(result.plan.waypoints[1:], plan.plan.waypoints[1:]), start=1):
        for axis in ("yaw", "pitch", "roll", "zoom"):
            a = w.segment.camera.axis(axis) if w.segment.camera else None
            b = v.segment.camera.axis(axis)
            want = None if a is None else a.to_obj()
            got = None if b is None else b.to_obj()
            if want == "tangent":  # a bare "tangent": its absent offset travels as 0
                want = {want: {"offset": 0.0}}
            if isinstance(want, dict) and "poi" in want and "offset" not in want["poi"]:
                got["poi"].pop("offset", None)
            assert got == _approx_tree(want), (i, axis, got, want)


def test_a_message_without_its_structure_is_refused_by_name():
    from cinecopter_msgs.msg import FlightPlan
    with pytest.raises(ValueError, match="plan-0009: 0 waypoints and 0 segments"):
        plan_from_msg(FlightPlan(plan_id="plan-0009", plan_text="format: x"))


def test_amendments_may_change_only_the_waypoints_not_flown_yet():
    _, flown = accepted("benchmark2.yaml")
    n = len(flown.plan.waypoints)

    def move(i, d):
        def edit(plan):
            w = plan.waypoints[i]
            w.position = tuple(np.add(w.position, d).tolist())
        return edit

    _, moved_last = accepted("benchmark2.yaml", move(n - 2, [3.0, 0.0, 0.0]))
    assert disagreement(flown.plan, moved_last.plan, 1) is None
    why = disagreement(flown.plan, moved_last.plan, n - 2)
    assert why.startswith(f"waypoint {n - 2} moved by 3.000 m")
    _, nudged = accepted("benchmark2.yaml", move(1, [0.005, 0.0, 0.0]))
    assert disagreement(flown.plan, nudged.plan, 2) is None  # within 0.01 m


def test_splice_point_is_the_reference_state_on_the_leg_flown_then():
    _, flown = accepted("benchmark2.yaml")
    n = len(flown.plan.waypoints)
    traj = plan_once("bspline", flown.prepared).trajectory
    base = TrajectoryUpdate(flown.plan_id, traj, len(traj.pieces), True)

    def move_last(plan):
        w = plan.waypoints[n - 2]
        w.position = tuple(np.add(w.position, [0.0, 3.0, 0.0]).tolist())
    _, amended = accepted("benchmark2.yaml", move_last, "plan-0002")
    earliest = 0.2 * traj.duration
    point = splice_point(base, flown, amended, earliest)
    # at the first waypoint passage from the earliest instant on: the end of the piece flown then
    j = next(i for i, p in enumerate(traj.pieces) if p.t1 >= earliest)
    t = traj.pieces[j].t1
    assert point.time == t and point.leg == traj.pieces[j + 1].segment == traj.pieces[j].segment + 1
    assert point.following == tuple(traj.pieces[j + 1:])  # the first window's guess
    for order in range(4):
        np.testing.assert_allclose(point.state[order], traj.evaluate(t, order), atol=1e-9)
    w = flown.prepared.waypoints[point.leg - 1]  # passed: on a lock waypoint, inside a sphere waypoint's radius
    assert np.linalg.norm(point.state[0] - w.position) <= (w.radius if w.type == "sphere" else 0.0) + 1e-6
    late = splice_point(base, flown, amended, traj.pieces[[p.segment for p in traj.pieces].index(n - 2)].t0 + 0.1)
    assert isinstance(late, str) and late.startswith("too late to splice before waypoint") \
        and f"waypoint {n - 2} moved by 3.000 m" in late
    assert "ends at" in splice_point(base, flown, amended, traj.duration + 1.0)


def test_mission_clock_extrapolates_at_the_measured_pace():
    clock = MissionClock()
    assert not clock.flying(0.0)
    clock.on_feedback("p1", 10.0, wall=100.0)
    clock.on_feedback("p1", 15.0, wall=101.0)  # a graph at 5x real time
    assert clock.rate == pytest.approx(5.0) and clock.flying(101.5) and not clock.flying(103.0)
    assert clock.now(101.2) == pytest.approx(16.0)
    earliest = clock.earliest_splice(101.0, latency_s=0.2)
    assert earliest == pytest.approx(15.0 + 5.0 * 2.0 * 0.2 + PUBLISH_MARGIN)
    assert clock.in_time(101.0, earliest) and not clock.in_time(101.0 + 0.5, earliest)
    # at 5x real time the 2.0 + 0.3 - 0.15 s of trajectory time left are 0.43 s of wall time to plan in
    assert clock.wall_left(101.0, earliest) == pytest.approx(0.43)
    assert clock.wall_left(101.0 + 0.5, earliest) == 0.0


def test_mission_clock_measures_the_pace_over_a_second_of_bunched_feedbacks():
    """Feedbacks every 0.1 s of trajectory time at real time, one delivered late so that two arrive 5 ms apart:
    the pace between those two alone is 20x; over the last second of feedbacks it stays real time. A hold (the
    trajectory time standing still) and a new mission (it restarts at 0) change nothing of the pace."""
    clock = MissionClock()
    walls = [100.0 + 0.1 * i for i in range(12)]
    walls[10] = walls[11] - 0.005  # late, then bunched with the next
    for i, wall in enumerate(walls):
        clock.on_feedback("p1", 0.1 * i, wall=wall)
        assert 0.5 < clock.rate < 2.0, (i, clock.rate)
    assert clock.rate == pytest.approx(1.0, rel=0.02)
    for k in range(5):  # a hold
        clock.on_feedback("p1", 1.1, wall=101.2 + 0.1 * k)
    clock.on_feedback("p2", 0.0, wall=101.7)
    assert clock.rate == pytest.approx(1.0, rel=0.02)
    for k in range(1, 12):  # the next mission, at 3x real time
        clock.on_feedback("p2", 0.3 * k, wall=101.7 + 0.1 * k)
    assert clock.rate == pytest.approx(3.0, rel=0.02)


def test_a_splices_solve_budget_covers_the_wall_time_left_from_a_few_limits():
    assert splice_budget(0.11, 10.0) == SPLICE_BUDGETS_S[0]
    assert splice_budget(0.0, 10.0) == SPLICE_BUDGETS_S[0]
    assert splice_budget(0.6, 10.0) == 1.0 and splice_budget(1.0, 10.0) == 1.0
    assert splice_budget(4.5, 10.0) == 10.0 and splice_budget(4.5, 3.0) == 3.0 and splice_budget(0.3, 0.4) == 0.4


def test_a_splice_on_a_leg_whose_speed_drops_below_the_speed_flown_is_refused_by_name():
    _, flown = accepted("benchmark2.yaml")
    traj = plan_once("bspline", flown.prepared).trajectory
    base = TrajectoryUpdate(flown.plan_id, traj, len(traj.pieces), True)

    def slow(plan):
        for w in plan.waypoints[1:]:
            if w.segment.speed:
                w.segment.speed = w.segment.speed / 4
    _, amended = accepted("benchmark2.yaml", slow, "plan-0002")
    t_grid = np.linspace(0.0, traj.duration, 2000)
    t = float(t_grid[np.argmax(np.linalg.norm(traj.evaluate(t_grid, 1), axis=1))])  # where it flies fastest
    why = splice_point(base, flown, amended, t)
    assert isinstance(why, str) and "above that leg's amended speed" in why, why


def test_a_splice_in_the_last_committed_piece_falls_on_its_end_a_committed_waypoint_passage():
    """The planner plans the plan flown until the earliest splice is committed; the earliest instant then falls in
    the last committed piece, whose end is a constrained waypoint the next horizon step restarts from: the splice
    goes there, not mid-leg (a mid-leg splice has only a brake-to-rest guess: offline, 4 of 6 such splices of a
    26-waypoint walk planned, 5 of 16 in an earlier survey)."""
    _, flown = accepted("benchmark2.yaml")
    traj = plan_once("bspline", flown.prepared).trajectory
    pieces = traj.pieces
    k = next(i for i in range(2, len(pieces) - 1) if pieces[i].segment != pieces[i - 1].segment
             and getattr(pieces[i], "kind", "bspline") != "hold" and getattr(pieces[i - 1], "kind", "") != "hold")
    base = TrajectoryUpdate(flown.plan_id, traj, k, False)  # pieces 0..k-1 committed
    assert base.committed_end == pytest.approx(pieces[k - 1].t1)
    _, amended = accepted("benchmark2.yaml", plan_id="plan-0002")
    point = splice_point(base, flown, amended, 0.5 * (pieces[k - 1].t0 + pieces[k - 1].t1))
    assert not isinstance(point, str), point
    assert point.time == pytest.approx(pieces[k - 1].t1, abs=1e-12) and point.leg == pieces[k].segment
    assert point.following[0] is pieces[k]


def test_a_splice_in_the_last_few_centimetres_before_the_final_waypoint_is_refused_by_name():
    _, flown = accepted("example1.yaml")
    traj = plan_once("bspline", flown.prepared).trajectory
    base = TrajectoryUpdate(flown.plan_id, traj, len(traj.pieces), True)
    _, amended = accepted("example1.yaml", plan_id="plan-0002")
    end = np.asarray(flown.prepared.positions[-1], float)
    t_grid = np.linspace(traj.pieces[-1].t0, traj.duration, 4000)
    t = float(t_grid[np.argmax(np.linalg.norm(traj.evaluate(t_grid) - end, axis=1) < 0.03)])
    why = splice_point(base, flown, amended, t)
    assert isinstance(why, str) and f"reaches waypoint {len(flown.prepared.positions) - 1}" in why, why
