"""The camera controller core (no rclpy): references -> NMFC heading + smoothed pitch/roll/zoom -> camera command.

Built once per (plan, trajectory): the references of the whole mission (:mod:`track`), the undersampled non-causal
smoothing of pitch, roll and zoom (:mod:`smoothing`, §5.3.4) and the heading NMFC (:mod:`nmfc`) on the yaw virtual
model identified from the drone's physics file (:mod:`virtual_model`). ``step(trajectory_time)`` is called once per
control period (the 100 Hz flat setpoints): the NMFC previews the rate-limited yaw reference from the trajectory
time on, so holding at one trajectory time (before the start, after the end) settles the camera still.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from cinecopter_ros.camera.follow import SecondOrderFollower, SubjectReferences
from cinecopter_ros.camera.mpc import MpcWeights
from cinecopter_ros.camera.nmfc import HeadingNMFC
from cinecopter_ros.camera.preroll import ALIGNED, DEFAULT_ACCELERATION, Slew
from cinecopter_ros.camera.smoothing import DEFAULT_SIGMA, UndersampledSmoother
from cinecopter_ros.camera.references import DEFAULT_RATE_MARGIN
from cinecopter_ros.camera.track import CameraReferenceTrack, camera_references
from cinecopter_ros.camera.virtual_model import YawVirtualModel, identify_from_profile
from cinecopter_ros.attitude_fusion import zyx_angles
from cinecopter_ros.quaternion import geodesic_angle


@dataclass
class CameraControlConfig:
    """What ``config/camera_mpc.yaml`` holds (written by scripts/tune_mpc.py), with the thesis' defaults."""

    weights: MpcWeights = field(default_factory=MpcWeights)
    control_period: float = 0.01  # Ts (s): one flat setpoint
    T_mpc: float = 0.1  # s (thesis §5.3.5)
    u_max: float = 3.0  # rad/s^2, bound (5.19) on the yaw action reference
    hold: str = "foh"  # foh (thesis) or zoh (the rejected variant, for comparisons)
    solver: str = "auto"  # auto | explicit | osqp
    rate_reference: str = "zero"  # r_ref, rdot_ref of the preview: zero (thesis), or derivatives of psi_ref
    smoothing_sigma: float = DEFAULT_SIGMA  # s, non-causal low-pass of pitch/roll/zoom
    rate_margin: float = DEFAULT_RATE_MARGIN  # the reference is rate-limited to this fraction of the camera rate
    preroll_acceleration: float = DEFAULT_ACCELERATION  # rad/s^2 of the pre-roll turn (camera/preroll.py)
    follow_acceleration: float = math.radians(45.0)  # rad/s^2 of pitch on plans that follow a subject
    subject_prediction: bool = True  # predict the subject over the horizon (False: last pose held, an ablation)
    model: YawVirtualModel | None = None  # default: identified from the drone's physics file

    @property
    def K(self) -> int:
        K = self.T_mpc / self.control_period
        if abs(K - round(K)) > 1e-9 or round(K) < 1:
            raise ValueError(f"T_mpc / control_period must be a positive integer, got {self.T_mpc}/{self.control_period}")
        return int(round(K))

    @classmethod
    def from_dict(cls, d: dict | None) -> "CameraControlConfig":
        d = dict(d or {})
        c = cls()
        if "weights" in d:
            c.weights = MpcWeights.from_dict(dict(d.pop("weights")))
        if "model" in d:
            m = d.pop("model")
            c.model = YawVirtualModel(**{k: float(v) for k, v in dict(m).items()}) if m else None
        for key in ("control_period", "T_mpc", "u_max", "smoothing_sigma", "rate_margin", "preroll_acceleration",
                    "follow_acceleration"):
            if key in d:
                v = d.pop(key)
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                    raise ValueError(f"camera_mpc.{key}: must be a finite number > 0, got {v!r}")
                setattr(c, key, float(v))
        if "subject_prediction" in d:
            v = d.pop("subject_prediction")
            if not isinstance(v, bool):
                raise ValueError(f"camera_mpc.subject_prediction: must be true or false, got {v!r}")
            c.subject_prediction = v
        for key in ("hold", "solver", "rate_reference"):
            if key in d:
                setattr(c, key, str(d.pop(key)))
        d.pop("tuning", None)  # the tuning report, informative
        if d:
            raise ValueError(f"camera_mpc: unknown keys {sorted(d)}")
        _ = c.K
        return c

    @classmethod
    def from_yaml(cls, path) -> "CameraControlConfig":
        with open(Path(path), encoding="utf-8") as f:
            doc = yaml.safe_load(f) or {}
        if not isinstance(doc, dict):
            raise ValueError(f"{path}: must be a mapping")
        return cls.from_dict(doc)


@dataclass
class CameraCommand:
    """What the camera controller publishes for one control period (rad, rad/s, ENU / FLU)."""

    heading: float
    yaw_rate: float
    yaw_acceleration: float
    feedforward: float
    yaw: float
    pitch: float
    roll: float
    orientation: np.ndarray  # 3x3, camera FLU -> map
    angular_velocity: np.ndarray  # (3,) rad/s in map
    zoom: float
    zoom_rate: float
    solve_time: float


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def euler_rates_to_world(yaw, pitch, roll, yaw_rate, pitch_rate, roll_rate) -> np.ndarray:
    """World angular velocity of R = Rz(yaw) Ry(pitch) Rx(roll): yaw_rate e_z + Rz p_rate e_y + Rz Ry r_rate e_x."""
    Rz = _rz(yaw)
    Rzy = Rz @ _ry(pitch)
    return np.array([0.0, 0.0, yaw_rate]) + Rz[:, 1] * pitch_rate + Rzy[:, 0] * roll_rate


def slew_from(start: float, target, max_steps) -> np.ndarray:
    """y[0] = start, y[k] = y[k-1] + clip(target[k] - y[k-1], +-max_steps[k-1]) (the per-axis clamp (5.21))."""
    target = np.asarray(target, float)
    y = np.empty_like(target)
    y[0] = start
    for k in range(1, target.size):
        d = target[k] - y[k - 1]
        if abs(d) <= max_steps[k - 1] and abs(target[k - 1] - y[k - 1]) < 1e-12:
            y[k:] = target[k:]  # caught up: the rest of the reference is already rate-limited
            break
        y[k] = y[k - 1] + min(max_steps[k - 1], max(-max_steps[k - 1], d))
    return y


class CameraController:
    """Args: validated plan (FlightPlan), its trajectory, the DroneProfile, a CameraControlConfig, and the heading
    the virtual model starts from (default: the reference's first value; a re-plan passes the current heading so
    the camera moves on smoothly instead of jumping), and the camera orientation the output starts from (default:
    the reference's; a controller started mid-flight passes the flown one)."""

    def __init__(self, plan, trajectory, profile, config: CameraControlConfig | None = None,
                 initial_heading: float | None = None):
        self.config = config or CameraControlConfig()
        c = self.config
        self.track: CameraReferenceTrack = camera_references(plan, trajectory, profile, c.control_period,
                                                             c.rate_margin)
        t = self.track.t
        if initial_heading is not None and math.isfinite(initial_heading):
            # the whole yaw reference by whole turns so that it starts on the nearest turn to the current heading
            shift = 2 * math.pi * round((initial_heading - self.track.yaw[0]) / (2 * math.pi))
            self.track.yaw = self.track.yaw + shift
        start_heading = self.track.yaw[0] if initial_heading is None else float(initial_heading)
        self.pitch = UndersampledSmoother(t, self.track.pitch, c.T_mpc, c.smoothing_sigma)
        self.roll = UndersampledSmoother(t, self.track.roll, c.T_mpc, c.smoothing_sigma)
        self.zoom = UndersampledSmoother(t, self.track.zoom, c.T_mpc, c.smoothing_sigma)
        self.model = c.model or identify_from_profile(profile)
        self.nmfc = HeadingNMFC(self.model, c.control_period, c.K, c.weights, c.u_max, c.hold, c.solver,
                                start_heading, c.rate_reference, rate_limit=self.track.rate_limit)
        self.duration = float(t[-1])
        self.conditions = list(self.track.conditions)
        self._yaw_t, self._yaw_v = t, self.track.yaw
        self._last_t = None
        self._R_out = None
        self.preroll: Slew | None = None
        self.preroll_s = 0.0
        self._preroll_yaw = 0.0
        self.follow = SubjectReferences(plan, self.track.leg_times, t, trajectory.evaluate(t + trajectory.pieces[0].t0),
                                        c.subject_prediction)
        self.zoom_range = (float(profile.zoom_min), float(profile.zoom_max))
        self._pitch_follower: SecondOrderFollower | None = None
        self._zoom_follower: SecondOrderFollower | None = None
        self._last_pitch: float | None = None
        self.output_limited = 0
        self.camera_rate = math.radians(profile.camera_rate_deg_s)
        if initial_heading is not None and abs(initial_heading - self.track.yaw[0]) > 1e-9:
            # hand-over from another plan: reach the new reference at the rate limit, never by a jump
            self._yaw_v = slew_from(start_heading, self.track.yaw, self.track.rate_limit * np.diff(t))
            self.conditions.append(f"heading hand-over from {math.degrees(start_heading):.1f} deg to the plan's "
                                   f"{math.degrees(self.track.yaw[0]):.1f} deg at the rate limit")

    @property
    def preroll_rate(self) -> float:
        """Cruise rate (rad/s) of the pre-roll: the references' own rate limit."""
        return self.track.rate_limit

    def start_orientation(self) -> np.ndarray:
        """The camera orientation the shot starts with (what ``step(0)`` commands once settled)."""
        return _rz(self._yaw_v[0]) @ _ry(float(self.pitch(0.0))) @ _rx(float(self.roll(0.0)))

    def resume_from(self, R_camera) -> None:
        """A controller started mid-flight (a restarted node, a new plan spliced in): the output guard turns the
        camera from where it is (3x3, from /camera/pose) to the reference at the rate limit instead of jumping."""
        R = np.asarray(R_camera, float)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ValueError("resume_from: the camera orientation must be a finite 3x3 rotation")
        self._R_out = R

    def start_from(self, R_camera) -> float:
        """Start from the actual camera orientation ``R_camera`` (3x3, from /camera/pose) instead of the plan's start:
        while the trajectory time does not advance (the executor's pre-roll and approach), the camera turns on the
        geodesic to the start orientation (camera/preroll.py); if the trajectory starts first, the camera chases it
        at the rate limit. Call before the first step. Returns the pre-roll's duration (0: already there)."""
        R = np.asarray(R_camera, float)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ValueError("start_from: the camera orientation must be a finite 3x3 rotation")
        yaw = zyx_angles(R)[0]
        # the whole reference by whole turns, so that the shot starts on the turn nearest the actual camera
        R0 = self.start_orientation()
        slew = Slew(R, R0, self.preroll_rate, self.config.preroll_acceleration)
        end_yaw = self._slew_yaw(slew, yaw)
        shift = 2 * math.pi * round((end_yaw - self._yaw_v[0]) / (2 * math.pi))
        self._yaw_v = self._yaw_v + shift
        self.nmfc.reset(yaw)
        self._R_out = R
        if geodesic_angle(R, R0) < ALIGNED:
            self.preroll = None
            return 0.0
        self.preroll, self.preroll_s, self._preroll_yaw = slew, 0.0, yaw
        self.conditions.append(f"pre-roll: camera turns {math.degrees(slew.angle):.1f} deg from its actual "
                               f"orientation to the shot's start in {slew.duration:.1f} s")
        return slew.duration

    def continue_from(self, other: "CameraController") -> None:
        """Take over the shot ``other`` started (a newer window of the same plan, before the trajectory starts): its
        pre-roll goes on where it is (restarted from the actual camera it would hold still again, then turn
        late, and the trajectory would start under a camera still turning), on the same yaw turn, with its virtual
        model's state and last output."""
        self._yaw_v = self._yaw_v + 2 * math.pi * round((other._yaw_v[0] - self._yaw_v[0]) / (2 * math.pi))
        self.nmfc = other.nmfc
        self.preroll, self.preroll_s, self._preroll_yaw = other.preroll, other.preroll_s, other._preroll_yaw
        self._R_out, self._last_t, self._last_pitch = other._R_out, other._last_t, other._last_pitch
        self._pitch_follower, self._zoom_follower = other._pitch_follower, other._zoom_follower

    @staticmethod
    def _slew_yaw(slew: Slew, yaw0: float, samples: int = 64) -> float:
        """Yaw at the end of the slew, unwrapped continuously from ``yaw0``."""
        y = yaw0
        for s in np.linspace(0.0, slew.duration, samples)[1:]:
            a = zyx_angles(slew.at(s)[0])[0]
            y += (a - y + math.pi) % (2 * math.pi) - math.pi
        return y

    def _preroll_angles(self, s: float, near: float) -> tuple[float, float, float]:
        """(yaw unwrapped near ``near``, pitch, roll) of the pre-roll at its time s."""
        y, p, r = zyx_angles(self.preroll.at(s)[0])
        return near + (y - near + math.pi) % (2 * math.pi) - math.pi, p, r

    def _preroll_step(self, tt: float, periods: int):
        """One pre-roll period (trajectory time frozen): the NMFC previews the turn's yaw, pitch and roll follow it."""
        dt = self.config.control_period
        solve_time = 0.0
        for _ in range(periods):
            s0 = self.preroll_s
            base = self._preroll_yaw

            def reference(times, s0=s0, base=base):
                out, near = [], base
                for t in np.atleast_1d(times):
                    near = self._preroll_angles(s0 + (t - tt), near)[0]
                    out.append(near)
                return np.array(out)

            h = self.nmfc.step(reference, tt)
            solve_time += h.solve_time
            self.preroll_s += dt
            self._preroll_yaw = self._preroll_angles(self.preroll_s, base)[0]
        _, pitch, roll = self._preroll_angles(self.preroll_s, self._preroll_yaw)
        eps = 1e-3
        _, p2, r2 = self._preroll_angles(self.preroll_s + eps, self._preroll_yaw)
        moving = self.preroll_s < self.preroll.duration
        p_rate, r_rate = ((p2 - pitch) / eps, (r2 - roll) / eps) if moving else (0.0, 0.0)
        if not moving:
            self.preroll = None  # from now on the frozen start reference (the same orientation)
        return h, pitch, roll, p_rate, r_rate, solve_time

    def _limit_output(self, R, w, periods: int = 1):
        """Last guard of the rate bound on what is published: the yaw (MPC) and pitch/roll (filter) are smoothed
        separately, and near a look-down (pitch ~ 90 deg, where yaw and roll turn about the same axis) their
        combination can exceed what each respects. Clamp the step from the last output on the geodesic."""
        if self._R_out is None:
            self._R_out = R
            return R, w
        M = self._R_out.T @ R  # body-frame step
        dt = self.config.control_period * periods
        step = self.camera_rate * dt * (1.0 - 1e-9)  # strictly within the bound
        if 0.5 * (M[0, 0] + M[1, 1] + M[2, 2] - 1.0) < math.cos(step):  # angle of the step > bound (trace test)
            d = Rotation.from_matrix(M).as_rotvec()
            a = float(np.linalg.norm(d))
            self.output_limited += 1
            R = self._R_out @ Rotation.from_rotvec(d * (step / a)).as_matrix()
            w = self._R_out @ (d * (step / a)) / dt  # world frame
        elif np.linalg.norm(w) > self.camera_rate:
            w = w * (self.camera_rate * (1.0 - 1e-9) / np.linalg.norm(w))
        self._R_out = R
        return R, w

    def yaw_reference(self, times):
        return np.interp(times, self._yaw_t, self._yaw_v)

    def _yaw_function(self, t_ref: float, frozen: bool, now: float | None):
        """The yaw reference the NMFC previews from trajectory time ``t_ref`` (graph time ``now``): the planned one
        (held when the trajectory time does not advance), the followed subject's where a leg follows one."""
        if frozen:
            psi = float(self.yaw_reference(t_ref))
            base = lambda times: np.full(np.shape(times), psi)  # noqa: E731
        else:
            base = self.yaw_reference
        if now is None or not self.follow.legs["yaw"]:
            return base

        def followed(times):
            times = np.asarray(times, float)
            out = np.array(base(times), float)
            near = float(self.nmfc.x[0])
            for k, t in enumerate(times):
                a = self.follow.angle("yaw", t_ref if frozen else t, now + (t - t_ref), now)
                v = out[k] if a is None else a
                # steps between preview samples are far below half a turn: the nearest turn is the continuous one
                out[k] = near + (v - near + math.pi) % (2 * math.pi) - math.pi
                near = out[k]
            return out

        return followed

    def _followed(self, tt: float, now: float | None, frozen: bool, pitch: float, p_rate: float, zoom: float,
                  z_rate: float, dt: float):
        """Pitch and zoom on a plan that follows a subject: through the rate- and acceleration-limited followers,
        towards the subject where a leg follows it, towards the planned reference elsewhere."""
        h = self.config.control_period
        if self._pitch_follower is None:
            start = self._last_pitch if self._last_pitch is not None else pitch
            self._pitch_follower = SecondOrderFollower(start, self.track.rate_limit, self.config.follow_acceleration)
        if now is not None:
            a = self.follow.angle("pitch", tt, now, now)
            if a is not None:
                b = self.follow.angle("pitch", tt if frozen else tt + h, now + h, now)
                pitch, p_rate = a, (0.0 if b is None else (b - a) / h)
        pitch, p_rate = self._pitch_follower.step(pitch, p_rate, dt)
        if self.follow.legs["zoom"]:
            if self._zoom_follower is None:
                self._zoom_follower = SecondOrderFollower(zoom, 0.5, 1.0)
            z = self.follow.zoom(tt, now, now, self.zoom, self.zoom_range) if now is not None else None
            if z is not None:
                z2 = self.follow.zoom(tt if frozen else tt + h, now + h, now, self.zoom, self.zoom_range)
                zoom, z_rate = z, (0.0 if z2 is None else (z2 - z) / h)
            zoom, z_rate = self._zoom_follower.step(zoom, z_rate, dt)
        return pitch, p_rate, zoom, z_rate

    def step(self, trajectory_time: float, periods: int = 1, now: float | None = None) -> CameraCommand:
        """Advance ``periods`` control periods (the setpoints' stamps tell how many elapsed: a graph that skips a
        setpoint must not slow the virtual model down) to the trajectory time ``trajectory_time``. ``now``: the
        graph time of that setpoint (its stamp), where the subjects followed are predicted for."""
        tt = float(trajectory_time)
        if not math.isfinite(tt):
            raise ValueError(f"trajectory time must be finite, got {trajectory_time!r}")
        if int(periods) != periods or periods < 1:
            raise ValueError(f"periods must be a positive integer, got {periods!r}")
        periods = int(periods)
        frozen = self._last_t is None or tt <= self._last_t
        if self.preroll is not None and frozen:
            # the turn advances by what was computed, never by a jump: a controller that fell behind (setpoints
            # dropped on a loaded machine) turns later, the executor waiting for the camera (mission/preroll.py)
            periods = min(periods, 2)
            h, pitch, roll, p_rate, r_rate, solve_time = self._preroll_step(tt, periods)
            self._last_t = tt
            self._last_pitch = pitch
            zoom = float(self.zoom(tt))
            R = _rz(h.heading) @ _ry(pitch) @ _rx(roll)
            w = euler_rates_to_world(h.heading, pitch, roll, h.yaw_rate, p_rate, r_rate)
            R, w = self._limit_output(R, w, periods)
            return CameraCommand(h.heading, h.yaw_rate, h.yaw_acceleration, h.feedforward, h.heading, pitch, roll, R,
                                 w, zoom, 0.0, solve_time)
        if self.preroll is not None:
            # the trajectory started before the pre-roll ended: chase the moving start at the rate limit (the
            # output guard below), from where the pre-roll is
            self.conditions.append(f"pre-roll cut short at {self.preroll_s:.2f} s of {self.preroll.duration:.2f} s: "
                                   "the camera catches up with its reference at the rate limit")
            self.preroll = None
        solve_time = 0.0
        for i in range(1, periods + 1):
            now_i = None if now is None else now - (periods - i) * self.config.control_period
            if frozen:
                # the trajectory time does not advance (before the mission, holds, a paused executor): preview a
                # frozen reference, so the camera stays still instead of anticipating a motion that is not coming
                h = self.nmfc.step(self._yaw_function(tt, True, now_i), tt)
            else:
                ti = self._last_t + (tt - self._last_t) * i / periods
                h = self.nmfc.step(self._yaw_function(ti, False, now_i), ti)
            solve_time += h.solve_time
        self._last_t = tt
        pitch, roll = float(self.pitch(tt)), float(self.roll(tt))
        moving = not frozen and 0.0 <= tt < self.duration  # rates of a reference that advances
        p_rate = float(self.pitch.rate(tt)) if moving else 0.0
        r_rate = float(self.roll.rate(tt)) if moving else 0.0
        zoom = float(self.zoom(tt))
        z_rate = float(self.zoom.rate(tt)) if moving else 0.0
        if self.follow.active:
            pitch, p_rate, zoom, z_rate = self._followed(tt, now, frozen, pitch, p_rate, zoom, z_rate,
                                                         self.config.control_period * periods)
        self._last_pitch = pitch
        R = _rz(h.heading) @ _ry(pitch) @ _rx(roll)
        w = euler_rates_to_world(h.heading, pitch, roll, h.yaw_rate, p_rate, r_rate)
        R, w = self._limit_output(R, w, periods)
        return CameraCommand(h.heading, h.yaw_rate, h.yaw_acceleration, h.feedforward, h.heading, pitch, roll, R, w,
                             zoom, z_rate, solve_time)

    def run(self, times) -> dict:
        """Step through trajectory times (one per control period): arrays of the commands (tests, benchmarks)."""
        cmds = [self.step(t) for t in times]
        out = {k: np.array([getattr(c, k) for c in cmds]) for k in (
            "heading", "yaw_rate", "yaw_acceleration", "feedforward", "pitch", "roll", "zoom", "zoom_rate",
            "solve_time")}
        out["angular_velocity"] = np.array([c.angular_velocity for c in cmds])
        out["orientation"] = np.array([c.orientation for c in cmds])
        out["t"] = np.asarray(times, float)
        return out
