"""Failsafe building blocks: setpoint guard and heading selection (unit level; closed loop in test_sim_closed_loop)."""
import math

import numpy as np
import pytest

from cinecopter_ros.sim.controller import FlatSetpoint
from cinecopter_ros.sim.failsafe import (HOLD_JUMP, HOLD_MISSING, HOLD_NAN, HOVER_STALE, OK, HeadingSelector,
                                         SetpointGuard)


def test_guard_extrapolates_then_hovers_ahead_of_a_moving_drone():
    g = SetpointGuard(stale_timeout=0.5, brake_deceleration=1.0)
    sp = FlatSetpoint([0, 0, 2], [2, 0, 0], [0, 0, 0])
    assert g.submit(sp, 10.0) == OK
    out = g.current(10.2, [0.4, 0, 2], [2, 0, 0])
    assert out.status == HOLD_MISSING and not out.failsafe
    np.testing.assert_allclose(out.setpoint.position, [0.4, 0, 2])
    out = g.current(10.51, [1.02, 0, 2], [2, 0, 0])
    assert out.status == HOVER_STALE and out.failsafe
    # stop point of a 1 m/s^2 brake from 2 m/s: 2 m ahead
    np.testing.assert_allclose(out.setpoint.position, [3.02, 0, 2])
    np.testing.assert_allclose(out.setpoint.velocity, 0.0)
    # the hover point is latched, and a fresh setpoint ends the failsafe
    assert g.current(11.0, [2.0, 0, 2], [1, 0, 0]).setpoint.position[0] == pytest.approx(3.02)
    # a setpoint far from the hover point is a jump even after the failsafe; one near it ends the failsafe
    assert g.submit(FlatSetpoint([8.0, 0, 2]), 11.0) == HOLD_JUMP
    assert g.submit(FlatSetpoint([2.9, 0, 2]), 11.0) == OK
    assert g.current(11.0, [2.5, 0, 2], [0, 0, 0]).status == OK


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
