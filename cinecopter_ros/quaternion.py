"""Unit quaternions for the per-step loops and the offline validation path (thesis (2.24)).

Hand-written because a scipy ``Rotation`` costs tens of microseconds per construction, several times per 10 ms step
in several nodes, and importing scipy.spatial costs a command line like `plan validate` most of its run time
(docs/benchmarks.md). Each conversion is written once here; the simulator's w-first helpers (sim/quadrotor.py) use
these too. Other rotation work (rotation vectors, slerp) uses scipy. Quaternions are ROS order (x, y, z, w) unless
the name says w-first; angles in radians.
"""
from __future__ import annotations

import math

import numpy as np


def matrix_from_wxyz(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation matrix (2.24) of a unit quaternion; maps body components to world components."""
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (w * y + x * z)],
        [2 * (w * z + x * y), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (w * x + y * z), 1 - 2 * (x * x + y * y)],
    ])


def matrix_from_xyzw(q) -> np.ndarray:
    """Rotation matrix of a quaternion in ROS order, normalised first (a message need not be exactly unit)."""
    x, y, z, w = (float(v) for v in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not n > 0.0 or not math.isfinite(n):
        raise ValueError(f"quaternion {list(q)} has no direction")
    return matrix_from_wxyz(w / n, x / n, y / n, z / n)


def xyzw_from_matrix(R) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (Shepperd: the largest of the four as pivot)."""
    m00, m01, m02 = float(R[0][0]), float(R[0][1]), float(R[0][2])
    m10, m11, m12 = float(R[1][0]), float(R[1][1]), float(R[1][2])
    m20, m21, m22 = float(R[2][0]), float(R[2][1]), float(R[2][2])
    tr = m00 + m11 + m22
    if tr >= max(m00, m11, m22):
        s = 2.0 * math.sqrt(max(1.0 + tr, 0.0))
        q = (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s
    elif m00 >= m11 and m00 >= m22:
        s = 2.0 * math.sqrt(max(1.0 + m00 - m11 - m22, 0.0))
        q = 0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s
    elif m11 >= m22:
        s = 2.0 * math.sqrt(max(1.0 + m11 - m00 - m22, 0.0))
        q = (m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s
    else:
        s = 2.0 * math.sqrt(max(1.0 + m22 - m00 - m11, 0.0))
        q = (m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s
    out = np.array(q)
    out /= np.linalg.norm(out)
    return -out if out[3] < 0 else out


def matrix_from_rotation_vector(v) -> np.ndarray:
    """Rotation matrix of a rotation vector (axis * angle, rad), through its unit quaternion."""
    x, y, z = (float(a) for a in v)
    theta = math.sqrt(x * x + y * y + z * z)
    if theta < 1e-12:
        return np.eye(3)
    k = math.sin(0.5 * theta) / theta
    return matrix_from_wxyz(math.cos(0.5 * theta), k * x, k * y, k * z)


def xyzw_from_yaw(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion of a rotation by ``yaw`` about z (ENU heading, REP 103)."""
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def yaw_from_xyzw(x: float, y: float, z: float, w: float) -> float:
    """Heading of a quaternion: the yaw of its intrinsic Z-Y'-X'' angles, in [-pi, pi]."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def xyzw_from_euler_zyx(yaw, pitch, roll) -> np.ndarray:
    """Quaternions (..., 4) of intrinsic Z-Y'-X'' angles (arrays broadcast), as scipy's from_euler("ZYX")."""
    cy, sy = np.cos(0.5 * np.asarray(yaw, dtype=float)), np.sin(0.5 * np.asarray(yaw, dtype=float))
    cp, sp = np.cos(0.5 * np.asarray(pitch, dtype=float)), np.sin(0.5 * np.asarray(pitch, dtype=float))
    cr, sr = np.cos(0.5 * np.asarray(roll, dtype=float)), np.sin(0.5 * np.asarray(roll, dtype=float))
    return np.stack(np.broadcast_arrays(sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                                        cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy), axis=-1)


def geodesic_angle(R_a, R_b) -> float:
    """Angle (rad) of the rotation from R_a to R_b (3x3, same frame)."""
    M = np.asarray(R_a).T @ np.asarray(R_b)
    return math.acos(max(-1.0, min(1.0, 0.5 * (np.trace(M) - 1.0))))


def angles_between(q0, q1) -> np.ndarray:
    """Rotation angle (rad, in [0, pi]) of q0^-1 q1 for unit quaternions (..., 4): 2 atan2(|v|, |w|), accurate for
    small angles (unlike arccos)."""
    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    v0, v1 = q0[..., :3], q1[..., :3]
    w = np.sum(q0 * q1, axis=-1)
    v = q0[..., 3:] * v1 - q1[..., 3:] * v0 - np.cross(v0, v1)
    return 2.0 * np.arctan2(np.linalg.norm(v, axis=-1), np.abs(w))
