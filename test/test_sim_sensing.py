"""Sensor model, latency-compensating estimator, model mismatch and the lost-fix failsafe, without ROS."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from cinecopter_ros.profiles import load_profile
from cinecopter_ros.sim.controller import FlatSetpoint
from cinecopter_ros.sim.estimator import LatencyKalman
from cinecopter_ros.sim.failsafe import HOVER_NO_FIX, OK
from cinecopter_ros.sim.gimbal import rot_z
from cinecopter_ros.sim.mismatch import Mismatch
from cinecopter_ros.sim.params import QuadrotorParams
from cinecopter_ros.sim.sensing import SensingError, Sensors, SensorSpec, sensor_options, sensor_spec
from cinecopter_ros.sim.simulator import Simulator

DT = 0.01
PHYSICAL = {name: load_profile(name).physical for name in ("bebop2", "anafi")}
FUSED = sensor_spec(PHYSICAL["bebop2"]["sensing"])


def test_every_profile_has_a_fused_default_and_a_gnss_option_that_parse():
    for name, physical in PHYSICAL.items():
        default, options = sensor_options(physical["sensing"])
        assert default == "fused" and set(options) >= {"fused", "gnss"}, name
        fused, gnss = (sensor_spec(physical["sensing"], o) for o in ("fused", "gnss"))
        # centimetres and tens of milliseconds for the fused estimate; metres and a slower, later fix for GNSS
        assert np.all(fused.position_noise + fused.position_drift <= 0.1) and 0.01 <= fused.latency <= 0.1
        assert np.all(gnss.position_drift[:2] >= 1.0) and gnss.rate_hz < fused.rate_hz and gnss.latency > fused.latency
    assert sensor_spec(PHYSICAL["bebop2"]["sensing"], "perfect").is_perfect


def test_bad_sensor_settings_are_named():
    with pytest.raises(SensingError, match="sensor option 'lidar'"):
        sensor_spec(PHYSICAL["bebop2"]["sensing"], "lidar")
    with pytest.raises(SensingError, match=r"sensing.x.rate_hz: must be a positive number"):
        SensorSpec.from_dict("x", {"rate_hz": 0, "latency_s": 0.01, "position_noise_m": 0.1, "velocity_noise_m_s": 0.1})
    with pytest.raises(SensingError, match=r"position_noise_m: must be 3 non-negative"):
        SensorSpec.from_dict("x", {"rate_hz": 10, "latency_s": 0.01, "position_noise_m": [1, -1, 0],
                                   "velocity_noise_m_s": 0.1})
    with pytest.raises(SensingError, match="unknown setting"):
        SensorSpec.from_dict("x", {"rate_hz": 10, "latency_s": 0.01, "position_noise_m": 0.1,
                                   "velocity_noise_m_s": 0.1, "latency_ms": 3})
    with pytest.raises(SensingError, match="fix_timeout_s: must exceed"):
        SensorSpec.from_dict("x", {"rate_hz": 10, "latency_s": 0.01, "position_noise_m": 0.1,
                                   "velocity_noise_m_s": 0.1, "fix_timeout_s": 0.05})
    with pytest.raises(SensingError, match="durations must be > 0"):
        Sensors(FUSED, DT, dropouts=[1.0, 0.0])
    with pytest.raises(SensingError, match="pairs"):
        Sensors(FUSED, DT, dropouts=[1.0])


def _moving(t):
    """A drone flying a 3 m/s circle of radius 5 m: position, velocity, acceleration (ENU)."""
    w = 3.0 / 5.0
    p = np.array([5 * math.cos(w * t), 5 * math.sin(w * t), 3.0 + 0.5 * math.sin(0.3 * t)])
    v = np.array([-3 * math.sin(w * t), 3 * math.cos(w * t), 0.15 * math.cos(0.3 * t)])
    return p, v


def _run_filter(spec, seconds=120.0, seed=5, compensate=True, dropouts=()):
    """Feed the estimator the sensors of the moving drone; (times, estimate errors, raw fix errors, filter)."""
    sensors = Sensors(spec, DT, seed=seed, dropouts=dropouts)
    p0, v0 = _moving(0.0)
    kf = LatencyKalman(spec, DT, p0, v0)
    errors, fix_errors, times, sigmas = [], [], [], []
    for k in range(1, int(seconds / DT)):
        t = k * DT
        p, v = _moving(t)
        _, v_prev = _moving(t - DT)
        imu = sensors.sample(t, p, v, rot_z(0.3 * t), np.zeros(3), v - v_prev)
        kf.predict(imu.delta_velocity)
        fixes = sensors.arrived(t)
        if not compensate:  # ablation: the fix taken as if it described now
            fixes = [dataclasses.replace(f, stamp=t) for f in fixes]
        kf.correct(fixes)
        for f in fixes:
            fix_errors.append(f.position - p)  # a delayed fix against the truth when it arrives
        errors.append(kf.position - p)
        times.append(t)
        sigmas.append(np.sqrt(kf.position_variance))
    return np.array(times), np.array(errors), np.array(fix_errors), kf, np.array(sigmas)


def test_fixes_arrive_late_at_their_rate_with_the_specified_noise():
    spec = dataclasses.replace(FUSED, position_drift=np.zeros(3))
    sensors = Sensors(spec, DT, seed=2)
    arrivals, errs = [], []
    for k in range(1, 20001):
        t = k * DT
        sensors.sample(t, np.array([1.0, 2.0, 3.0]), np.zeros(3), np.eye(3), np.zeros(3), np.zeros(3))
        for f in sensors.arrived(t):
            arrivals.append((f.stamp, t))
            errs.append(f.position - [1.0, 2.0, 3.0])
    stamps, arrived = np.array(arrivals).T
    assert np.allclose(np.diff(stamps), 1.0 / spec.rate_hz)
    assert np.all(arrived - stamps >= spec.latency - 1e-9) and np.all(arrived - stamps < spec.latency + DT)
    np.testing.assert_allclose(np.std(errs, axis=0), spec.position_noise, rtol=0.05)


def test_the_filter_compensates_the_latency_and_beats_the_raw_fixes():
    t, err, fix_err, kf, sigma = _run_filter(FUSED)
    _, err_naive, _, _, _ = _run_filter(FUSED, compensate=False)
    settled = t > 5.0
    rms = float(np.sqrt(np.mean(np.sum(err[settled] ** 2, axis=1))))
    rms_naive = float(np.sqrt(np.mean(np.sum(err_naive[settled] ** 2, axis=1))))
    rms_fix = float(np.sqrt(np.mean(np.sum(fix_err ** 2, axis=1))))  # late by 30 ms at 3 m/s: ~9 cm behind
    print(f"fused estimate at 3 m/s: filter RMS {rms:.4f} m, without latency compensation {rms_naive:.4f} m, "
          f"raw fixes on arrival {rms_fix:.4f} m")
    assert rms < 0.5 * rms_fix and rms < 0.7 * rms_naive
    assert kf.stale_fixes == 0
    # the covariance is honest: the normalized error is of order one per axis (the drift is in the fix noise)
    nees = np.mean((err[settled] / sigma[settled]) ** 2, axis=0)
    assert np.all(nees > 0.2) and np.all(nees < 3.0), nees


def test_without_fixes_the_filter_dead_reckons_and_its_covariance_grows():
    t, err, _, kf, sigma = _run_filter(FUSED, seconds=30.0, dropouts=[10.0, 0.5])
    sigma = np.sqrt(sigma**2 - FUSED.position_drift**2)  # the filter's own part (the drift's is constant)
    before = (t > 9.0) & (t < 10.0)
    during = (t >= 10.0) & (t < 10.5 + FUSED.latency)
    assert sigma[during][:, 0].max() > 2 * sigma[before][:, 0].max()  # it knows it is blind
    drift = np.linalg.norm(err[during], axis=1).max()
    print(f"0.5 s without fixes at 3 m/s: dead-reckoned error at most {drift:.4f} m")
    assert drift < 0.1  # the IMU carries it through
    assert sigma[-1, 0] < 1.5 * sigma[before][:, 0].max()  # and the fixes bring it back


def test_mismatch_has_the_configured_magnitude_and_a_seeded_sign():
    true = QuadrotorParams.from_dict(PHYSICAL["bebop2"])
    m = Mismatch(mass=0.03, drag=0.05, motor_constant=0.05)
    signs = set()
    for seed in range(8):
        nominal = m.nominal(true, seed)
        assert abs(nominal.mass / true.mass - 1) == pytest.approx(0.03)
        assert np.allclose(np.abs(nominal.drag_translational / true.drag_translational - 1), 0.05)
        assert abs(nominal.k_thrust / true.k_thrust - 1) == pytest.approx(0.05)
        assert nominal.k_torque / true.k_torque == pytest.approx(nominal.k_thrust / true.k_thrust)
        signs.add(np.sign(nominal.mass - true.mass))
        assert m.nominal(true, seed).mass == nominal.mass  # seeded
    assert signs == {-1.0, 1.0}
    assert Mismatch().nominal(true, 3) is true
    with pytest.raises(ValueError, match="mass"):
        Mismatch(mass=-0.1)


def test_perfect_sensing_flies_on_the_true_state():
    true = QuadrotorParams.from_dict(PHYSICAL["bebop2"])
    sim = Simulator(true, home=(0, 0, 3), sensing=SensorSpec.perfect())
    assert sim.estimator is None
    sim.step()
    assert sim.estimate() is sim.x


def test_a_sensor_dropout_holds_hover_on_the_last_estimate_and_says_so():
    """0.5 s without fixes at 2 m/s: the failsafe brakes to a hover ahead on its dead-reckoned estimate, holds while
    blind, and takes the reference stream back only when the stream reaches the point where it holds."""
    true = QuadrotorParams.from_dict(PHYSICAL["bebop2"])
    sim = Simulator(true, home=(0.0, 0.0, 3.0), sensing=FUSED, mismatch=Mismatch(0.03, 0.05, 0.05), seed=2,
                    dropouts=[(4.0, 0.5)])
    log = []
    while sim.time < 12.0 - 1e-9:
        t = sim.time
        x = max(0.0, t - 1.0) * 2.0  # a line at 2 m/s along x after a 1 s hover
        sim.autopilot.submit_flat_setpoint(FlatSetpoint([x, 0.0, 3.0], [2.0 if t > 1.0 else 0.0, 0.0, 0.0]), t)
        sim.autopilot.submit_setpoint_heading(0.0, 0.0, t)
        out = sim.step()
        log.append((t, out.status, out.failsafe, out.setpoint.position.copy(), sim.state.position.copy(),
                    sim.estimator.position, sim.state.velocity.copy(), x))
    times = np.array([e[0] for e in log])
    lost = np.array([e[1] == HOVER_NO_FIX for e in log])
    flown = np.array([e[3] for e in log])
    truth, estimate = np.array([e[4] for e in log]), np.array([e[5] for e in log])
    first = times[lost][0]
    # reported within the fix timeout (plus the latency and a fix period) of the last fix before the dropout
    assert 4.0 + FUSED.fix_timeout - 0.03 <= first <= 4.0 + FUSED.fix_timeout + FUSED.latency + 0.03
    assert all(log[i][2] for i in np.nonzero(lost)[0])  # failsafe flag with the status
    assert all(e[1] == OK for e in log if e[0] < 3.9)
    # while the failsafe holds, it brakes straight ahead along the estimate's velocity (2 m/s at 4 m/s^2: to rest
    # 0.5 m ahead), at a constant deceleration
    hold = flown[lost]
    steps = np.diff(hold[:, 0])
    assert np.all(steps >= -1e-12) and np.all(np.diff(steps) <= 1e-9) and np.ptp(hold[:, 1:], axis=0).max() < 0.01
    ahead = hold[-1, 0] - estimate[np.nonzero(lost)[0][0] - 1, 0]
    assert 0.2 < ahead < 0.8, ahead
    rest = hold[-1]
    blind = (times >= 4.0) & (times < 4.5)
    error_blind = np.linalg.norm(truth[blind] - estimate[blind], axis=1).max()
    # the stream is taken back once the reference reaches the hold point, not before
    back = next(i for i in range(len(log)) if times[i] > first and log[i][1] == OK)
    assert abs(log[back][7] - rest[0]) <= 0.5 + 1e-9
    assert not any(log[i][1] == OK for i in range(np.nonzero(lost)[0][0], back))
    late = times > times[back] + 3.0
    tracking_after = np.abs(truth[late, 0] - np.array([e[7] for e in log])[late]).max()
    print(f"dropout at 4 s: failsafe at {first:.2f} s, braked {ahead:.2f} m ahead, estimate error while blind "
          f"at most {error_blind:.3f} m, stream taken back at {times[back]:.2f} s, tracking 3 s later "
          f"{tracking_after:.3f} m")
    assert error_blind < 0.15
    assert tracking_after < 0.15


@pytest.mark.parametrize("seed", [0, 1])
def test_a_mismatched_autopilot_starts_hovering_with_its_integral_settled(seed):
    """As after a take-off: no sag at the start of a flight while the integral winds up (without the settled
    integral a 3/5 % mass/motor error sags by centimetres for seconds)."""
    true = QuadrotorParams.from_dict(PHYSICAL["bebop2"])
    errors = {}
    for settled in (True, False):
        sim = Simulator(true, home=(0.0, 0.0, 3.0), mismatch=Mismatch(0.03, 0.05, 0.05), seed=seed)
        if not settled:
            sim.autopilot.controller.integral[:] = 0.0
        e = []
        while sim.time < 5.0:
            sim.autopilot.submit_flat_setpoint(FlatSetpoint.hover([0.0, 0.0, 3.0]), sim.time)
            sim.step()
            e.append(float(np.linalg.norm(sim.state.position - [0.0, 0.0, 3.0])))
        errors[settled] = max(e)
    assert errors[True] < 1e-3 and errors[False] > 0.01, errors
