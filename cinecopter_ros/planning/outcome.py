"""What every planner backend takes and returns (shared by ``backends``, the backends and the streaming planner)."""
from __future__ import annotations

from dataclasses import dataclass, field

from .trajectory import Trajectory

DENSE_KINDS = ("speed", "acceleration", "jerk", "corridor")
# Receding waypoint horizon by default: the whole-plan solve of long plans runs out of time (a 20-waypoint random
# walk: IPOPT's time limit, then the rest-to-rest fallback, 3× longer), while N_w = 3 stays within 0.5 % of the
# whole plan on the examples and streams (`scripts/bench horizon` prints the figures).
DEFAULT_HORIZON = 3


@dataclass(frozen=True)
class PlannerSettings:
    """What a user sets whatever the backend (node parameters, command-line flags)."""

    horizon: int = DEFAULT_HORIZON  # waypoint horizon N_w (§3.7.3); 0 = each stop-to-stop sub-plan whole
    control_points: int = 11  # per piece (B-spline)
    timeout_s: float = 10.0  # per solve
    first_timeout_s: float | None = None  # per solve of the first window (a splice's: the wall time left before the
    # drone reaches it, past which its plan is of no use); None: timeout_s
    wind: tuple = (0.0, 0.0, 0.0)  # expected mean wind, m/s ENU (bi-level drag model (3.50)-(3.52))
    dense_safe: bool = False  # bi-level: tighten gridded bounds until the dense check passes
    drone: str = ""  # profile of the drone that flies the plan (bi-level drag model); "" = the default drone


def no_dense_excess() -> dict:
    """Relative excess of speed, acceleration and jerk between checkpoints, and the corridor's in metres: none."""
    return {k: 0.0 for k in DENSE_KINDS}


@dataclass
class PlannerOutcome:
    trajectory: Trajectory | None
    message: str
    solve_time_s: float = 0.0
    iterations: int = 0
    margins: dict = field(default_factory=dict)
    dense_excess: dict = field(default_factory=no_dense_excess)
    lower_bound_s: float = 0.0
