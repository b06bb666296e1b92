"""Trajectory planning backends (no rclpy). B-spline backend: thesis ch. 4 (``plan_bspline``)."""
from .options import BSplineOptions
from .planner import PlanResult, duration_lower_bound, plan_bspline
from .trajectory import BSplinePiece, PolynomialPiece, Trajectory
from .verifier import VerificationReport, verify_trajectory

__all__ = ["BSplineOptions", "PlanResult", "duration_lower_bound", "plan_bspline", "BSplinePiece",
           "PolynomialPiece", "Trajectory", "VerificationReport", "verify_trajectory"]
