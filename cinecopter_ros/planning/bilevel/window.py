"""The planning window of one bi-level solve: pieces 1..N between waypoints w_0..w_N (thesis §3.4, §3.7.3)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FIXED_POSITION = ("stop", "lock", "constrained")  # types whose position the QP imposes


@dataclass(frozen=True)
class Window:
    """Waypoints (N+1, 3) ENU; ``types`` of the N+1 waypoints: stop | lock | sphere, and ``constrained`` for a first
    waypoint whose position and first L derivatives are imposed (the receding re-solve of §3.7.3, state κ);
    ``start_position`` and ``start_derivatives`` (L, 3) are that state (position; velocity, acceleration, ...),
    while ``waypoints[0]`` stays the plan's waypoint that defines the first corridor. The last waypoint is stop.
    ``legs`` are the 1-based leg indices of the plan flown by the pieces (for the published trajectory)."""

    waypoints: np.ndarray
    types: tuple
    radii: np.ndarray  # (N+1,) sphere radii (0 elsewhere)
    corridor_radii: np.ndarray  # (N,)
    speeds: np.ndarray  # (N,) ν_i
    legs: tuple
    start_derivatives: np.ndarray | None = None
    start_position: np.ndarray | None = None  # κ for a constrained first waypoint (default: waypoints[0])

    @property
    def pieces(self) -> int:
        return len(self.waypoints) - 1

    def lengths(self) -> np.ndarray:
        return np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1)

    def directions(self) -> np.ndarray:
        d = np.diff(self.waypoints, axis=0)
        return d / np.maximum(np.linalg.norm(d, axis=1), 1e-12)[:, None]

    def check(self) -> list[str]:
        W = np.asarray(self.waypoints, dtype=float)
        N = len(W) - 1
        problems = []
        if N < 1 or W.shape != (N + 1, 3) or not np.all(np.isfinite(W)):
            return [f"window needs N+1 >= 2 finite 3-D waypoints (got shape {W.shape})"]
        if len(self.types) != N + 1:
            problems.append(f"{len(self.types)} waypoint types for {N + 1} waypoints")
        if self.types[0] not in ("stop", "constrained") or self.types[-1] != "stop":
            problems.append("the first waypoint must be stop or constrained and the last stop")
        bad = [t for t in self.types if t not in ("stop", "lock", "sphere", "constrained")]
        if bad:
            problems.append(f"unknown waypoint types {bad}")
        if self.types[0] == "constrained":
            sd = self.start_derivatives
            if sd is None or np.ndim(sd) != 2 or np.shape(sd)[1] != 3 or not np.all(np.isfinite(sd)):
                problems.append("a constrained first waypoint needs start_derivatives (L, 3)")
        if np.any(self.lengths() < 1e-6):
            problems.append("a piece has zero length")
        for name in ("speeds", "corridor_radii"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (N,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
                problems.append(f"{name} must be N = {N} positive numbers")
        return problems
