"""Propositions 1 and 2 ((3.9), (3.19)) with the thesis limits, and the style bounds."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cinecopter_ros.feasibility import (
    DEFAULT_STYLE_LIMITS,
    FeasibilityBounds,
    feasibility_bounds,
    max_acceleration,
    max_jerk,
    style_limits,
)
from cinecopter_ros.flightplan.prepared import Limits
from cinecopter_ros.profiles import load_profile


def test_thesis_a_max_is_ground_angle_limited():
    # g - f_min = 8.31, f_max - g = 15.19, g sin 30 = 4.905
    assert max_acceleration(1.5, 25.0, math.radians(30)) == pytest.approx(4.905, rel=1e-9)
    assert max_acceleration(5.0, 25.0, math.radians(30)) == pytest.approx(4.81)  # thrust-floor limited
    assert max_acceleration(1.5, 12.0, math.radians(30)) == pytest.approx(2.19)  # thrust-ceiling limited


def test_thesis_j_max():
    j = max_jerk(math.radians(200), math.radians(20), math.radians(30), 1.5)
    assert j == pytest.approx(4.455, rel=1e-3)
    # without yaw rate and ground angle Proposition 2 reduces to the classical Omega_max f_min (3.22)
    assert max_jerk(math.radians(200), 0.0, 0.0, 1.5) == pytest.approx(math.radians(200) * 1.5)
    assert j < math.radians(200) * 1.5


def test_j_max_is_the_root_of_b4():
    """(3.29): b4(j_max) = Omega_max^2 exactly."""
    om, yr, a, fmin = math.radians(200), math.radians(20), math.radians(30), 1.5
    j = max_jerk(om, yr, a, fmin)
    s = math.sin(a)
    b4 = (1 + s * s) / fmin**2 * j**2 + 2 * s * yr / fmin * j + yr**2
    assert b4 == pytest.approx(om**2, rel=1e-12)


def test_proposition_1_implies_the_limits_on_samples():
    """Every acceleration in the ball of radius a_max keeps f in [f_min, f_max] and alpha <= alpha_max ((3.11), (3.16))."""
    g, fmin, fmax, alpha = 9.81, 1.5, 25.0, math.radians(30)
    a_max = max_acceleration(fmin, fmax, alpha, g)
    rng = np.random.default_rng(1)
    d = rng.normal(size=(20000, 3))
    acc = d / np.linalg.norm(d, axis=1, keepdims=True) * a_max * rng.uniform(0, 1, (20000, 1)) ** (1 / 3)
    acc = np.vstack([acc, [[0, 0, a_max], [0, 0, -a_max], [a_max, 0, 0]]])  # NED, a_z > 0 downwards
    thrust = np.sqrt(acc[:, 0] ** 2 + acc[:, 1] ** 2 + (g - acc[:, 2]) ** 2)
    tilt = np.arctan2(np.hypot(acc[:, 0], acc[:, 1]), g - acc[:, 2])
    assert thrust.min() >= fmin - 1e-9 and thrust.max() <= fmax + 1e-9
    assert tilt.max() <= alpha + 1e-9


def test_bad_limits_raise():
    with pytest.raises(ValueError, match="f_min < g < f_max"):
        max_acceleration(10.0, 25.0, 0.5)
    with pytest.raises(ValueError, match="yaw_rate_max < omega_max"):
        max_jerk(1.0, 2.0, 0.5, 1.5)


@pytest.mark.parametrize("name", ["bebop2", "anafi"])
def test_profile_bounds(name):
    b = feasibility_bounds(load_profile(name))
    assert isinstance(b, FeasibilityBounds)
    assert b.max_acceleration == pytest.approx(4.905, rel=1e-6)
    assert b.max_jerk == pytest.approx(4.455, rel=1e-3)
    assert b.max_snap == 15.0
    # profiles allow at least the default style bounds (contract §1)
    assert b.max_acceleration >= 1.0 and b.max_jerk >= 0.3 and b.max_snap >= 0.5


def test_style_limits_default_and_override():
    assert DEFAULT_STYLE_LIMITS == Limits(1.0, 0.3, 0.5)
    assert style_limits(None) == Limits(1.0, 0.3, 0.5)
    assert style_limits({"max_jerk": 0.6, "max_acceleration": None}) == Limits(1.0, 0.6, 0.5)
    assert style_limits({"max_acceleration": 2, "max_jerk": 1, "max_snap": 3}) == Limits(2.0, 1.0, 3.0)
