"""Pre-roll: bringing the camera from where it is to where the shot starts, before the trajectory starts.

The thesis' references start at the plan's initial camera state; a camera that looks elsewhere (a drone that hovered
at another heading, a ``start_camera`` that disagrees with the first leg, the end of an approach leg) would jump
there. The pre-roll turns it on the geodesic of SO(3) (the rotation a viewer sees, contract §1: the rate bound is on
the norm of the angular velocity) with a trapezoidal speed profile: acceleration ``alpha``, cruise ``omega``, then
braking. One owner of the pre-roll's timing: the camera controller plays it, the mission executor waits for it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cinecopter_ros.quaternion import geodesic_angle, matrix_from_rotation_vector, matrix_from_xyzw, xyzw_from_matrix

#: Default angular acceleration (rad/s^2) of the pre-roll: 18 deg/s is reached in 0.9 s.
DEFAULT_ACCELERATION = math.radians(20.0)
#: Time (s) the heading MPC and the autopilot get after the pre-roll to settle on the start reference.
SETTLE_TIME = 0.5
#: Below this angle (rad) the camera is where the shot starts: no pre-roll.
ALIGNED = math.radians(0.5)
#: The camera holds still this long (s) before it turns: the first references of a mission reach the gimbal
#: irregularly while the graph settles into its lockstep; a still reference is the same whenever it arrives.
HOLD_BEFORE = 0.5


def rotation_vector(R) -> np.ndarray:
    """Axis * angle (rad, angle in [0, pi]) of a rotation matrix, through its unit quaternion."""
    x, y, z, w = xyzw_from_matrix(np.asarray(R, float))
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-15:
        return np.zeros(3)
    return np.array([x, y, z]) * (2.0 * math.atan2(s, w) / s)


@dataclass
class Slew:
    """Geodesic turn R(s) = R_a exp(theta(s) n) from R_a to R_b (3x3, camera FLU -> map), trapezoidal theta(s)."""

    R_a: np.ndarray
    R_b: np.ndarray
    omega: float  # rad/s, cruise rate
    alpha: float = DEFAULT_ACCELERATION  # rad/s^2
    delay: float = HOLD_BEFORE  # s held still before the turn

    def __post_init__(self):
        if not (self.omega > 0 and self.alpha > 0 and math.isfinite(self.omega) and math.isfinite(self.alpha)):
            raise ValueError(f"pre-roll: rate and acceleration must be finite and > 0, got {self.omega}, {self.alpha}")
        self.R_a = np.asarray(self.R_a, float)
        self.R_b = np.asarray(self.R_b, float)
        d = rotation_vector(self.R_a.T @ self.R_b)
        self.angle = float(np.linalg.norm(d))
        self.axis = d / self.angle if self.angle > 1e-12 else np.array([0.0, 0.0, 1.0])
        w, a, th = self.omega, self.alpha, self.angle
        if th * a <= w * w:  # triangle: never reaches the cruise rate
            self.peak = math.sqrt(th * a)
            self.t_acc = self.peak / a
            self.turn = 2.0 * self.t_acc
        else:
            self.peak, self.t_acc = w, w / a
            self.turn = th / w + w / a
        self.duration = self.delay + self.turn

    def theta(self, s: float) -> tuple[float, float, float]:
        """(angle, rate, acceleration) turned at time s from the start (clamped to [0, duration])."""
        a, T, ta, wp = self.alpha, self.turn, self.t_acc, self.peak
        s = min(max(float(s) - self.delay, 0.0), T)
        if s < ta:
            return 0.5 * a * s * s, a * s, a
        if s <= T - ta:
            return 0.5 * a * ta * ta + wp * (s - ta), wp, 0.0
        r = T - s
        return self.angle - 0.5 * a * r * r, a * r, -a

    def at(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """(orientation 3x3, angular velocity in map rad/s) at time s from the start."""
        th, rate, _ = self.theta(s)
        if s >= self.duration:
            return self.R_b, np.zeros(3)
        R = self.R_a @ matrix_from_rotation_vector(self.axis * th)
        return R, self.R_a @ (self.axis * rate)  # the axis is fixed in the body and in the world on a geodesic


def preroll_time(R_now, R_start, omega: float, alpha: float = DEFAULT_ACCELERATION,
                 settle: float = SETTLE_TIME) -> float:
    """How long (s) the drone hovers at waypoint 0 before the trajectory starts: the slew, then ``settle``; 0 when
    the camera is already where the shot starts."""
    if geodesic_angle(R_now, R_start) < ALIGNED:
        return 0.0
    return Slew(R_now, R_start, omega, alpha).duration + settle


#: A start_camera this far (deg) from where the first leg's behaviours start makes validation warn.
DISAGREEMENT_DEG = 5.0


def start_camera_warnings(plan, rate_deg_s: float, acceleration: float = DEFAULT_ACCELERATION) -> list[str]:
    """Validation warnings when ``start_camera`` disagrees with the behaviours the first leg starts with (a POI
    elsewhere, a constant, a tangent along the first leg): the camera then turns during a pre-roll, the drone
    hovering at waypoint 0, before the trajectory starts. ``rate_deg_s``: the pre-roll's rate."""
    from cinecopter_ros.camera import references as ref
    from cinecopter_ros.camera.speed_cap import start_value  # no solver, no scipy: validation imports this

    wps = plan.waypoints
    if len(wps) < 2 or wps[1].segment is None or wps[1].segment.camera is None:
        return []
    sc = plan.effective_start_camera()
    a, b = np.asarray(wps[0].position, float), np.asarray(wps[1].position, float)
    start = {ax: sc.effective(ax) for ax in ("yaw", "pitch", "roll")}
    first = {}
    for ax in start:
        beh = wps[1].segment.camera.planned(ax)
        first[ax] = start[ax] if beh is None or type(beh).__name__ in ("Smooth", "Ramp") else \
            start_value(ax, beh, a, b, start[ax])
    off = [f"{ax} {start[ax]:g} -> {first[ax]:.1f}" for ax in start if abs(first[ax] - start[ax]) > DISAGREEMENT_DEG]
    if not off:
        return []
    R0 = matrix_from_xyzw(ref.camera_quaternions(start["yaw"], start["pitch"], start["roll"]))
    R1 = matrix_from_xyzw(ref.camera_quaternions(first["yaw"], first["pitch"], first["roll"]))
    angle = math.degrees(geodesic_angle(R0, R1))
    if angle < DISAGREEMENT_DEG:
        return []
    seconds = Slew(R0, R1, math.radians(rate_deg_s), acceleration).duration
    return [f"start_camera: disagrees with the behaviours leg 1 starts with ({', '.join(off)} deg): before the "
            f"trajectory starts the camera turns {angle:.1f} deg at {rate_deg_s:.3g} deg/s while the drone hovers "
            f"at waypoint 0 (a pre-roll of about {seconds:.1f} s)"]
