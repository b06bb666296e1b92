"""The preprocessed flight plan handed to the trajectory planners (thesis §3.2).

Everything here is ENU / SI (metres, seconds, m/s), as the plan file. Planners read only this, never the raw file.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Limits:
    """Style bounds the planner must respect: a_max, j_max, s_max (thesis ch. 4 defaults 1 / 0.3 / 0.5)."""

    max_acceleration: float = 1.0
    max_jerk: float = 0.3
    max_snap: float = 0.5


@dataclass(frozen=True)
class PreparedWaypoint:
    """Waypoint w_i after preprocessing: type stop | lock | sphere, radius r_wi (0 unless sphere)."""

    position: np.ndarray  # (3,) ENU metres
    type: str
    radius: float = 0.0
    source_index: int = 0  # index of this waypoint in the submitted plan


@dataclass(frozen=True)
class PreparedLeg:
    """Leg i from waypoint i-1 to waypoint i: clamped speed reference nu_i (3.5) and corridor radius r_corr,i.

    A hold leg (``hold > 0``) is a stationary piece at one position: speed and corridor_radius are 0 there,
    and ``hold`` is the duration it lasts (the longer of the plan's ``hold`` and what its camera ramps need).
    """

    speed: float  # nu_i, m/s (0 on a hold leg)
    corridor_radius: float  # m (0 on a hold leg)
    hold: float = 0.0  # s
    source_index: int = 0  # 1-based segment index in the submitted plan


@dataclass
class PreparedPlan:
    """N+1 waypoints and N legs; leg i joins waypoints[i-1] to waypoints[i] (leg index i-1 in ``legs``).

    After the split of §3.2 every interior waypoint that is a stop, or an end of a hold leg, has type ``stop``:
    ``subplans()`` returns the index ranges the planners solve separately and lay end to end.
    """

    waypoints: list[PreparedWaypoint]
    legs: list[PreparedLeg]
    limits: Limits = field(default_factory=Limits)
    warnings: list[str] = field(default_factory=list)

    def subplans(self) -> list[tuple[int, int]]:
        """(first, last) waypoint indices of each stop-to-stop sub-plan; a hold leg is a sub-plan of its own."""
        cuts = [i for i, w in enumerate(self.waypoints) if w.type == "stop"]
        return list(zip(cuts[:-1], cuts[1:]))

    @property
    def positions(self) -> np.ndarray:
        return np.array([w.position for w in self.waypoints], dtype=float)
