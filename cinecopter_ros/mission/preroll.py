"""The mission's pre-roll: the drone hovers at waypoint 0 until the camera has turned to where the shot starts.

The camera controller turns the camera there while the trajectory time stands at 0 (camera/preroll.py owns the
turn and its duration); the executor only has to hold the start that long, counted from the goal (an approach leg
counts: the camera turns while the drone flies to waypoint 0).
"""
from __future__ import annotations

import numpy as np

from cinecopter_ros.camera.preroll import DEFAULT_ACCELERATION, preroll_time
from cinecopter_ros.quaternion import geodesic_angle, matrix_from_xyzw


#: The camera is on the shot's start when the angle between them is below this (rad).
ON_START = np.radians(1.0)


class PreRoll:
    """``seconds`` of pre-roll from ``begin`` (graph time); 0 = none.

    It is over when its time has passed AND the camera is on the shot's start (``aligned``, which the executor
    node keeps up to date from /camera/pose with :func:`on_start`) AND the camera controller answers this mission
    (``camera_ready``: its first /camera/reference arrived) AND its reference has stopped turning on the start
    (``reference_still``): a camera controller that joins late (a loaded machine) still turns the camera before
    the trajectory starts, and does not find it already moving. Its turn starts with its first reference, so the
    time counts from there (:meth:`answered`): a turn that began late is not cut short within a degree of its end,
    which would leave the camera to chase the moving start at the rate limit. After ``timeout`` more seconds it is
    over anyway (a camera controller that never answers must not keep the drone hovering for ever)."""

    def __init__(self, begin: float, seconds: float = 0.0, timeout: float = 10.0):
        if not (seconds >= 0.0 and np.isfinite(seconds)):
            raise ValueError(f"pre-roll: seconds must be finite and >= 0, got {seconds!r}")
        self.begin, self.seconds, self.timeout = float(begin), float(seconds), float(timeout)
        self.aligned = self.seconds == 0.0
        self.reference_still = self.seconds == 0.0
        self.camera_ready = True  # False: wait for the camera controller's first reference of this mission
        self.turn_begin = self.begin  # where the camera controller's turn starts (its first reference)

    def answered(self, stamp: float) -> None:
        """The camera controller's first reference of the mission, stamped ``stamp`` (graph time)."""
        if not self.camera_ready:
            self.camera_ready = True
            self.turn_begin = max(self.begin, float(stamp))

    @property
    def end(self) -> float:
        return self.turn_begin + self.seconds

    def done(self, now: float) -> bool:
        if now >= self.begin + self.seconds + self.timeout:
            return True
        return now >= self.end - 1e-9 and self.aligned and self.camera_ready and self.reference_still


#: A camera reference turning slower than this (rad/s) has stopped: the camera controller's turn is over.
STILL_RATE = np.radians(1.0)


def reference_still(reference_xyzw, angular_velocity, start_orientation) -> bool:
    """True when a camera reference (quaternion x, y, z, w; angular velocity rad/s, map) holds still on the shot's
    start orientation (3x3): the camera controller's pre-roll is over."""
    w = np.asarray(angular_velocity, float)
    return bool(w.shape == (3,) and np.all(np.isfinite(w)) and np.linalg.norm(w) < STILL_RATE
                and on_start(reference_xyzw, start_orientation))


def on_start(camera_xyzw, start_orientation) -> bool:
    """True when the actual camera (quaternion x, y, z, w) is on the shot's start orientation (3x3)."""
    q = np.asarray(camera_xyzw, float)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 0.5 or start_orientation is None:
        return False
    return geodesic_angle(matrix_from_xyzw(q / np.linalg.norm(q)), np.asarray(start_orientation, float)) < ON_START


def preroll_seconds(camera_xyzw, start_orientation, rate: float, acceleration: float = DEFAULT_ACCELERATION) -> float:
    """Pre-roll (s) from the actual camera (quaternion x, y, z, w of /camera/pose) to the shot's start orientation
    (3x3, camera FLU -> map) at the camera controller's rate (rad/s) and acceleration; 0 without a camera pose."""
    if camera_xyzw is None or start_orientation is None:
        return 0.0
    q = np.asarray(camera_xyzw, float)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or np.linalg.norm(q) < 0.5:
        return 0.0
    return preroll_time(matrix_from_xyzw(q / np.linalg.norm(q)), np.asarray(start_orientation, float), rate,
                        acceleration)
