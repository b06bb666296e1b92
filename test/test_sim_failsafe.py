"""Failsafe building blocks: setpoint guard and heading selection (unit level; closed loop in test_sim_closed_loop)."""
import math

import numpy as np
import pytest

from cinecopter_ros.sim.controller import FlatSetpoint
from cinecopter_ros.sim.failsafe import (HOLD_JUMP, HOLD_MISSING, HOLD_NAN, HOVER_STALE, OK, BrakingStop,
                                         HeadingSelector, SetpointGuard, slowing_extrapolation)


def test_guard_extrapolates_then_brakes_a_moving_drone_to_rest_ahead():
    g = SetpointGuard(stale_timeout=0.5, brake_deceleration=1.0)
    sp = FlatSetpoint([0, 0, 2], [2, 0, 0], [0, 0, 0])
    assert g.submit(sp, 10.0) == OK
    out = g.current(10.2, [0.4, 0, 2], [2, 0, 0])
    assert out.status == HOLD_MISSING and not out.failsafe
    # riding out the missing samples along the setpoint's path: exactly for 0.1 s, then slowing, the deceleration
    # ramped up to 1 m/s^2 over 0.1 s (0.1 s of 2 m/s, then 2 (0.1 - 0.5 0.1^3 / 0.6) m and 2 (1 - 0.5 0.1^2 / 0.2) m/s)
    np.testing.assert_allclose(out.setpoint.position, [0.2 + 2 * (0.1 - 0.5e-3 / 0.6), 0, 2])
    np.testing.assert_allclose(out.setpoint.velocity, [1.95, 0, 0])
    np.testing.assert_allclose(out.setpoint.acceleration, [-1, 0, 0])
    out = g.current(10.51, [1.02, 0, 2], [2, 0, 0])
    assert out.status == HOVER_STALE and out.failsafe
    # the stop starts from the drone's state, with its velocity and the deceleration as feedforward
    np.testing.assert_allclose(out.setpoint.position, [1.02, 0, 2])
    np.testing.assert_allclose(out.setpoint.velocity, [2, 0, 0])
    np.testing.assert_allclose(out.setpoint.acceleration, [-1, 0, 0])
    mid = g.current(11.51, [2.5, 0, 2], [1, 0, 0]).setpoint  # 1 s in: 1 m/s, 1.5 m further
    np.testing.assert_allclose(mid.position, [2.52, 0, 2])
    np.testing.assert_allclose(mid.velocity, [1, 0, 0])
    # at rest where a 1 m/s^2 brake from 2 m/s stops: 2 m ahead, latched whatever the drone does
    for t in (12.51, 14.0):
        rest = g.current(t, [2.0, 0, 2], [0.3, 0, 0]).setpoint
        np.testing.assert_allclose(rest.position, [3.02, 0, 2])
        np.testing.assert_allclose(rest.velocity, 0.0)
        np.testing.assert_allclose(rest.acceleration, 0.0)
    # a setpoint far from the stop is a jump even after the failsafe; one near it ends the failsafe
    assert g.submit(FlatSetpoint([8.0, 0, 2]), 14.0) == HOLD_JUMP
    assert g.submit(FlatSetpoint([2.9, 0, 2]), 14.0) == OK
    assert g.current(14.0, [2.5, 0, 2], [0, 0, 0]).status == OK


def test_riding_out_slows_along_the_setpoints_own_curve_and_a_late_sample_costs_nothing():
    # on a circle of radius 2 at 2 m/s (centripetal 2 m/s^2 towards -y): the path curves, the speed falls
    sp = FlatSetpoint([0, 0, 2], [2, 0, 0], [0, -2, 0])
    for age in (0.01, 0.05, 0.1):  # late samples: the exact extrapolation, feedforward included
        late, exact = slowing_extrapolation(sp, age, 3.0), sp.extrapolated(age)
        for name in ("position", "velocity", "acceleration"):
            np.testing.assert_allclose(getattr(late, name), getattr(exact, name))
    ahead = [slowing_extrapolation(sp, t, 3.0) for t in np.arange(0.1, 1.2, 0.01)]
    speed = np.array([np.linalg.norm(a.velocity) for a in ahead])
    # slows down to rest (the Taylor path's own speed grows by 0.6 mm/s in the first step, before the ramp bites)
    assert np.all(np.diff(speed) <= 1e-3) and speed[-1] == 0.0
    rest = ahead[-1].position
    start = sp.extrapolated(0.1)
    v = np.linalg.norm(start.velocity)
    # the stopping distance, plus half the ramp at full speed (10 % for the Taylor path's own speed, which grows)
    chord = np.linalg.norm(rest - start.position)
    assert 0.95 * v**2 / 6.0 <= chord <= 1.1 * (v**2 / 6.0 + v * 0.1 / 2)
    assert rest[1] < -0.05  # on the curve, not straight ahead
    acc = np.array([np.linalg.norm(a.acceleration) for a in ahead])
    jumps = np.abs(np.diff(acc))
    assert jumps[:10].max() < 0.7  # the deceleration ramps up over 0.1 s: no step in the feedforward at its start


def test_braking_stop_is_continuous_and_rests_at_the_stopping_distance():
    stop = BrakingStop(0.0, np.array([1.0, 2.0, 3.0]), np.array([3.0, -4.0, 0.0]), 2.5)  # 5 m/s
    assert stop.duration == pytest.approx(2.0)
    np.testing.assert_allclose(stop.rest, [1.0 + 3.0, 2.0 - 4.0, 3.0])  # 5^2 / (2 * 2.5) = 5 m along v
    t = np.linspace(0.0, 3.0, 301)
    p = np.array([stop.at(x).position for x in t])
    v = np.array([stop.at(x).velocity for x in t])
    np.testing.assert_allclose(np.diff(p, axis=0) / 0.01, (v[1:] + v[:-1]) / 2, atol=1e-9)  # v is p's derivative
    speed = np.linalg.norm(v, axis=1)
    assert np.all(np.diff(speed) <= 1e-12) and speed[-1] == 0.0
    assert np.abs(np.diff(speed) / 0.01).max() == pytest.approx(2.5, rel=1e-6)
    still = BrakingStop(0.0, np.array([1.0, 1.0, 1.0]), np.zeros(3), 3.0)
    np.testing.assert_allclose(still.at(0.0).position, [1, 1, 1])


def test_guard_refuses_nan_inf_and_jumps_and_counts_them():
    g = SetpointGuard(max_jump=0.5)
    g.submit(FlatSetpoint([0, 0, 2]), 0.0)
    assert g.submit(FlatSetpoint([0, 0, np.inf]), 0.01) == HOLD_NAN
    assert g.submit(FlatSetpoint([0, 0, 2], jerk=[np.nan, 0, 0]), 0.01) == HOLD_NAN
    assert g.submit(FlatSetpoint([0.6, 0, 2]), 0.01) == HOLD_JUMP
    assert g.submit(FlatSetpoint([0.4, 0, 2]), 0.01) == OK
    assert g.rejected == 3
    with pytest.raises(ValueError, match="position must have 3"):
        FlatSetpoint([0, 0])


def test_heading_selector_prefers_live_camera_and_wraps_the_short_way():
    h = HeadingSelector(camera_timeout=0.5, max_rate=math.radians(30), max_acceleration=math.radians(60))
    h.submit_setpoint(math.radians(179), 0.0, 0.0)
    h.submit_camera(math.radians(179), 0.0, 0.0, 0.0)
    psi, _, _, src = h.update(0.0, 0.01, 0.0)
    assert src == "camera" and psi == pytest.approx(math.radians(179))
    assert not h.submit_camera(float("nan"), 0.0, 0.0, 0.01)  # refused, camera goes stale
    h.submit_setpoint(math.radians(-179), 0.0, 0.6)
    outs = [h.update(0.6 + k * 0.01, 0.01, 0.0) for k in range(100)]
    assert outs[0][3] == "setpoint"
    psis = np.unwrap([o[0] for o in outs])
    assert psis[-1] == pytest.approx(math.radians(181), abs=1e-6)  # +2 deg through 180, not -358 deg
    assert np.max(np.abs(np.diff(psis))) <= math.radians(30) * 0.01 + 1e-12


def test_guard_reports_when_its_failsafe_engaged_and_the_last_setpoint_it_took():
    """What /diagnostics carries (failsafe_since, last_setpoint_stamp) so that a reader times the failsafe exactly."""
    g = SetpointGuard(stale_timeout=0.5)
    assert g.hover_since is None and g.last_good_stamp is None
    for k in range(100):
        t = 0.01 * k
        assert g.submit(FlatSetpoint.hover([0.0, 0.0, 5.0]), t) == OK
        g.current(t, np.array([0.0, 0.0, 5.0]), np.zeros(3))
    last = 0.99
    steps = [last + 0.01 * k for k in range(1, 80)]
    engaged = next(t for t in steps if g.current(t, np.array([0.0, 0.0, 5.0]), np.zeros(3)).failsafe)
    assert g.last_good_stamp == pytest.approx(last)
    assert g.hover_since == pytest.approx(engaged) and 0.5 < engaged - last <= 0.5 + 0.011
    assert g.submit(FlatSetpoint.hover([0.0, 0.0, 5.0]), engaged + 0.01) == OK and g.hover_since is None
