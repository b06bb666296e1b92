"""Drone full attitude reference from a thrust direction and a heading: the angle fusion of thesis §5.4.

One function for the whole project (flight controller, attitude-fusion node, camera controller). Works in ROS
frames: world ENU, body FLU. The thesis writes it in NED/FRD with z_ref = -f_ref/|f_ref| (5.32); in FLU the body z
axis *is* the (up-pointing) thrust direction, so the same geometry reads with z_b = t. The heading psi is the ENU
yaw (counter-clockwise from East), x_horiz = (cos psi, sin psi, 0) (5.31).

Methods (notes §4, with the corrected formulas):
- ``projected_yaw`` (method 1, Bebop 2, ref. [66], (5.33)-(5.34)): x_b is the projection of x_horiz on the plane
  normal to z_b. Minimizes the angle between x_b and x_horiz; the ZYX heading of the result differs from psi.
- ``fixed_yaw`` (method 2, ANAFI, (5.38)-(5.45)): x_b stays in the vertical plane (G, x_horiz, z_W), so the ZYX
  heading equals psi exactly. Uses the beta-free pitch gamma = atan2(z_ref.x_horiz, z_ref.z_W) of the notes (NED),
  which in ENU/FLU is gamma = atan2(-t.x_horiz, t.z_W) (nose-up angle); requires a ground angle below 90 deg.
"""
from __future__ import annotations

import math

import numpy as np

PROJECTED_YAW = "projected_yaw"
FIXED_YAW = "fixed_yaw"
METHODS = (PROJECTED_YAW, FIXED_YAW)
_ALIASES = {"method1": PROJECTED_YAW, "1": PROJECTED_YAW, "method2": FIXED_YAW, "2": FIXED_YAW}


class FusionError(ValueError):
    """The inputs admit no attitude (zero thrust, non-finite values, singular geometry, unknown method)."""


def normalize_method(method) -> str:
    m = str(method).lower()
    m = _ALIASES.get(m, m)
    if m not in METHODS:
        raise FusionError(f"fusion method: must be one of {METHODS} (or method1/method2), got {method!r}")
    return m


def fuse_attitude(thrust_direction, heading: float, method: str = PROJECTED_YAW) -> np.ndarray:
    """Attitude reference R_ref (5.45) from a thrust direction and a heading.

    Args:
        thrust_direction: (3,) thrust vector or direction in ENU (up-pointing at hover; any positive length).
        heading: psi, ENU yaw in rad (counter-clockwise from East).
        method: ``"projected_yaw"`` (method 1) or ``"fixed_yaw"`` (method 2); aliases ``"method1"``/``"method2"``.

    Returns:
        (3, 3) rotation matrix whose columns are the body FLU axes expressed in ENU (maps FLU -> ENU).

    Raises:
        FusionError: zero/non-finite thrust, heading parallel to the thrust (method 1), ground angle >= 90 deg
        (method 2), or an unknown method.
    """
    m = method if method in METHODS else normalize_method(method)
    t0, t1, t2 = (float(v) for v in thrust_direction)
    n = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if not (n > 1e-9) or not math.isfinite(n) or not math.isfinite(heading):
        raise FusionError(f"fuse_attitude: thrust direction {thrust_direction!r} / heading {heading!r} unusable")
    z0, z1, z2 = t0 / n, t1 / n, t2 / n
    ch, sh = math.cos(heading), math.sin(heading)  # x_horiz (5.31)
    if m == PROJECTED_YAW:
        # y = z x x_horiz / |.| (5.33), x = y x z (5.34)
        y0, y1, y2 = -z2 * sh, z2 * ch, z0 * sh - z1 * ch
        ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
        if ny < 1e-9:
            raise FusionError("fuse_attitude (projected_yaw): heading parallel to the thrust direction (90 deg tilt)")
        y0, y1, y2 = y0 / ny, y1 / ny, y2 / ny
    else:
        if z2 <= 1e-9:
            raise FusionError("fuse_attitude (fixed_yaw): ground angle >= 90 deg (thesis assumes alpha < pi/2)")
        gamma = math.atan2(-(z0 * ch + z1 * sh), z2)  # nose-up pitch, (5.43) in ENU
        cg, sg = math.cos(gamma), math.sin(gamma)
        x0, x1, x2 = cg * ch, cg * sh, sg  # x = R_psi R_gamma x_W (5.40)
        # y = z x x (5.44)
        y0, y1, y2 = z1 * x2 - z2 * x1, z2 * x0 - z0 * x2, z0 * x1 - z1 * x0
    x0, x1, x2 = y1 * z2 - y2 * z1, y2 * z0 - y0 * z2, y0 * z1 - y1 * z0  # x = y x z (exact orthonormal frame)
    return np.array([[x0, y0, z0], [x1, y1, z1], [x2, y2, z2]])


def fused_quaternion(thrust_direction, heading: float, method: str = PROJECTED_YAW) -> np.ndarray:
    """Same as :func:`fuse_attitude`, as a unit quaternion (x, y, z, w) (ROS order), w >= 0."""
    from cinecopter_ros.quaternion import xyzw_from_matrix

    return xyzw_from_matrix(fuse_attitude(thrust_direction, heading, method))


def zyx_angles(R) -> tuple[float, float, float]:
    """(yaw, pitch, roll) of a rotation matrix, intrinsic Z-Y'-X'' (R = R_z(yaw) R_y(pitch) R_x(roll)), rad."""
    R = np.asarray(R, dtype=float)
    yaw = math.atan2(R[1, 0], R[0, 0])
    pitch = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    return yaw, pitch, roll


def ground_angle(R) -> float:
    """Ground angle alpha (rad): angle between the body vertical and the world vertical (thesis (2.15))."""
    return math.acos(max(-1.0, min(1.0, float(np.asarray(R)[2, 2]))))


def camera_relative_angles(drone_attitude, camera_orientation) -> tuple[float, float, float]:
    """Gimbal angles (yaw, pitch, roll) of the camera relative to the drone body (notes §4.7, [inferred]).

    R_D->C = R_D^T R_W->C, decomposed intrinsic Z-Y'-X'' in FLU (+ pitch looks down, + roll = right side down):
    the joints `gimbal_yaw`, `gimbal_pitch`, `gimbal_roll` of `/gimbal/command` and `/gimbal/joint_states`.
    Both arguments are 3x3 matrices mapping their body frame (FLU) to ENU.
    """
    return zyx_angles(np.asarray(drone_attitude, dtype=float).T @ np.asarray(camera_orientation, dtype=float))
