"""The orientation the gimbal holds, R_cam_ref (notes §4.7), from the camera controller's references (no rclpy).

The autopilot's side of the camera link, the counterpart of `failsafe.HeadingSelector` for the heading:
* a reference is carried forward at its own angular velocity from its stamp (one that arrives a period late in the
  lockstep pipeline, or several behind a graph that lags, then costs no hold-and-jump), until ``hold`` s after it
  came and for at most ``timeout`` s after its stamp;
* nothing newer for longer than that, the gimbal holds it still in the world;
* older than ``timeout`` (the autopilot's camera timeout, after which it flies the setpoint's heading), the held
  orientation turns with the drone's yaw, at most ``max_rate`` fast: held still in the world, it would meet the
  electronic gimbal's cone as the drone turns away and be dragged by it in jumps (400 deg/s in chaos flight 314);
* when references come back after such an interruption, or leap away from what the gimbal holds while they
  come (a stalled controller's newest output after its backlog), the gimbal does not jump to them: it turns from
  what it held to them at most ``max_rate`` fast (absolute, on the geodesic; or as fast as the reference turns
  itself, if faster), its speed ramped at ``max_acceleration``, and follows them exactly once it has caught up. The
  controller's output, meanwhile, went on in trajectory time (a stalled controller catches up on its setpoints'
  clock): a 1.5 s stall of the camera controller flew a 133 deg/s jump of the filmed camera before this rule.
The first reference of all is followed at once: the camera controller starts from the camera that films.

Whatever the state, what the gimbal holds never turns faster than ``camera_rate``, the profile's camera bound
(eta_dot_max, §5.4.3). The controller's output keeps to it, but carrying each reference forward at its own rate
from its stamp is exact only while that rate is constant: a reference that accelerates and comes 0-30 ms late, one
period later than the one before, steps by the change of its rate times the change of lateness (20.3-20.6 deg/s
filmed behind references at exactly 20 deg/s, a subject lost and found again in a loaded lockstep graph).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from cinecopter_ros.angles import wrap_angle
from cinecopter_ros.quaternion import geodesic_angle, matrix_from_rotation_vector
from cinecopter_ros.sim.gimbal import rot_z


class GimbalReference:
    """States (``state``): "start" (no reference yet), "following", "held", "turning with the heading",
    "rejoining"; ``rejoins`` counts the interruptions, and the leaps of a reference, rejoined at the bounded rate."""

    #: A followed reference (with its angular velocity) farther from what the gimbal holds than LEAP periods of
    #: motion, at the rejoin rate or the reference's own if faster, is a leap, rejoined like an interruption.
    LEAP = 1.5

    def __init__(self, hold: float = 0.1, timeout: float = 0.5, max_rate: float = math.radians(18.0),
                 max_acceleration: float = math.radians(60.0), camera_rate: float = math.inf):
        if (not (0 <= hold <= timeout) or not max_rate > 0 or not max_acceleration > 0
                or not camera_rate >= max_rate):
            raise ValueError(f"gimbal reference: need 0 <= hold <= timeout, positive rate and acceleration and a "
                             f"camera rate >= the rejoin rate, got hold {hold}, timeout {timeout}, rate {max_rate}, "
                             f"acceleration {max_acceleration}, camera rate {camera_rate}")
        self.hold, self.timeout = float(hold), float(timeout)
        self.camera_rate = float(camera_rate)
        self.limited = 0  # updates whose step was cut to the camera rate
        self.max_rate, self.max_acc = float(max_rate), float(max_acceleration)
        self._ref = None  # 3x3, the newest reference
        self._rate = None  # (angular velocity in the world rad/s, stamp s) of the newest reference, when given
        self._ref_time = 0.0  # sim time it came
        self._stale_heading = None  # the heading flown last update while stale (None: not stale)
        self._stale_turn = 0.0  # rad the heading turned since the reference went stale
        self._turned = 0.0  # rad the held orientation turned with it, at most max_rate fast
        self.output = None  # 3x3, what the gimbal held last update
        self.output_rate = 0.0  # rad/s, its geodesic rate over the last update
        self.rejoining = False
        self._speed = 0.0  # rad/s of the rejoining turn
        self.rejoins = 0
        self.state = "start"

    def submit(self, R, now: float, stamp: float | None = None, angular_velocity=None) -> None:
        """A new reference (3x3 in the world), received at sim time ``now``, stamped ``stamp``."""
        if self._ref is not None and self.output is not None and now - self._ref_time > self.hold:
            self._start_rejoin()
        self._ref, self._ref_time, self._stale_heading = np.asarray(R, float), float(now), None
        w = None if angular_velocity is None else np.asarray(angular_velocity, dtype=float)
        self._rate = (w, float(stamp)) if w is not None and stamp is not None and np.all(np.isfinite(w)) else None

    def update(self, now: float, dt: float, heading: float, default) -> np.ndarray:
        """What the gimbal holds at ``now``; ``heading``: the heading the drone flies (rad), ``default``: the
        orientation before the first reference (3x3)."""
        if self._ref is None:
            self.output, self.state = np.asarray(default, float), "start"
            return self.output
        ref = self._ref
        if self._rate is not None:
            w, stamp = self._rate
            # carried to now while references keep coming: capping it at `hold` after the stamp instead made a
            # reference that came 0.3 s late lag, and the next timely one jump (31-34 deg/s in a chaos flight)
            ahead = min(now, self._ref_time + self.hold) - stamp
            ref = matrix_from_rotation_vector(w * min(max(ahead, 0.0), self.timeout)) @ ref
        age = now - self._ref_time
        before, self.state = self.state, ("following" if age <= self.hold else "held")
        if age > self.timeout:
            if self._stale_heading is None:
                self._stale_heading, self._stale_turn, self._turned = heading, 0.0, 0.0
            self._stale_turn += wrap_angle(heading - self._stale_heading)
            self._stale_heading = heading
            # at most max_rate fast: the heading may turn in steps (chaos flight 512: 21.7 deg/s of a 11 deg/s
            # turn) or faster for a while (the drone catching up with the heading it is handed over to)
            reach = self.max_rate * dt
            self._turned += max(-reach, min(reach, self._stale_turn - self._turned))
            ref = rot_z(self._turned) @ ref
            self.state = "turning with the heading"
        if (not self.rejoining and self.state == "following" and before != "start" and dt > 0
                and self._rate is not None
                and geodesic_angle(self.output, ref) > self.LEAP * max(self.max_rate, self._own_rate()) * dt):
            # a reference that does not continue what the gimbal holds, however soon it came (chaos flight 579: a
            # stalled controller's backlog, then its newest reference 0.14 s of motion ahead): rejoined, not jumped
            # to. Only a reference that carries its angular velocity can tell a leap from a fast pan.
            self._start_rejoin()
        if self.rejoining:
            ref = self._rejoin_step(ref, dt)
        if self.output is not None and dt > 0:
            step = geodesic_angle(self.output, ref)
            reach = self.camera_rate * dt * (1.0 - 1e-9)
            if step > reach:
                d = Rotation.from_matrix(self.output.T @ ref).as_rotvec()
                ref, step = self.output @ Rotation.from_rotvec(d * (reach / step)).as_matrix(), reach
                self.limited += 1
            self.output_rate = step / dt
        self.output = ref
        return ref

    def _start_rejoin(self) -> None:
        """Turn to the references at the bounded rate from what the gimbal holds (one rejoin counted, however often
        it is restarted before it has caught up)."""
        if not self.rejoining:
            self.rejoins += 1
        # the turn starts at the speed the held orientation had (turning with the heading, maybe): no jolt
        self.rejoining, self._speed = True, min(self.output_rate, self.max_rate)

    def _own_rate(self) -> float:
        """rad/s the newest reference turns at (the angular velocity it carries), 0 without one."""
        return float(np.linalg.norm(self._rate[0])) if self._rate is not None else 0.0

    def _rejoin_step(self, ref, dt: float):
        gap = geodesic_angle(self.output, ref)
        # No braking before the gap: the reference moves on, and a speed that stops on the gap would trail it for
        # ever; the last step is the gap itself. As fast as the reference itself if that is faster (as the
        # heading's slew): the camera then trails a fast pan instead of stopping it, and closes in once it slows.
        # The reference's own rate is the one it carries (the controller's output, within the camera's bound).
        self._speed = min(max(self.max_rate, self._own_rate()), self._speed + self.max_acc * dt)
        step = self._speed * dt
        if gap <= step:
            self.rejoining = False
            return ref
        self.state = "rejoining"
        d = Rotation.from_matrix(self.output.T @ ref).as_rotvec()
        return self.output @ Rotation.from_rotvec(d * (step / gap)).as_matrix()
