"""Streaming receding-horizon planning (planning/streaming.py): updates, committed prefix, provisional tail, splice."""
from __future__ import annotations

import numpy as np
import pytest

from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.planning.backends import PlannerSettings, plan_with
from cinecopter_ros.planning.random_walk import walk_plan
from cinecopter_ros.planning.streaming import StartState, plan_stream
from cinecopter_ros.planning.verifier import verify_pieces, verify_trajectory

from conftest import ROOT

# Behaviour, not speed: a per-solve time-out far above any solve, so a loaded machine cannot turn a solve into a
# fallback (the speed is scripts/bench horizon's).
H3 = PlannerSettings(horizon=3, timeout_s=300.0)


def load(name):
    return parse_and_validate((ROOT / "config" / "plans" / f"{name}.yaml").read_text()).prepared


def piece_key(p):
    if hasattr(p, "knots"):
        return (p.segment, tuple(np.round(p.knots, 12)), tuple(np.round(p.control_points.ravel(), 12)))
    return (p.segment, round(p.t0, 12), round(p.t1, 12), tuple(np.round(p.coefficients.ravel(), 12)))


def check_stream(updates, prepared, backend, continuity):
    """Every update verified, its committed prefix frozen, its provisional tail at rest on a waypoint."""
    N = len(prepared.legs)
    frozen = []
    for k, u in enumerate(updates, start=1):
        assert u.trajectory is not None, u.message
        pieces = u.trajectory.pieces
        assert u.step == k and u.iterations >= 0 and u.step_time_s > 0
        # committed pieces never change: the previous update's committed ones are a prefix of this one
        keys = [piece_key(p) for p in pieces]
        assert keys[:len(frozen)] == frozen
        assert u.committed >= len(frozen) and u.committed <= len(pieces)
        frozen = keys[:u.committed]
        assert u.complete == (k == len(updates))
        rep = verify_pieces(pieces, prepared, continuity_order=continuity, eps_corr=1e-3 if backend == "bspline"
                            else 0.0, check_control_points=backend == "bspline", end_at_rest=True)
        structural = [n for n in rep.margins if n.startswith(("waypoint", "continuity", "provisional"))]
        assert all(rep.margins[n] >= -rep.allowance(n) for n in structural), rep.summary()
        if backend == "bspline":
            assert rep.passed, rep.summary()
        end = pieces[-1]
        assert np.linalg.norm(end.evaluate(end.t1, 0) - prepared.positions[end.segment]) < 1e-6
        for q in range(1, continuity + 1):
            assert np.linalg.norm(end.evaluate(end.t1, q)) < 1e-6
        assert not u.fallback
        assert set(u.dense_excess) >= {"speed", "acceleration", "jerk", "corridor"}
    last = updates[-1]
    assert last.complete and last.committed == len(last.trajectory.pieces) == N


@pytest.mark.parametrize("seed, steps", [(3, 20), pytest.param(1, 48, marks=pytest.mark.slow)])
def test_a_horizon_step_whose_rebuilt_snap_rides_its_bound_keeps_its_start_and_flies_on(seed, steps):
    """100-waypoint walks, seeds 3 and 1: at steps 18 and 47 the snap rebuilt from the position points of the
    window's last piece (knot steps 0.06 s) exceeded the bound that held on the NLP's lifted points by 7.5e-7 and
    1.9e-6 relative, beyond the derivative margin of 1e-6 then. The common time stretch that removed it also scaled
    the window's constrained start, a jerk jump of 5.4e-7 and 9.2e-7 at the join; the verifier rejected the window,
    and the step fell back to a stop at that waypoint. With the margin above that excess no step falls back."""
    import itertools

    prepared = walk_plan(100, seed)
    updates = list(itertools.islice(plan_stream("bspline", prepared, H3), steps))
    assert [u.step for u in updates] == list(range(1, steps + 1))
    assert [u.step for u in updates if u.fallback] == []
    last = updates[-1].trajectory
    rep = verify_pieces(last.pieces, prepared, continuity_order=3, eps_corr=1e-3, check_control_points=True,
                        end_at_rest=True)
    assert rep.passed, rep.summary()
    assert rep.margins["continuity"] >= -rep.allowance("continuity")


@pytest.mark.slow
def test_bspline_stream_matches_the_horizon_solution():
    prep = load("benchmark2")
    updates = list(plan_stream("bspline", prep, H3))
    assert len(updates) == len(prep.legs) - 3 + 1  # one solve per step: linear in the number of legs
    check_stream(updates, prep, "bspline", 3)
    ref = plan_with("bspline", prep, H3).trajectory
    final = updates[-1].trajectory
    assert final.duration == pytest.approx(ref.duration, rel=1e-12)
    t = np.linspace(0, ref.duration, 777)
    assert np.abs(final.evaluate(t, 0) - ref.evaluate(t, 0)).max() < 1e-9
    assert verify_trajectory(final, prep).passed
    # the whole-plan publication in one update
    whole = list(plan_stream("bspline", prep, PlannerSettings(horizon=0, timeout_s=300.0)))
    assert len(whole) == 1 and whole[0].complete and whole[0].committed == len(prep.legs)


def test_bilevel_stream_matches_the_horizon_solution():
    prep = walk_plan(8, seed=3)
    updates = list(plan_stream("bilevel", prep, H3))
    assert len(updates) == len(prep.legs) - 3 + 1
    check_stream(updates, prep, "bilevel", 2)
    ref = plan_with("bilevel", prep, H3).trajectory
    assert updates[-1].trajectory.duration == pytest.approx(ref.duration, rel=1e-9)


@pytest.mark.parametrize("backend,continuity", [("bspline", 3), ("bilevel", 2)])
def test_splice_from_a_mid_leg_state_is_continuous_in_p_v_a_j(backend, continuity):
    prep = walk_plan(7, seed=5)
    base = list(plan_stream(backend, prep, H3))[-1].trajectory
    leg = 3
    piece = base.pieces[leg - 1]
    t_s = piece.t0 + 0.4 * (piece.t1 - piece.t0)
    start = StartState.on(base, t_s)
    assert start.leg == leg
    updates = list(plan_stream(backend, prep, H3, start))
    check_splice = updates[-1]
    assert check_splice.complete and not check_splice.fallback, check_splice.message
    for u in updates:
        first = u.trajectory.pieces[0]
        assert first.segment == leg and first.t0 == pytest.approx(t_s, abs=1e-12)
        # position, velocity, acceleration and jerk (the bi-level backend is C^2: up to the acceleration)
        d_new = u.trajectory.derivatives(t_s, continuity + 1)
        d_old = base.derivatives(t_s, continuity + 1)
        assert np.abs(d_new - d_old).max() < 1e-7, (d_new, d_old)
    traj = check_splice.trajectory
    assert [p.segment for p in traj.pieces] == list(range(leg, len(prep.legs) + 1))
    # inside the ORIGINAL corridor of the partial leg, and every constraint of the rest
    rep = verify_pieces(traj.pieces, prep, continuity_order=continuity, eps_corr=1e-3 if backend == "bspline" else 0,
                        check_control_points=backend == "bspline", start_state=start.gamma().T[:continuity + 1])
    assert rep.margins["start_state"] >= 0 and rep.margins["continuity"] >= 0, rep.summary()
    if backend == "bspline":
        assert rep.passed, rep.summary()
        assert rep.margins["corridor/control_points"] >= 0
    else:
        assert check_splice.dense_excess["corridor"] < 0.05


@pytest.mark.parametrize("backend,module", [("bspline", "cinecopter_ros.planning.horizon"),
                                             ("bilevel", "cinecopter_ros.planning.bilevel.solve")])
def test_a_splices_first_window_gets_its_own_time_limit_and_the_later_windows_the_planners(backend, module,
                                                                                           monkeypatch):
    """A splice's first window is of use only until the drone reaches the splice: the planner node gives its
    solves that time (``first_timeout_s``); every later window keeps the planner's own ``timeout_s``."""
    import dataclasses
    import importlib

    prep = walk_plan(7, seed=5)
    base = list(plan_stream(backend, prep, H3))[-1].trajectory
    piece = base.pieces[2]
    start = StartState.on(base, piece.t0 + 0.4 * (piece.t1 - piece.t0))
    target = importlib.import_module(module)
    solve_window, limits = target.solve_window, []

    def recording(*args, **kwargs):
        limits.append(next(a.timeout_s for a in args if hasattr(a, "timeout_s")))
        return solve_window(*args, **kwargs)

    monkeypatch.setattr(target, "solve_window", recording)
    # a limit of its own, yet far above what the window needs: at 0.731 s the suite's load once made IPOPT stop at
    # its wall-time limit (Maximum_WallTime_Exceeded) and the window found nothing
    updates = plan_stream(backend, prep, dataclasses.replace(H3, first_timeout_s=9.731), start)
    first = next(updates)
    assert first.trajectory is not None and limits == [9.731], (limits, first.message)
    rest = list(updates)
    assert rest and rest[-1].complete and len(limits) == 1 + len(rest) and set(limits[1:]) == {300.0}, limits


def test_a_start_off_the_plan_is_refused_with_the_reason():
    prep = walk_plan(5, seed=1)
    base = plan_with("bspline", prep, H3).trajectory
    good = StartState.on(base, 0.5 * base.pieces[1].t0 + 0.5 * base.pieces[1].t1)
    with pytest.raises(ValueError, match="not a leg"):
        next(plan_stream("bspline", prep, H3, StartState(good.time, good.position,
                         good.velocity, good.acceleration, good.jerk, 9)))
    with pytest.raises(ValueError, match="outside its corridor"):
        next(plan_stream("bspline", prep, H3, StartState(
            good.time, good.position + np.array([0.0, 0.0, 5.0]), good.velocity, good.acceleration, good.jerk,
            good.leg)))
    with pytest.raises(ValueError, match="backend"):
        next(plan_stream("nope", prep, H3))


@pytest.mark.parametrize("n", [20, 50, 100, 500])
def test_random_walks_are_valid_plans_of_the_asked_shape(n):
    prep = walk_plan(n, seed=n)
    assert len(prep.waypoints) == n and [w.type for w in prep.waypoints][::n - 1] == ["stop", "stop"]
    legs = np.linalg.norm(np.diff(prep.positions, axis=0), axis=1)
    assert legs.min() >= 3.0 - 1e-3 and legs.max() <= 10.0 + 1e-3
    speeds = [l.speed for l in prep.legs]
    assert min(speeds) >= 1.5 and max(speeds) <= 4.0
    assert {w.type for w in prep.waypoints[1:-1]} == {"lock", "sphere"}
    assert walk_plan(n, seed=n).positions.tolist() == prep.positions.tolist()  # seeded: the same plan again


def test_tolerances_scale_with_time_and_position_but_still_catch_errors():
    """The same trajectory 3000 s later and 800 m away passes (rounding), a 10 µm step still fails."""
    from dataclasses import replace

    from cinecopter_ros.planning.trajectory import BSplinePiece

    prep = load("benchmark1")
    traj = plan_with("bspline", prep, PlannerSettings(horizon=0, timeout_s=300.0)).trajectory
    assert verify_trajectory(traj, prep).passed
    offset, dt = np.array([800.0, -600.0, 0.0]), 3000.0
    far = replace(prep, waypoints=[replace(w, position=np.asarray(w.position) + offset) for w in prep.waypoints])
    moved = [BSplinePiece(p.knots + dt, p.control_points + offset, p.degree, p.segment) for p in traj.pieces]
    rep = verify_trajectory(replace(traj, pieces=moved), far)
    assert rep.passed, rep.summary()
    assert rep.max_error("continuity") > 0.0  # rounding is there, and tolerated
    broken = list(moved)
    cps = broken[1].control_points.copy()
    cps[:4] += np.array([0.0, 1e-5, 0.0])  # the start of leg 2 moved 10 µm
    broken[1] = BSplinePiece(broken[1].knots, cps, 4, 2)
    rep = verify_trajectory(replace(traj, pieces=broken), far)
    assert not rep.passed and rep.margins["continuity"] < -5e-6


@pytest.mark.slow
def test_bilevel_horizon_on_a_random_walk_never_gives_up():
    """A horizon step that the SQP cannot solve falls back to the shifted previous window (never 'infeasible')."""
    prep = walk_plan(12, seed=2)
    ups = list(plan_stream("bilevel", prep, H3))
    assert ups[-1].complete and ups[-1].trajectory is not None, ups[-1].message
    assert len(ups) == len(prep.legs) - 3 + 1
    out = plan_with("bilevel", prep, H3)
    assert out.trajectory is not None, out.message
    assert set(out.dense_excess) == {"speed", "acceleration", "jerk", "corridor"}


FROM_THE_SHIFT = ("solved from the shifted fallback's durations",)
BEYOND_THE_SHIFT = ("solved from the plan's initial guess", "leg window failed")


@pytest.mark.slow
@pytest.mark.parametrize("seed, step, rescues", [(0, 6, FROM_THE_SHIFT), (6, 35, BEYOND_THE_SHIFT)])
def test_a_bilevel_step_its_warm_start_cannot_solve_is_solved_again_not_a_fallback(seed, step, rescues):
    """A step of a seeded 50-waypoint walk where, from the previous durations and (3.55) for the new leg, the SQP
    fails (at a constrained start). Seed 0, step 6: solved again from the durations of the shifted fallback. Seed 6,
    step 35: those fail too, and the step fell back before (the previous window shifted, with a rest-to-rest last
    leg); now it is solved from the plan's own initial guess or, in some runs, where the SQP takes another path to
    its failure, over one leg less. Either is a solved step, not a fallback that would stop the drone."""
    prep = walk_plan(50, seed=seed)
    retried, messages = [], []
    for u in plan_stream("bilevel", prep, H3):
        assert not u.fallback, u.message
        if any(how in u.message for how in FROM_THE_SHIFT + BEYOND_THE_SHIFT):
            assert any(how in u.message for how in rescues), u.message
            retried.append(u.step)
            messages.append(u.message)
        if u.step == step + 1:
            break
    assert retried == [step], messages


def test_a_bilevel_stream_reaches_a_sphere_on_the_corner_of_its_box_inside_the_ball():
    """Step 25 of the 50-waypoint walk of seed 8 ends its first piece on a corner of the box that stands for sphere
    waypoint 25 (the cube inscribed in the ball); the lower level's active set tolerates 1e-8 (1 + |h|) on each row,
    which at 80 m from the origin put the end 0.2 µm outside the ball, and the stream ended there without a trajectory.
    With its rows tightened by that tolerance every sphere waypoint is reached inside its ball."""
    prep = walk_plan(50, seed=8)
    worst = np.inf
    for u in plan_stream("bilevel", prep, H3):
        assert u.trajectory is not None, u.message
        assert not u.fallback, u.message
        worst = min(worst, u.margins.get("waypoint_sphere", np.inf))
        if u.step == 26:
            break
    assert u.step == 26 and 0.0 <= worst < 0.05


def _splice_starts(data: dict, settings):
    """The splice states of a live amendment of a random walk flown while it streams: from every third publication,
    the first waypoint passage after an earliest instant 1.5 s before the committed end."""
    from cinecopter_ros.flightplan.api import validate_data
    from cinecopter_ros.mission.amendment import waypoint_passage
    from cinecopter_ros.mission.updates import TrajectoryUpdate

    for u in list(plan_stream("bspline", validate_data(data).prepared, settings))[1:-1:3]:
        base = TrajectoryUpdate("p", u.trajectory, u.committed, u.complete)
        t = waypoint_passage(base.trajectory, base.committed_end - 1.5)
        yield base, t, StartState.on(base.trajectory, t)


def _moved_to_a_lock(data: dict, index: int) -> dict:
    """``data`` with waypoint ``index`` moved 3 m (+y) and made a lock."""
    import copy

    new = copy.deepcopy(data)
    moved = new["waypoints"][index]
    moved["position"] = [round(float(v), 3) for v in np.add(moved["position"], [0.0, 3.0, 0.0])]
    moved["type"] = "lock"
    moved.pop("radius", None)
    return new


def _spliced_amendment(data: dict, slow_from: int, moved: int, start, t: float, replaced, settings):
    """The first update of an amendment (the legs from waypoint ``slow_from`` on at half speed, waypoint ``moved``
    moved 3 m and made a lock) spliced at ``start``, at ``t`` on the ``replaced`` trajectory: its iterations, None if
    refused or fallen back. Asserts that it continues the replaced trajectory in p, v, a, j."""
    from cinecopter_ros.flightplan.api import validate_data

    new = _moved_to_a_lock(data, moved)
    for w in new["waypoints"][slow_from:]:
        w["segment"]["speed"] = round(max(w["segment"]["speed"] / 2, 0.5), 2)
    first = next(plan_stream("bspline", validate_data(new).prepared, settings, start))
    if first.trajectory is None or first.fallback:
        return None
    got, want = first.trajectory.derivatives(t, 4), replaced.derivatives(t, 4)
    assert np.all(np.abs(got - want) <= 1e-6 * (1 + np.abs(want))), (t, got, want)
    return first.iterations


@pytest.mark.slow
@pytest.mark.parametrize("seed", [6, 7])
def test_splices_at_waypoint_passages_of_a_streamed_flight_are_planned(seed):
    """A live amendment of a random walk flown while it streams: from several publications, the splice at the
    first waypoint passage after an earliest instant 1.5 s before the committed end, the amended plan (legs at half
    speed from 5 after, a waypoint 8 after moved 3 m and made a lock). Its first window starts from the pieces of
    the publication flown (committed, then provisional at rest): planned and verified, no fallback, and continuous
    in p, v, a, j with the trajectory it replaces."""
    from cinecopter_ros.planning.random_walk import walk_data

    data = walk_data(26, seed)
    settings = PlannerSettings(horizon=3)
    planned, tried, iterations = 0, 0, []
    for base, t, start in _splice_starts(data, settings):
        if start.leg + 8 >= len(data["waypoints"]):
            continue
        it = _spliced_amendment(data, start.leg + 4, start.leg + 7, start, t, base.trajectory, settings)
        tried += 1
        if it is not None:
            planned += 1
            iterations.append(it)
    print(f"\nseed {seed}: {planned}/{tried} splices planned, iterations {iterations}")
    # one window may hit the solver's wall-time limit on a loaded machine (its feasible fallback is then flown)
    assert tried >= 4 and planned >= tried - 1


@pytest.mark.slow
@pytest.mark.parametrize("seed", [6, 7])
def test_a_splice_whose_window_holds_the_moved_waypoint_starts_from_the_pieces_that_still_fit(seed):
    """The amendment moves the waypoint that ends the splice window's second leg 3 m and makes it a lock: the
    replaced trajectory's piece of that leg, 3 m or more outside its new corridor, is no initial guess (from it IPOPT
    spent the whole 10 s budget in 5 of these 14 splices and refused the amendment, or took 280-1518 iterations; a
    live-amendment graph test failed so); the pieces before it still are."""
    from cinecopter_ros.flightplan.api import validate_data
    from cinecopter_ros.planning.random_walk import walk_data

    data = walk_data(26, seed)
    settings = PlannerSettings(horizon=3)
    tried, planned, iterations = 0, 0, []
    for _, _, start in _splice_starts(data, settings):
        new = _moved_to_a_lock(data, start.leg + 1)
        first = next(plan_stream("bspline", validate_data(new).prepared, settings, start))
        tried += 1
        if first.trajectory is not None and not first.fallback:
            planned += 1
            iterations.append(first.iterations)
    print(f"\nseed {seed}: {planned}/{tried} splices planned, iterations {iterations}")
    assert tried >= 7 and planned >= tried - 1  # one of seed 6's is refused as infeasible from any guess tried
    assert np.median(iterations) < 150 and max(iterations) < 400


@pytest.mark.slow
def test_splices_at_sphere_edges_keep_their_legs_whole_corridor():
    """The live-flight test's amendment (the legs from four waypoints on at half speed, the waypoint seven on moved
    3 m) on a 26-waypoint walk, spliced at passages one to two legs before the slowed legs. Each splice starts at
    a sphere's edge or near it, off the next leg's axis (0.77 m of 1.07 m at waypoint 6): with the partial leg's
    corridor narrowed around start → waypoint, even the replaced trajectory's own piece did not fit it, the guess
    braked 12.7 m out of it and 6 of these 29 splices were refused (a live-amendment graph test failed so). The
    leg keeps its whole corridor now, and a replaced piece is a guess only within the amended leg's speed."""
    from cinecopter_ros.flightplan.api import validate_data
    from cinecopter_ros.planning.random_walk import walk_data

    data = walk_data(26, 5)
    settings = PlannerSettings(horizon=3)
    final = list(plan_stream("bspline", validate_data(data).prepared, settings))[-1].trajectory
    tried, planned, iterations = 0, 0, []
    for passage in range(2, 17):
        t = min(p.t0 for p in final.pieces if p.segment == passage + 1)
        start = StartState.on(final, t)
        for towards in (passage - 1, passage - 2):
            if towards < 1:
                continue
            it = _spliced_amendment(data, towards + 5, towards + 8, start, t, final, settings)
            tried += 1
            if it is not None:
                planned += 1
                iterations.append(it)
    print(f"\n{planned}/{tried} splices planned, iterations {iterations}")
    assert tried == 29 and planned == tried
