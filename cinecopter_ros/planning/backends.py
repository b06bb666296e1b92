"""One entry point over the planner backends, for the planner node and `cinecopter plan trajectory`.

``bspline``: minimum-time clamped B-splines (thesis ch. 4, guarantee exact). ``bilevel``: minimum-time /
minimum-jerk polynomials (thesis ch. 3, guarantee checkpoints), registered when its module is present.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field

from cinecopter_ros.flightplan.prepared import PreparedPlan
from cinecopter_ros.planning.trajectory import Trajectory


@dataclass(frozen=True)
class PlannerSettings:
    """What a user sets whatever the backend (node parameters, command-line flags)."""

    horizon: int = 0  # waypoint horizon N_w (§3.7.3); 0 = each stop-to-stop sub-plan whole
    control_points: int = 11  # per piece (B-spline)
    timeout_s: float = 10.0  # per solve
    wind: tuple = (0.0, 0.0, 0.0)  # expected mean wind, m/s ENU (bi-level drag model (3.50)-(3.52))
    dense_safe: bool = False  # bi-level: tighten gridded bounds until the dense check passes
    drone: str = ""  # profile of the drone that flies the plan (bi-level drag model); "" = the default drone


@dataclass
class PlannerOutcome:
    trajectory: Trajectory | None
    message: str
    solve_time_s: float = 0.0
    iterations: int = 0
    margins: dict = field(default_factory=dict)
    dense_excess: dict = field(default_factory=lambda: {"speed": 0.0, "acceleration": 0.0, "jerk": 0.0})
    lower_bound_s: float = 0.0


def _bspline(prepared: PreparedPlan, settings: PlannerSettings) -> PlannerOutcome:
    from cinecopter_ros.planning.options import BSplineOptions
    from cinecopter_ros.planning.planner import plan_bspline

    options = BSplineOptions(horizon=settings.horizon, control_points=settings.control_points,
                             timeout_s=settings.timeout_s)
    result = plan_bspline(prepared, options)
    margins = dict(result.verification.margins) if result.verification is not None else {}
    return PlannerOutcome(result.trajectory if result.success else None, result.message, result.solve_time_s,
                          result.iterations, margins, lower_bound_s=result.lower_bound_s)


BACKENDS = {"bspline": _bspline}
try:  # the bi-level backend (thesis ch. 3) registers itself where it exists
    BACKENDS["bilevel"] = importlib.import_module("cinecopter_ros.planning.bilevel.backend").plan
except ModuleNotFoundError as exc:
    if not (exc.name or "").startswith("cinecopter_ros.planning.bilevel"):
        raise


def plan_with(backend: str, prepared: PreparedPlan, settings: PlannerSettings | None = None) -> PlannerOutcome:
    if backend not in BACKENDS:
        return PlannerOutcome(None, f"backend {backend!r} is not available (have: {', '.join(sorted(BACKENDS))})")
    return BACKENDS[backend](prepared, settings or PlannerSettings())
