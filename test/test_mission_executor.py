"""Mission executor core: approach leg, flight, hold, cancel = smooth brake to hover (no ROS)."""
from __future__ import annotations

import numpy as np
import pytest

from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.flightplan.prepared import Limits
from cinecopter_ros.mission.executor import FlightInputs, HeadingProfile, MissionExecutor
from cinecopter_ros.mission.latch import FlightLatch
from cinecopter_ros.mission.motions import brake_trajectory
from cinecopter_ros.mission.splice import spliced
from cinecopter_ros.mission.updates import TrajectoryUpdate
from cinecopter_ros.planning.trajectory import Trajectory

from conftest import ROOT, plan_once

LIMITS = Limits(1.0, 0.3, 0.5)


@pytest.fixture(scope="module")
def trajectory():
    result = parse_and_validate((ROOT / "config/plans/example1.yaml").read_text())
    outcome = plan_once("bspline", result.prepared)
    assert outcome.trajectory is not None, outcome.message
    return outcome.trajectory


def run(ex: MissionExecutor, t0: float, t1: float, dt: float = 0.01):
    refs = []
    for t in np.arange(t0, t1, dt):
        refs.append((t, ex.reference(t)))
    return refs


def test_far_start_flies_an_approach_leg_first(trajectory):
    ex = MissionExecutor(FlightInputs.whole("p1", trajectory), LIMITS)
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
    ex = MissionExecutor(FlightInputs.whole("p1", trajectory), LIMITS)
    w0 = trajectory.evaluate(trajectory.pieces[0].t0)
    ex.start(5.0, w0 + np.array([0.2, 0.2, 0.1]), 0.0)  # 0.3 m away: no approach leg
    assert ex.phase == "flight"
    mid = ex.reference(5.0 + trajectory.duration / 2)
    assert mid.trajectory_time == pytest.approx(trajectory.duration / 2)
    assert ex.progress(5.0 + trajectory.duration / 2) == pytest.approx(0.5)
    assert ex.next_waypoint(0.0) == 1


def test_a_mission_the_autopilot_refuses_is_abandoned_at_rest_where_the_drone_hovers(trajectory):
    """mission/autopilot_watch.py on the autopilot's own status values (nodes/simulator.py), then the abandonment."""
    from cinecopter_ros.mission.autopilot_watch import last_flown, refused_references

    refusing = {"failsafe": "true", "failsafe_since": "12.5000",
                "last_rejected_reference": "/mission/flat_setpoint: holding_last_safe_setpoint:jump"}
    assert "hovers on its failsafe since t = 12.50 s" in refused_references(refusing, 13.6, 10.0)
    assert refused_references(refusing, 13.4, 10.0) is None  # not a second yet: a lapse it may recover from
    assert refused_references(refusing, 20.0, 13.0) is None  # engaged before this mission began
    assert refused_references(dict(refusing, failsafe="false"), 20.0, 10.0) is None
    # hovering while waiting for the first reference (nothing refused) is no reason, nor a stale NaN refusal
    assert refused_references(dict(refusing, last_rejected_reference=""), 20.0, 10.0) is None
    assert refused_references(dict(refusing, last_rejected_reference="holding_last_safe_setpoint:non_finite"),
                              20.0, 10.0) is None
    assert refused_references(dict(refusing, failsafe_since=""), 20.0, 10.0) is None

    ex = MissionExecutor(FlightInputs.whole("p1", trajectory), LIMITS)
    ex.start(0.0, trajectory.evaluate(trajectory.pieces[0].t0), 0.0)
    assert ex.reference(4.0).phase == "flight"
    hover = np.array([3.0, -1.0, 4.0])
    # the references went on to 4.0 s; the autopilot flew them until 3.2 s: the hold is where the drone is
    ex.abandon("the autopilot hovers on its failsafe", hover, 0.4, 3.2)
    assert ex.finished and not ex.succeeded and ex.abandoned
    ref = ex.reference(4.51)
    np.testing.assert_allclose(ref.position, hover)
    assert ref.phase == "hold" and not np.any(ref.velocity) and ref.heading == pytest.approx(0.4)
    assert ref.trajectory_time == pytest.approx(3.2)
    assert last_flown({"last_setpoint_stamp": "3.2000"}, 9.0) == 3.2 and last_flown({}, 9.0) == 9.0


def test_cancel_brakes_smoothly_to_a_hover(trajectory):
    ex = MissionExecutor(FlightInputs.whole("p1", trajectory), LIMITS)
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


# -- online planning: streaming updates, provisional tails, splices (interfaces.md §2.1) -------------------------

def stop_at(traj: Trajectory, t: float, segment: int | None = None) -> Trajectory:
    """A real stop from the reference state of ``traj`` at ``t`` (the executor's brake), on ``traj``'s time axis."""
    state = traj.derivatives(t, 4)
    brake = brake_trajectory(state, LIMITS, 2.0)
    piece = brake.pieces[0].shifted(t - brake.pieces[0].t0)
    piece.segment = int(traj.segment_at(t)) if segment is None else segment
    return Trajectory([piece], max_acceleration=LIMITS.max_acceleration, max_jerk=LIMITS.max_jerk,
                      max_snap=LIMITS.max_snap)


def streamed(traj: Trajectory, committed: int, plan_id: str = "p1") -> TrajectoryUpdate:
    """The first ``committed`` pieces of ``traj``, then a provisional tail ending at rest."""
    end = traj.pieces[committed - 1].t1
    tail = stop_at(traj, end).pieces
    return TrajectoryUpdate(plan_id, Trajectory(list(traj.pieces[:committed]) + tail), committed, False)


def inputs(update: TrajectoryUpdate, flown: Trajectory | None = None) -> FlightInputs:
    flown = flown or update.trajectory
    return FlightInputs(update, flown, HeadingProfile(flown))


def fly(ex: MissionExecutor, t0: float, t1: float, on_tick=None, dt: float = 0.01):
    refs = []
    for t in np.arange(t0, t1, dt):
        if on_tick:
            on_tick(t)
        refs.append(ex.reference(t))
    return refs


def steps(refs) -> np.ndarray:
    """Largest step between consecutive references of position, velocity, acceleration, jerk."""
    out = []
    for name in ("position", "velocity", "acceleration", "jerk"):
        v = np.array([getattr(r, name) for r in refs])
        out.append(np.linalg.norm(np.diff(v, axis=0), axis=1).max())
    return np.array(out)


def test_streaming_updates_fly_seamlessly_and_never_use_a_tail(trajectory):
    n = len(trajectory.pieces)
    ex = MissionExecutor(inputs(streamed(trajectory, 1)), LIMITS)
    ex.start(0.0, trajectory.evaluate(0.0))
    published = [1]

    def planner_ahead(t):  # a new window committed one piece ahead of the drone
        k = published[0]
        if k < n and t > trajectory.pieces[k - 1].t1 - 1.0:
            k += 1
            update = TrajectoryUpdate("p1", trajectory, n, True) if k == n else streamed(trajectory, k)
            assert ex.amend(inputs(update), t) is None
            published[0] = k

    refs = fly(ex, 0.0, trajectory.duration + 1.0, planner_ahead)
    assert ex.succeeded and ex.provisional_tails == 0 and not ex.stopped_short
    np.testing.assert_allclose(refs[-1].position, trajectory.evaluate(trajectory.pieces[-1].t1), atol=1e-9)
    # the streamed flight is the whole trajectory, instant by instant
    t = np.arange(0.0, trajectory.duration, 0.01)
    flown = np.array([r.position for r in refs[:len(t)]])
    np.testing.assert_allclose(flown, trajectory.evaluate(t), atol=1e-9)


def test_a_planner_that_falls_behind_leaves_the_drone_at_rest_on_the_tail(trajectory):
    update = streamed(trajectory, 1)
    ex = MissionExecutor(inputs(update), LIMITS)
    ex.start(0.0, trajectory.evaluate(0.0))
    refs = fly(ex, 0.0, update.end + 2.0)
    assert ex.provisional_tails == 1 and ex.stopped_short and ex.finished and not ex.succeeded
    assert ex.progress(update.end + 2.0) < 1.0
    last = refs[-1]
    assert np.linalg.norm(last.velocity) == 0.0
    # at rest where the tail ends: the brake from the committed end, continuous all the way
    np.testing.assert_allclose(last.position, update.trajectory.evaluate(update.end), atol=1e-9)
    assert steps(refs)[0] < 2.5 * 0.01
    # an update arriving once the drone flies the tail is refused: the tail is flown to rest
    late = streamed(trajectory, 2)
    ex2 = MissionExecutor(inputs(update), LIMITS)
    ex2.start(0.0, trajectory.evaluate(0.0))
    t_tail = update.committed_end + 0.5
    fly(ex2, 0.0, t_tail)
    assert ex2.provisional_tails == 1
    assert "provisional tail" in ex2.amend(inputs(late), t_tail)


def test_a_lockstep_simulation_waits_for_the_planner_at_the_committed_end(trajectory):
    """The caller (a simulator in lockstep) holds the clock while awaits_planner: no tail, the whole plan flown."""
    n = len(trajectory.pieces)
    ex = MissionExecutor(inputs(streamed(trajectory, 1)), LIMITS)
    ex.start(0.0, trajectory.evaluate(0.0))
    refs, waits, t, k = [], 0, 0.0, 1
    while not ex.finished:
        if ex.awaits_planner(t):
            waits += 1  # time does not advance: the planner delivers the next window meanwhile
            assert t > ex.update.committed_end
            k += 1
            update = TrajectoryUpdate("p1", trajectory, n, True) if k == n else streamed(trajectory, k)
            assert ex.amend(inputs(update), t) is None
            continue
        refs.append(ex.reference(t))
        t += 0.01
    assert waits == n - 1 and ex.succeeded and ex.provisional_tails == 0
    tt = np.arange(0.0, trajectory.duration, 0.01)
    np.testing.assert_allclose(np.array([r.position for r in refs[:len(tt)]]), trajectory.evaluate(tt), atol=1e-9)
    # never once the drone is on a tail, nor for a complete plan, nor before the flight
    late = MissionExecutor(inputs(streamed(trajectory, 1)), LIMITS)
    late.start(0.0, trajectory.evaluate(0.0))
    end = late.update.committed_end
    assert not late.awaits_planner(end - 0.01)
    late.reference(end - 0.01)
    assert late.awaits_planner(end + 0.01)
    late.reference(end + 0.01)  # flown anyway (the caller gave up waiting): the tail
    assert late.on_tail and not late.awaits_planner(end + 0.02)
    whole = MissionExecutor(FlightInputs.whole("p1", trajectory), LIMITS)
    whole.start(0.0, trajectory.evaluate(0.0))
    assert not any(whole.awaits_planner(x) for x in np.arange(0.0, trajectory.duration, 0.1))


def test_a_splice_switches_at_its_time_without_a_jump(trajectory):
    ex = MissionExecutor(FlightInputs.whole("p1", trajectory), LIMITS)
    ex.start(0.0, trajectory.evaluate(0.0))
    t_s = 0.45 * trajectory.duration
    new = stop_at(trajectory, t_s)  # the amended plan: stop where the drone is at the splice
    update = TrajectoryUpdate("p2", new, 1, True, splice_from="p1", splice_time=t_s)
    refs = fly(ex, 0.0, t_s - 1.0)
    assert ex.amend(inputs(update, spliced(trajectory, new)), t_s - 1.0) is None
    assert ex.plan_id == "p1"
    refs += fly(ex, t_s - 1.0, new.pieces[-1].t1 + 1.0)
    assert ex.plan_id == "p2" and ex.succeeded
    s = steps(refs)
    # every derivative continuous through the splice: steps of a smooth flight sampled every 10 ms
    bounds = np.array([max(trajectory.speed_limits), LIMITS.max_acceleration, LIMITS.max_jerk, LIMITS.max_snap]) * 0.01
    assert np.all(s <= bounds * 1.05), (s, bounds)
    np.testing.assert_allclose(refs[-1].position, new.evaluate(new.pieces[-1].t1), atol=1e-9)


def test_a_late_splice_is_refused_and_the_last_of_two_amendments_wins(trajectory):
    ex = MissionExecutor(FlightInputs.whole("p1", trajectory), LIMITS)
    ex.start(0.0, trajectory.evaluate(0.0))
    fly(ex, 0.0, 10.0)
    late = TrajectoryUpdate("p2", stop_at(trajectory, 9.0), 1, True, "p1", 9.0)
    assert "too late" in ex.amend(inputs(late), 10.0)
    a = TrajectoryUpdate("p3", stop_at(trajectory, 12.0), 1, True, "p1", 12.0)
    b = TrajectoryUpdate("p4", stop_at(trajectory, 11.0), 1, True, "p1", 11.0)
    assert ex.amend(inputs(a), 10.0) is None and ex.amend(inputs(b), 10.0) is None
    fly(ex, 10.0, 40.0)
    assert ex.plan_id == "p4" and ex.finished
    np.testing.assert_allclose(ex.hold_reference.position, b.trajectory.evaluate(b.end), atol=1e-9)
    foreign = TrajectoryUpdate("p5", stop_at(trajectory, 50.0), 1, True, "p9", 50.0)
    assert "not the flight" in MissionExecutor(FlightInputs.whole("p1", trajectory), LIMITS).amend(inputs(foreign), 0)


def test_splice_keeps_the_replaced_trajectory_until_the_splice(trajectory):
    t_s = 7.3  # inside a B-spline piece, between its knots
    new = stop_at(trajectory, t_s)
    joined = spliced(trajectory, new)
    t = np.linspace(0.0, t_s - 1e-6, 500)
    for order in range(4):
        np.testing.assert_allclose(joined.evaluate(t, order), trajectory.evaluate(t, order), atol=1e-8)
    after = np.linspace(t_s, new.pieces[-1].t1, 200)
    np.testing.assert_allclose(joined.evaluate(after), new.evaluate(after), atol=1e-12)
    assert joined.segment_at(t_s - 0.1) == trajectory.segment_at(t_s - 0.1)


def test_latch_resolves_goals_and_joins_a_chain_of_splices(trajectory):
    latch = FlightLatch()
    assert latch.resolve("", True).reason == "no plan id given and no active plan"
    latch.on_status("p1", "planning", "bspline backend")
    assert "planner state: planning" in latch.resolve("p1", True).reason
    latch.on_trajectory(TrajectoryUpdate("p1", trajectory, len(trajectory.pieces), True))
    assert latch.resolve("p1", False).reason.startswith("no /drone/odom")
    assert latch.resolve("p1", True).plan_id == "p1"
    a = stop_at(trajectory, 10.0)
    latch.on_trajectory(TrajectoryUpdate("p2", a, 1, True, "p1", 10.0))
    assert latch.resolve("p2", True).plan_id == "p2"
    flown = latch.flown("p2")
    assert flown is latch.flown("p2")  # joined once per publication
    np.testing.assert_allclose(flown.evaluate(5.0), trajectory.evaluate(5.0), atol=1e-9)
    np.testing.assert_allclose(flown.evaluate(a.pieces[-1].t1), a.evaluate(a.pieces[-1].t1), atol=1e-9)
    latch.on_trajectory(TrajectoryUpdate("p3", a, 1, True, "p9", 10.0))  # splices a trajectory never heard
    assert latch.resolve("p3", True).reason.startswith("no trajectory for plan p3")


def test_references_along_a_stream_are_rebuilt_only_when_the_drone_nears_their_end(trajectory, monkeypatch):
    import cinecopter_ros.mission.latch as latch_module

    monkeypatch.setattr(latch_module, "REFERENCE_LOOKAHEAD", 3.0)
    latch = FlightLatch()
    built = []

    def heading(plan, traj):
        built.append(traj.pieces[-1].t1)
        return HeadingProfile(traj)

    first = streamed(trajectory, 1)
    latch.on_trajectory(first)
    latch.inputs("p1", heading)
    latch.on_trajectory(streamed(trajectory, 2))
    kept = latch.inputs("p1", heading, drone_time=0.5)  # far from where the first references stop being valid
    assert len(built) == 1 and kept.update.committed == 2 and kept.trajectory.pieces[1].t1 == trajectory.pieces[1].t1
    latch.on_trajectory(streamed(trajectory, 2))
    latch.inputs("p1", heading, drone_time=first.committed_end - 1.0)  # nearing it: rebuilt
    assert len(built) == 2
    latch.on_trajectory(TrajectoryUpdate("p1", trajectory, len(trajectory.pieces), True))
    latch.inputs("p1", heading, drone_time=0.0)  # complete: always rebuilt
    assert len(built) == 3 and built[-1] == trajectory.pieces[-1].t1


@pytest.mark.parametrize("late", [0.0, 0.005, 0.012, 0.017, 0.25])
def test_the_first_reference_flown_after_the_preroll_is_at_most_one_period_in(trajectory, late):
    """The camera lets the drone go ``late`` seconds after the pre-roll's time (it reaches the shot's start then):
    the trajectory starts on the tick grid without skipping a period. Starting from the pre-roll's end when the
    camera let go 10-20 ms after it put the first reference two periods in: from rest, jerk stepped by
    2 s_max dt (a live-amendment flight test saw 0.0100 m/s^3 in 10 ms against s_max dt = 0.005)."""
    ex = MissionExecutor(FlightInputs.whole("p1", trajectory), LIMITS)
    w0 = trajectory.evaluate(trajectory.pieces[0].t0)
    ex.start(10.0, w0, preroll=0.503)
    ticks = 10.0 + 0.01 * np.arange(1, 400)
    refs = []
    for t in ticks:
        if t >= ex.preroll.end + late:
            ex.preroll.aligned = ex.preroll.reference_still = True
        refs.append(ex.reference(t))
    flown = [r for r in refs if r.phase == "flight"]
    assert flown and 0.0 <= flown[0].trajectory_time <= 0.01 + 1e-9
    ttime = np.array([r.trajectory_time for r in refs])
    assert np.diff(ttime).max() <= 0.01 + 1e-9
    jerk = np.array([r.jerk for r in refs])
    assert np.linalg.norm(np.diff(jerk, axis=0), axis=1).max() <= LIMITS.max_snap * 0.01 * (1 + 1e-6)
