"""Camera references that follow a moving subject (contract §1 ``poi: {target}``, ``vertigo: {target}``).

On the legs whose yaw, pitch or zoom follow a subject, the references of (5.3), (5.4) and (5.7)-(5.8) are computed
in flight from the drone's planned position at the trajectory time and the subject's position PREDICTED at the
graph time the reference is for (:class:`cinecopter_ros.camera.subject.SubjectTracker`): the heading MPC's preview
(§5.3.3) thus sees where the subject will be over its horizon. While a subject is not tracked (no pose yet, poses
stopped for over 1 s) the leg's references are the ones planned with its ``point`` (held when it has none).

Pitch and zoom have no virtual model: on plans that follow a subject they go through :class:`SecondOrderFollower`,
a rate- and acceleration-limited follower with the target's rate as feed-forward, so switching between the planned
and the followed reference (lock-on, loss) is a smooth turn, never a jump.
"""
from __future__ import annotations

import bisect
import math
import time

import numpy as np

from cinecopter_ros.camera import references as ref
from cinecopter_ros.flightplan.model import Poi, Vertigo


class SecondOrderFollower:
    """x follows a target with |x'| <= rate and |x''| <= accel: the braking-curve speed towards the target, plus the
    target's own rate, each period (the online counterpart of the per-axis clamp (5.21), with an acceleration)."""

    def __init__(self, value: float, rate: float, accel: float):
        self.x, self.v = float(value), 0.0
        self.rate, self.accel = float(rate), float(accel)

    def step(self, target: float, target_rate: float, dt: float) -> tuple[float, float]:
        # the error left once the target's own motion over this period is followed
        e = target - self.x - target_rate * dt
        # towards the target at a speed that still stops on it (v^2 = 2 a e), at most the rest of the way
        correction = math.copysign(min(self.rate, math.sqrt(2.0 * self.accel * abs(e)), abs(e) / dt), e)
        v_des = max(-self.rate, min(self.rate, target_rate + correction))
        self.v += max(-self.accel * dt, min(self.accel * dt, v_des - self.v))
        self.x += self.v * dt
        return self.x, self.v


def _subject_legs(plan, leg_times) -> dict:
    """axis -> [(t_start, t_end, behaviour)] of the legs whose behaviour follows a subject (trajectory time)."""
    out = {"yaw": [], "pitch": [], "zoom": []}
    for i, w in enumerate(plan.waypoints[1:], start=1):
        cam = w.segment.camera if w.segment is not None else None
        for axis in out:
            b = cam.axis(axis) if cam is not None else None
            if isinstance(b, (Poi, Vertigo)) and b.target:
                out[axis].append((float(leg_times[i - 1]), float(leg_times[i]), b))
    return out


class SubjectReferences:
    """Args: the plan, the reference track's leg times and sample times, the drone's planned positions at those
    times (n, 3), and whether to predict (False: the ablation, the last measured position held)."""

    def __init__(self, plan, leg_times, times, positions, predict: bool = True):
        self.legs = _subject_legs(plan, leg_times)
        self.t = np.asarray(times, float)
        self.positions = np.asarray(positions, float)
        self._times = self.t.tolist()  # for bisect
        self.predict = bool(predict)
        self.trackers: dict = {}  # name -> SubjectTracker (the node's, or a test's)
        self.zoom_base: dict = {}  # leg start -> (zoom, distance) of a followed vertigo

    @property
    def active(self) -> bool:
        return any(self.legs.values())

    @property
    def names(self) -> list[str]:
        return sorted({b.target for legs in self.legs.values() for *_, b in legs})

    def behaviour(self, axis: str, tt: float):
        """(leg start, behaviour) following a subject on ``axis`` at trajectory time tt, else None."""
        for a, b, beh in self.legs[axis]:
            if a <= tt < b or (tt >= b and b == self.t[-1] and a <= tt):
                return a, beh
        return None

    def drone(self, tt) -> np.ndarray:
        """The drone's planned position at trajectory time(s) tt: np.interp per axis (linear between the samples,
        held outside them); a scalar tt, several times per control period, by bisection on the sample times
        instead, which costs a tenth of three np.interp calls."""
        if np.ndim(tt) or math.isnan(tt):
            tt = np.asarray(tt, float)
            return np.stack([np.interp(tt, self.t, self.positions[:, k]) for k in range(3)], axis=-1)
        x, t = float(tt), self._times
        i = bisect.bisect_right(t, x) - 1
        if i < 0:
            return self.positions[0].copy()
        if i >= len(t) - 1:
            return self.positions[-1].copy()
        w = (x - t[i]) / (t[i + 1] - t[i])
        return self.positions[i] + w * (self.positions[i + 1] - self.positions[i])

    def subject(self, name: str, sim_time, now: float):
        """Where subject ``name`` is (predicted) at graph time(s) ``sim_time``; None when it is not tracked now."""
        tr = self.trackers.get(name)
        if tr is None or not tr.tracking(now):
            return None
        if self.predict:
            return tr.predict(sim_time)
        held = np.asarray(tr.last_position, float)
        return np.broadcast_to(held, np.shape(sim_time) + (3,)) if np.ndim(sim_time) else held

    def angle(self, axis: str, tt: float, sim_time: float, now: float) -> float | None:
        """The followed yaw or pitch (rad) at trajectory time tt for graph time sim_time; None: not followed."""
        hit = self.behaviour(axis, tt)
        if hit is None:
            return None
        b = hit[1]
        s = self.subject(b.target, sim_time, now)
        if s is None:
            return None
        fn = ref.poi_yaw if axis == "yaw" else ref.poi_pitch
        v = float(fn(self.drone(tt), s, b.effective_offset))
        return None if math.isnan(v) else math.radians(v)

    def zoom(self, tt: float, sim_time: float, now: float, planned_zoom, zoom_range) -> float | None:
        """(5.7)-(5.8) on the subject: m = m_start ||s - p|| / d_start, from the first instant of the leg the subject
        is tracked; None: not followed."""
        hit = self.behaviour("zoom", tt)
        if hit is None:
            return None
        start, b = hit
        s = self.subject(b.target, sim_time, now)
        if s is None:
            return None
        d = float(np.linalg.norm(np.asarray(s) - self.drone(tt)))
        if start not in self.zoom_base:
            if d < 1e-6:
                return None
            self.zoom_base[start] = (float(planned_zoom(start)), d)
        z0, d0 = self.zoom_base[start]
        return float(np.clip(z0 * d / d0, *zoom_range))


def follow_offline(controller, subject_position, duration: float, rate_hz: float = 30.0, latency: float = 0.05,
                   corrupt=None, camera_offset=None) -> dict:
    """The camera controller following a subject without a graph (tests, benchmarks): the subject's true position
    ``subject_position(t)`` is measured every 1/rate_hz s, delivered ``latency`` s later to the controller's
    trackers (one SubjectTracker per followed name, created here), and the controller steps every control period
    from the trajectory's start (the camera taken where its reference is). ``corrupt(stamp, position) -> list of
    (stamp, position)`` may replace a measurement (bad input). Returns arrays: t, framing error (rad, optical axis
    vs the TRUE direction), rate (rad/s, the published angular velocity), orientation (published), solve_time (s
    per step, MPC), step_time (s, wall, the whole controller step with the predictions), tracking."""
    from cinecopter_ros.camera.subject import SubjectTracker

    follow = controller.follow
    trackers = {n: SubjectTracker(n) for n in follow.names}
    follow.trackers = trackers
    dt = controller.config.control_period
    every = max(1, int(round(1.0 / (rate_hz * dt))))
    pending: list = []
    out = {k: [] for k in ("t", "framing", "rate", "solve_time", "step_time", "tracking", "orientation")}
    steps = int(round(duration / dt))
    for k in range(steps + 1):
        now = k * dt
        if k % every == 0:
            p = np.asarray(subject_position(now), float)
            for m in (corrupt(now, p) if corrupt else [(now, p)]):
                pending.append((now + latency, m))
        while pending and pending[0][0] <= now + 1e-9:
            _, (stamp, p) = pending.pop(0)
            camera = follow.drone(min(now, controller.duration)) if camera_offset is None else camera_offset(now)
            for tr in trackers.values():
                tr.update(stamp, p, now, camera)
        tt = min(now, controller.duration)
        t0 = time.perf_counter()
        cmd = controller.step(tt, now=now)
        out["step_time"].append(time.perf_counter() - t0)
        axis = cmd.orientation[:, 0]
        d = np.asarray(subject_position(now), float) - follow.drone(tt)
        out["t"].append(now)
        out["framing"].append(math.atan2(float(np.linalg.norm(np.cross(axis, d))), float(axis @ d)))
        out["rate"].append(float(np.linalg.norm(cmd.angular_velocity)))
        out["orientation"].append(cmd.orientation)
        out["solve_time"].append(cmd.solve_time)
        out["tracking"].append(all(tr.tracking(now) for tr in trackers.values()))
    res = {k: np.asarray(v) for k, v in out.items()}
    res["trackers"] = trackers
    return res
