"""The two motions the executor adds around a planned trajectory, both feasible by construction (thesis Prop. 3).

- approach: rest-to-rest leg from where the drone hovers to waypoint 0 (Bang-Off-Bang snap, time-scaled so that
  speed, acceleration, jerk and snap bounds hold);
- brake: from the reference state being flown (position and its first L derivatives) to rest, on a clamped
  B-spline whose first L+1 control points carry that state, time-stretched until the bounds hold.
"""
from __future__ import annotations

import numpy as np

from cinecopter_ros.flightplan.prepared import Limits
from cinecopter_ros.planning.bspline import knots_from_steps
from cinecopter_ros.planning.initialization import brake_to_rest_piece, rest_to_rest_piece
from cinecopter_ros.planning.trajectory import BSplinePiece, Trajectory

DEGREE, CONTROL_POINTS, CONTINUITY = 4, 11, 3


def approach_trajectory(start, goal, limits: Limits, speed: float) -> Trajectory:
    """Rest-to-rest from ``start`` to ``goal`` (ENU) respecting ``speed`` and ``limits``; segment index 0."""
    P, dtau = rest_to_rest_piece(np.asarray(start, float), np.asarray(goal, float), speed, limits,
                                 DEGREE, CONTROL_POINTS - 1, CONTINUITY)
    piece = BSplinePiece(knots_from_steps(dtau, DEGREE), np.asarray(P).T, DEGREE, 0, kind="approach")
    return Trajectory([piece], backend="approach", speed_limits=[speed],
                      max_acceleration=limits.max_acceleration, max_jerk=limits.max_jerk, max_snap=limits.max_snap)


def brake_trajectory(state: np.ndarray, limits: Limits, speed: float) -> Trajectory:
    """To rest from ``state`` = rows position, velocity, acceleration, jerk (4, 3) (ENU, SI)."""
    gamma = np.asarray(state, dtype=float)[: CONTINUITY + 1].T  # (3, L+1), the thesis' Γ
    top_speed = max(speed, float(np.linalg.norm(gamma[:, 1])) * 1.001, 1e-3)
    P, dtau = brake_to_rest_piece(gamma, limits, top_speed, DEGREE, CONTROL_POINTS - 1, CONTINUITY)
    piece = BSplinePiece(knots_from_steps(dtau, DEGREE), np.asarray(P).T, DEGREE, 0, kind="brake")
    return Trajectory([piece], backend="brake", speed_limits=[top_speed],
                      max_acceleration=limits.max_acceleration, max_jerk=limits.max_jerk, max_snap=limits.max_snap)
