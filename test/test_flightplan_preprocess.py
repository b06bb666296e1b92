"""Preprocessing of thesis §3.2 on small hand-computed cases: sphere radii, speed clamping, v_min, camera cap, holds."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cinecopter_ros.flightplan import parse_and_validate
from cinecopter_ros.flightplan.preprocess import envelope_speed, limit_sphere_radius, literal_clamp_speed
from cinecopter_ros.frames import ned_to_enu
from cinecopter_ros.profiles import load_profile


def plan(*legs, start=(0.0, 0.0, 2.0), **extra) -> dict:
    """legs: (position, type, segment[, radius])."""
    wps = [{"position": list(start), "type": "stop"}]
    for leg in legs:
        w = {"position": list(leg[0]), "type": leg[1], "segment": leg[2]}
        if len(leg) > 3:
            w["radius"] = leg[3]
        wps.append(w)
    return {"format": "cinecopter/flight-plan/v1", "name": "t", "waypoints": wps, **extra}


def run(d):
    r = parse_and_validate(json.dumps(d))
    assert r.errors == [], r.errors
    return r


SEG = {"speed": 2.0, "corridor_radius": 1.0}


def in_envelope(vel, v_lat, v_ascent, v_descent, tol=1e-9) -> bool:
    """ENU velocity inside S_v (3.1): |v_xy| <= v_lat, -v_descent <= v_z <= v_ascent."""
    return math.hypot(vel[0], vel[1]) <= v_lat + tol and -v_descent - tol <= vel[2] <= v_ascent + tol


def test_sphere_radius_limited_to_a_third_of_the_neighbours():
    assert limit_sphere_radius(5.0, 3.0, 6.0) == pytest.approx(1.0)
    assert limit_sphere_radius(0.5, 3.0, 6.0) == 0.5
    r = run(plan(((3, 0, 2), "sphere", SEG, 5.0), ((3, 6, 2), "sphere", SEG, 1.5), ((3, 9, 2), "stop", SEG)))
    assert [w.radius for w in r.prepared.waypoints] == pytest.approx([0.0, 1.0, 1.0, 0.0])
    assert r.warnings == [
        "waypoint 1: radius: reduced from 5 m to 1 m (at most a third of the distance to each neighbour)",
        "waypoint 2: radius: reduced from 1.5 m to 1 m (at most a third of the distance to each neighbour)"]


def test_envelope_speed_hand_cases():
    # bebop2: v_lat 16, v_ascent 6, v_descent 2.5 - 0.5 = 2
    p = load_profile("bebop2")
    assert p.v_descent == pytest.approx(2.0)
    cases = [((0.6, 0.0, 0.8), 10.0, 7.5),     # climbing: 6 / 0.8
             ((0.6, 0.0, -0.8), 10.0, 2.5),    # descending: 2 / 0.8
             ((1.0, 0.0, 0.0), 20.0, 16.0),    # horizontal: v_lat
             ((0.0, 0.0, -1.0), 5.0, 2.0),     # straight down: v_descent
             ((0.0, 0.0, 1.0), 5.0, 5.0),      # straight up, below v_ascent
             ((0.8, 0.6, 0.0), 3.0, 3.0)]      # already inside
    for u, v, expected in cases:
        assert envelope_speed(v, u, p.v_lat, p.v_ascent, p.v_descent) == pytest.approx(expected)


def test_exact_clamp_stays_in_envelope_where_the_literal_one_does_not():
    """Thesis notes' counter-example: u = (0.6, 0, 0.8) NED (descending), v = 10, v_lat = 3, v_descent = 2."""
    u = ned_to_enu([0.6, 0.0, 0.8])
    assert u == pytest.approx([0.0, 0.6, -0.8])
    v_lat, v_ascent, v_descent = 3.0, 6.0, 2.0
    literal = literal_clamp_speed(10.0, u, v_lat, v_ascent, v_descent)
    assert literal == pytest.approx(math.sqrt(13.0))  # 3.61 m/s
    assert not in_envelope(literal * u, v_lat, v_ascent, v_descent)  # descends at 2.88 > 2 m/s
    exact = envelope_speed(10.0, u, v_lat, v_ascent, v_descent)
    assert exact == pytest.approx(2.5)  # min{10, 3/0.6, 2/0.8}
    assert in_envelope(exact * u, v_lat, v_ascent, v_descent)
    assert exact * u[2] == pytest.approx(-2.0)  # on the boundary: the largest speed inside


def test_exact_clamp_random_directions_are_inside_and_maximal():
    rng = np.random.default_rng(3)
    for _ in range(500):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        v = rng.uniform(0.1, 30.0)
        nu = envelope_speed(v, u, 16.0, 6.0, 2.0)
        assert nu <= v + 1e-12 and in_envelope(nu * u, 16.0, 6.0, 2.0)
        assert nu == pytest.approx(v) or not in_envelope(nu * 1.001 * u, 16.0, 6.0, 2.0)


def test_speed_clamped_in_plan_with_warnings():
    r = run(plan(((3, 0, 6), "lock", {"speed": 10, "corridor_radius": 1}),
                 ((6, 0, 2), "lock", {"speed": 10, "corridor_radius": 1}),
                 ((26, 0, 2), "lock", {"speed": 1, "corridor_radius": 1}),
                 ((36, 0, 2), "stop", {"speed": 0.2, "corridor_radius": 1})))
    assert [leg.speed for leg in r.prepared.legs] == pytest.approx([7.5, 2.5, 1.0, 0.5])
    assert r.warnings == [
        "waypoint 1: segment.speed: clamped from 10 to 7.5 m/s by the flight envelope (v_lat 16, v_ascent 6, "
        "v_descent 2 m/s)",
        "waypoint 2: segment.speed: clamped from 10 to 2.5 m/s by the flight envelope (v_lat 16, v_ascent 6, "
        "v_descent 2 m/s)",
        "waypoint 4: segment.speed: raised from 0.2 to the minimum speed 0.5 m/s"]


def test_anafi_envelope():
    r = run(plan(((0, 0, 12), "stop", {"speed": 8, "corridor_radius": 1}), drone="anafi"))
    assert r.prepared.legs[0].speed == pytest.approx(4.0)  # ANAFI climbs at 4 m/s


def test_camera_cap_wins_over_v_min():
    """10 m leg panning 120 deg at 5 deg/s: dt_min = 24 s, v_cam = 10/24 = 0.417 m/s < v_min (5.11)-(5.12)."""
    r = run(plan(((10, 0, 2), "stop", {"speed": 2, "corridor_radius": 1,
                                        "camera": {"yaw": {"ramp": {"target": 120, "rate": 5}}}})))
    assert r.prepared.legs[0].speed == pytest.approx(10.0 / 24.0)
    assert r.warnings == ["waypoint 1: segment.speed: limited from 2 to 0.4167 m/s by the camera: the leg needs at "
                          "least 24 s (yaw ramp rate)"]


def test_hold_leg_lasts_what_its_ramps_need():
    hold = {"hold": 10, "camera": {"yaw": {"ramp": {"target": 120, "rate": 5}}}}
    r = run(plan(((10, 0, 2), "stop", SEG), ((10, 0.03, 2), "stop", hold)))
    legs, wps = r.prepared.legs, r.prepared.waypoints
    assert legs[1].hold == pytest.approx(24.0) and legs[1].speed == 0.0 and legs[1].corridor_radius == 0.0
    assert np.array_equal(wps[2].position, wps[1].position)  # a stationary piece
    assert r.warnings == ["waypoint 2: position: moved 0.03 m onto waypoint 1 (a hold leg is a stationary piece)",
                          "waypoint 2: segment.hold: lengthened from 10 s to 24 s for the camera (yaw ramp rate)"]
    r = run(plan(((10, 0, 2), "stop", SEG), ((10, 0, 2), "stop", {"hold": 30, **{"camera": hold["camera"]}})))
    assert r.prepared.legs[1].hold == 30.0 and r.warnings == []


def test_split_at_interior_stops_and_hold_legs():
    r = run(plan(((10, 0, 2), "lock", SEG), ((20, 0, 2), "stop", SEG), ((20, 0, 2), "stop", {"hold": 3}),
                 ((30, 0, 2), "sphere", SEG, 1.0), ((40, 0, 2), "stop", SEG)))
    assert r.prepared.subplans() == [(0, 2), (2, 3), (3, 5)]
    assert [leg.source_index for leg in r.prepared.legs] == [1, 2, 3, 4, 5]
    assert [w.source_index for w in r.prepared.waypoints] == [0, 1, 2, 3, 4, 5]


def test_prepared_limits_come_from_the_plan():
    r = run(plan(((10, 0, 2), "stop", SEG), limits={"max_jerk": 0.5}))
    lim = r.prepared.limits
    assert (lim.max_acceleration, lim.max_jerk, lim.max_snap) == (1.0, 0.5, 0.5)


def test_hold_only_plan():
    r = run(plan(((0, 0, 2), "stop", {"hold": 4, "camera": {"yaw": {"ramp": {"target": 360, "rate": 30}}}})))
    assert r.prepared.subplans() == [(0, 1)]
    assert r.prepared.legs[0].hold == pytest.approx(18.0)  # 360 deg at the 20 deg/s camera / yaw-rate bound
