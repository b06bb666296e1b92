"""Failsafes between the references coming over ROS and the flight controller (issue 5, "Bad input and faults").

- `SetpointGuard`: refuses NaN/Inf and jumps, rides out a refused or missing sample on the Taylor extrapolation of
  the last good one ("hold the last safe state"), slowing down along it (`slowing_extrapolation`), and switches to a
  hover failsafe (brake and hold, `BrakingStop`) once the last good setpoint is older than 0.5 s of simulation time.
  Every decision is reported in `status`.
- `HeadingSelector`: uses the camera controller's heading while it is alive, else the heading of /mission/setpoint,
  and turns smoothly (rate-limited) whenever the source changes or jumps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cinecopter_ros.angles import wrap_angle
from cinecopter_ros.sim.controller import FlatSetpoint

OK = "ok"
HOLD_NAN = "holding_last_safe_setpoint:non_finite"
HOLD_JUMP = "holding_last_safe_setpoint:jump"
HOLD_MISSING = "holding_last_safe_setpoint:missing"
HOVER_STALE = "hover_failsafe:stale_setpoint"
HOVER_NONE = "hover_failsafe:no_setpoint"
HOVER_NO_FIX = "hover_failsafe:no_position_fix"


@dataclass(frozen=True)
class BrakingStop:
    """The hover failsafe's reference: from the drone's position p0 and velocity v0 at t0, a constant deceleration
    along -v0 to rest, then a hover there.

    Why a braking trajectory, not a hover point placed at the stopping distance: a controller handed a far point at
    zero velocity first accelerates towards it (its position error outweighs its velocity error), then overshoots;
    at a corner that carried the drone past the waypoint and out of the corridor by 1.7 m (chaos flights, example 1
    with the references cut at 6.5 s). Flown with its velocity and deceleration as feedforward, the stop is the
    shortest one the deceleration allows.
    """

    t0: float
    p0: np.ndarray
    v0: np.ndarray
    deceleration: float

    @property
    def duration(self) -> float:
        return float(np.linalg.norm(self.v0)) / self.deceleration

    @property
    def rest(self) -> np.ndarray:
        """Where the drone comes to rest: p0 + v0 |v0| / (2 a)."""
        return self.p0 + self.v0 * (self.duration / 2)

    def at(self, t: float) -> FlatSetpoint:
        speed = float(np.linalg.norm(self.v0))
        if speed < 1e-6 or t - self.t0 >= self.duration:
            return FlatSetpoint.hover(self.rest)
        tau = max(0.0, t - self.t0)
        brake = -self.v0 / speed * self.deceleration
        return FlatSetpoint(self.p0 + self.v0 * tau + brake * tau**2 / 2, self.v0 + brake * tau, brake)


#: s a stop lasts at least: below 2 m/s at 4 m/s^2 the deceleration is |v| / 0.5 s, so that a drone barely moving
#: (its estimate's noise, a reference creeping) is not handed a full brake's acceleration in a random direction
#: (at 3 m/s^2 a 17 degree step of the thrust direction: 0.28 rad in test_flight_faults).
MIN_STOP_S = 0.5


def stop_deceleration(deceleration: float, speed: float) -> float:
    """The deceleration a stop from ``speed`` uses: ``deceleration``, or less so that it lasts MIN_STOP_S."""
    return min(float(deceleration), float(speed) / MIN_STOP_S)


#: s of missing samples ridden out at full speed before the guard slows down: late periods of a loaded graph (a few
#: periods) fly the exact extrapolation, with no deceleration in the feedforward.
SLOWING_AFTER = 0.1


#: s over which the slowing's deceleration ramps up (from 0 to its value): no step in the acceleration feedforward,
#: which the attitude loop would overshoot (a 4 m/s^2 step: 6.1 m/s^2 flown, test_sim_closed_loop).
SLOWING_RAMP = 0.1


def _time_scale(u: float, k: float, ramp: float) -> tuple[float, float, float]:
    """(tau, tau', tau'') of a path parameter whose rate falls from 1 with tau'' ramping linearly from 0 to -k over
    ``ramp`` s, then constant, down to tau' = 0 (rest); u >= 0 is the time since the slowing began."""
    if u <= ramp:
        return u - k * u**3 / (6 * ramp), 1.0 - k * u**2 / (2 * ramp), -k * u / ramp
    tau_r = ramp - k * ramp**2 / 6
    w = min(u - ramp, 1.0 / k - ramp / 2)  # tau' = 1 - k (ramp / 2 + w) reaches 0 at w = 1/k - ramp/2
    rate = 1.0 - k * (ramp / 2 + w)
    return tau_r + w - k * (ramp * w / 2 + w**2 / 2), rate, (-k if w < 1.0 / k - ramp / 2 else 0.0)


def slowing_extrapolation(setpoint: FlatSetpoint, age: float, deceleration: float,
                          after: float = SLOWING_AFTER) -> FlatSetpoint:
    """The last good setpoint extrapolated by ``age`` s along its own Taylor path: exactly for the first ``after``
    s, then with the speed along that path falling, its deceleration ramped up over SLOWING_RAMP to
    ``deceleration``, down to rest (time scaled: tau'' = -k after the ramp, k = deceleration / |v|).

    Why slow down while riding out missing samples: references that stop for good are then met by a drone already
    slowing, so the hover failsafe at 0.5 s has little speed left to brake away; at a corner that is what keeps the
    stop inside the corridor (test_sim_failsafe_corners.py). The jerk and snap are scaled by tau'^3 and tau'^4
    only (their tau'' terms left out): feedforward.
    """
    if age <= after or deceleration <= 0:
        return setpoint.extrapolated(age)
    start = setpoint.extrapolated(after)
    speed = float(np.linalg.norm(start.velocity))
    if speed < 1e-6:
        return setpoint.extrapolated(age)
    k = stop_deceleration(deceleration, speed) / speed
    tau, rate, accel = _time_scale(age - after, k, SLOWING_RAMP)
    e = start.extrapolated(tau)
    if rate <= 0.0:
        return FlatSetpoint.hover(e.position)
    return FlatSetpoint(e.position, e.velocity * rate, e.acceleration * rate**2 + e.velocity * accel,
                        e.jerk * rate**3, e.snap * rate**4)


@dataclass
class GuardOutput:
    setpoint: FlatSetpoint
    status: str  # one of the constants above
    failsafe: bool  # True when hovering on the failsafe


class SetpointGuard:
    """Validates flat setpoints and produces the one the controller flies now.

    Args:
        stale_timeout: sim seconds after the last good setpoint before the hover failsafe (issue: 0.5 s).
        max_jump: metres a new setpoint may differ from the extrapolation of the previous good one.
        brake_deceleration: m/s^2 of the slowing down while missing samples are ridden out (after 0.1 s) and of the
            hover failsafe's stop (:class:`BrakingStop`). 4 m/s^2, four times the plans' default style bound: an
            emergency stop both airframes fly within their tilt (about 22 degrees), short enough that references
            cut at any instant of the corner sweep (test_sim_failsafe_corners.py) leave the drone within 0.41 m of
            its leg's corridor (3 m/s^2: 0.48 m without the ramp of the slowing).
    """

    def __init__(self, stale_timeout: float = 0.5, max_jump: float = 0.5, brake_deceleration: float = 4.0):
        self.stale_timeout = float(stale_timeout)
        self.max_jump = float(max_jump)
        self.brake_deceleration = float(brake_deceleration)
        self._good: FlatSetpoint | None = None
        self._good_time: float | None = None
        self._hover: BrakingStop | None = None
        self._hover_reason = HOVER_STALE
        self._held = False  # a hold() in force: no setpoint is taken until release()
        self._pending_status = OK
        self.rejected = 0

    def submit(self, setpoint: FlatSetpoint, stamp: float) -> str:
        """Offer a new setpoint stamped with sim time; returns OK or the reason it was refused."""
        if not setpoint.is_finite() or not math.isfinite(stamp):
            self.rejected += 1
            self._pending_status = HOLD_NAN
            return HOLD_NAN
        if self._held:
            return self._hover_reason  # not flown, not a bad setpoint either: the autopilot cannot fly it now
        if self._hover is not None:
            # Hovering after a failsafe: a stream may resume only from where the drone holds (a new mission starts
            # with its approach leg there), never with a jump that the failsafe would otherwise let through.
            pred = self._hover.at(stamp)
        elif self._good is not None:
            pred = slowing_extrapolation(self._good, max(0.0, stamp - self._good_time), self.brake_deceleration)
        else:
            pred = None
        if pred is not None:
            if float(np.linalg.norm(setpoint.position - pred.position)) > self.max_jump:
                self.rejected += 1
                self._pending_status = HOLD_JUMP
                return HOLD_JUMP
        self._good, self._good_time = setpoint, float(stamp)
        self._hover = None
        self._hover_reason = HOVER_STALE
        self._pending_status = OK
        return OK

    def hold(self, reason: str, now: float, position, velocity) -> None:
        """Hover failsafe for a reason outside the setpoint stream (HOVER_NO_FIX): brake and hold from here; the
        stream resumes only from where the drone holds, as after a stale setpoint."""
        if self._hover is None:
            self._hover = self._stop(now, position, velocity)
        self._hover_reason = reason
        self._held = True

    def release(self) -> None:
        """The cause of hold() is gone: keep hovering, and take setpoints again from where the drone holds."""
        self._held = False

    def current(self, now: float, position, velocity) -> GuardOutput:
        """The setpoint to fly at sim time `now`, given the drone's position and velocity (for the hover point)."""
        if self._good is None:
            if self._hover is None:
                self._hover = self._stop(now, position, velocity)
            return GuardOutput(self._hover.at(now),
                               HOVER_NONE if self._hover_reason == HOVER_STALE else self._hover_reason, True)
        age = now - self._good_time
        if age > self.stale_timeout or self._hover is not None:
            if self._hover is None:
                self._hover = self._stop(now, position, velocity)
                self._hover_reason = HOVER_STALE
            return GuardOutput(self._hover.at(now), self._hover_reason, True)
        status = self._pending_status
        if age > 1e-9 and status == OK:
            status = HOLD_MISSING
        sp = self._good if age <= 1e-9 else slowing_extrapolation(self._good, age, self.brake_deceleration)
        return GuardOutput(sp, status, False)

    @property
    def hover_since(self) -> float | None:
        """Sim time the hover failsafe engaged (None when not hovering on it)."""
        return None if self._hover is None else self._hover.t0

    @property
    def last_good_stamp(self) -> float | None:
        """Stamp of the newest setpoint taken (None before the first)."""
        return self._good_time

    def _stop(self, now: float, position, velocity) -> BrakingStop:
        v = np.asarray(velocity, dtype=float).copy()
        return BrakingStop(float(now), np.asarray(position, dtype=float).copy(), v,
                           max(1e-9, stop_deceleration(self.brake_deceleration, float(np.linalg.norm(v)))))


class HeadingSelector:
    """Heading source selection with a smooth transition (issue 5: "turns smoothly (rate-limited)").

    The output follows the chosen source exactly while locked on it. After a switch (camera controller lost or
    back) or a jump it slews with a bounded rate `max_rate` and a bounded angular acceleration `max_acceleration`
    (a trapezoidal profile, so the yaw feedforward has no steps) until it has caught up, then locks again.
    """

    def __init__(self, camera_timeout: float = 0.5, max_rate: float = math.radians(18.0),
                 max_acceleration: float = math.radians(60.0)):
        self.camera_timeout = float(camera_timeout)
        self.max_rate = float(max_rate)
        self.max_acc = float(max_acceleration)
        self._cam = None  # (heading, rate, acc, stamp)
        self._sp = None  # (heading, rate, stamp)
        self.heading = None
        self.rate = 0.0
        self.locked = True
        self.source = "none"

    def submit_camera(self, heading: float, rate: float, acceleration: float, stamp: float) -> bool:
        if all(map(math.isfinite, (heading, rate, acceleration, stamp))):
            self._cam = (heading, rate, acceleration, stamp)
            return True
        return False

    def submit_setpoint(self, heading: float, rate: float, stamp: float) -> bool:
        if all(map(math.isfinite, (heading, rate, stamp))):
            self._sp = (heading, rate, stamp)
            return True
        return False

    def update(self, now: float, dt: float, fallback_heading: float):
        """Returns (heading, heading_rate, heading_acceleration, source) for the controller."""
        if self._cam is not None and now - self._cam[3] <= self.camera_timeout:
            target, rate, acc, src = self._cam[0], self._cam[1], self._cam[2], "camera"
        elif self._sp is not None:
            target, rate, acc, src = self._sp[0], self._sp[1], 0.0, "setpoint"
        else:
            target, rate, acc, src = fallback_heading, 0.0, 0.0, "hold"
        if self.heading is None:
            self.heading, self.rate = target, rate
        if src != self.source and self.source != "none":
            self.locked = False
        err = wrap_angle(target - self.heading)
        if self.locked and abs(err) > self.max_rate * dt + abs(rate) * dt + 1e-9:
            self.locked = False  # the source jumped
        self.source = src
        if self.locked:
            self.heading, self.rate = target, rate
            return target, rate, acc, src
        # trapezoidal slew on the error, relative to the target's own motion
        rel_rate = self.rate - rate
        want = math.copysign(min(self.max_rate, math.sqrt(2 * self.max_acc * abs(err))), err)
        dv = max(-self.max_acc * dt, min(self.max_acc * dt, want - rel_rate))
        rel_rate += dv
        # the absolute rate within max_rate too (or the source's own, if faster): a camera that turns with the drone
        # (no camera references) turns at most that fast, however far behind the source the drone is
        bound = max(self.max_rate, abs(rate))
        self.rate = max(-bound, min(bound, rate + rel_rate))
        rel_rate = self.rate - rate
        self.heading = wrap_angle(self.heading + self.rate * dt)
        if abs(wrap_angle(target - self.heading)) < 1e-3 and abs(rel_rate) < self.max_acc * dt * 1.5:
            self.locked = True
            self.heading, self.rate = target, rate
        return self.heading, self.rate, acc + dv / dt, src
