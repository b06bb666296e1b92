"""Options of the bi-level minimum-time / minimum-jerk backend (thesis ch. 3, §3.5.3 parameters).

Every default is the thesis' value where it gives one (n = 7, L = 2, 10 checkpoints, weights 10/10/1/5/10) and
otherwise says where it comes from.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

INITIALIZATIONS = ("arbitrary", "constant_speed", "bob")  # Table 3.1 (3.53), (3.54), (3.55)
VARIANTS = ("min_jerk", "contouring")  # §3.6 (retained) and §3.5 "smooth speed and contouring"
BOX_READINGS = ("inscribed", "literal")  # sphere / corridor box: half-side r/√3 or r/(2√3) (digest §10.7)
DRAG_MODES = ("auto", "on", "off")


def bebop2_drag() -> tuple[float, float, float]:
    """Mass-normalised linear drag λ (s⁻¹, ENU axes) of (3.50) of the Bebop 2 (the default drone)."""
    return profile_drag("bebop2")


def profile_drag(drone: str) -> tuple[float, float, float]:
    """Mass-normalised linear drag λ (s⁻¹, ENU axes) of (3.50) from a drone's physics file.

    ``config/drones/<drone>.physics.yaml`` gives body-axis coefficients c_u, c_v, c_w in N/(m/s) and the mass; with
    c_u = c_v the body yaw does not matter and, near hover, body z is world z, so λ = (c_u, c_v, c_w) / m in ENU.
    The thesis gives no value (digest §10.3). Falls back to (0.2, 0.2, 0.3) if the profile cannot be read.
    """
    try:
        from cinecopter_ros.profiles import load_profile

        phys = load_profile(drone).physical
        c = np.asarray(phys["drag"]["translational"], dtype=float)
        m = float(phys["mass"])
        if c.shape == (3,) and m > 0 and np.all(np.isfinite(c)):
            return tuple(float(v) for v in c / m)
    except Exception:  # noqa: BLE001 - a missing profile must not break planning
        pass
    return (0.2, 0.2, 0.3)


@dataclass(frozen=True)
class ContouringWeights:
    """μ_c, μ_v, μ_a, μ_j, μ_s of (3.39), thesis §3.5.3: 10, 10, 1, 5, 10."""

    contour: float = 10.0
    velocity: float = 10.0
    acceleration: float = 1.0
    jerk: float = 5.0
    snap: float = 10.0


@dataclass(frozen=True)
class BilevelOptions:
    degree: int = 7  # n (§3.5.3: n = 2(L+1)+1)
    continuity: int = 2  # L: C² (§3.5.3)
    checkpoints: int = 10  # n_grid = n_cstrt per piece, t_ij = t_{i-1} + j/(n-1) Δt_i (3.43)
    initialization: str = "constant_speed"  # Table 3.1: fewest iterations in the thesis
    arbitrary_duration: float = 5.0  # the constant of (3.53) (s); the thesis gives none
    variant: str = "min_jerk"  # or "contouring": lower level (3.39) (ν_i for the thesis' v_i), upper level (3.42)
    weights: ContouringWeights = field(default_factory=ContouringWeights)
    contouring_speed_constraint: bool = True  # variant A: add (3.48) so the published speed limits hold; False =
    # the literal (3.44), whose trajectories may exceed ν_i (then the published speed_limits do not hold)
    box_reading: str = "inscribed"
    eps_corr: float = 0.0  # ε_corr of the longitudinal corridor constraints (m)
    eps_dt: float = 0.05  # ε of Δt ≥ ε (s); the thesis gives none
    bound_snap: bool = True  # the plan's max_snap style bound at the checkpoints too (ch. 3 bounds only a, j)
    drag: tuple | None = None  # λ per ENU axis (s⁻¹); None = the Bebop 2 profile's
    drag_mode: str = "auto"  # auto: drag term (3.51)/(3.52) only when a wind is given (contract, interfaces §3)
    wind: tuple = (0.0, 0.0, 0.0)  # v_wind of (3.52), m/s ENU
    horizon: int = 0  # N_w of §3.7.3; 0 = each stop-to-stop sub-plan whole
    max_iterations: int = 100  # SQP iterations per solve
    timeout_s: float = 10.0  # wall-clock limit per SQP solve
    tol_feasibility: float = 1e-7  # on the normalised checkpoint constraints
    tol_step: float = 1e-6  # relative Δt step
    osqp_eps: float = 1e-5  # OSQP only proposes the active set; the KKT re-solve makes the solution exact
    lower_solver: str = "auto"  # auto: KKT re-solve, DAQP then OSQP when the active set changes; osqp: always OSQP
    dense_safe: bool = False
    dense_safe_rounds: int = 6
    dense_samples: int = 400  # per piece, for the shared verifier's grid

    def validated(self) -> "BilevelOptions":
        problems = []
        if self.degree < 2 * self.continuity + 1:
            problems.append(f"degree {self.degree} < 2L+1 = {2 * self.continuity + 1}")
        if self.continuity < 1:
            problems.append("continuity L must be >= 1")
        if self.checkpoints < 2:
            problems.append("checkpoints must be >= 2")
        if self.initialization not in INITIALIZATIONS:
            problems.append(f"initialization must be one of {INITIALIZATIONS}, got {self.initialization!r}")
        if self.variant not in VARIANTS:
            problems.append(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.box_reading not in BOX_READINGS:
            problems.append(f"box_reading must be one of {BOX_READINGS}, got {self.box_reading!r}")
        if self.drag_mode not in DRAG_MODES:
            problems.append(f"drag_mode must be one of {DRAG_MODES}, got {self.drag_mode!r}")
        if not (self.arbitrary_duration > 0 and self.eps_dt > 0 and self.timeout_s > 0):
            problems.append("arbitrary_duration, eps_dt and timeout_s must be > 0")
        if self.horizon < 0:
            problems.append("horizon must be >= 0")
        if self.max_iterations < 1:
            problems.append("max_iterations must be >= 1")
        for name in ("drag", "wind"):
            v = getattr(self, name)
            if v is not None and (np.shape(v) != (3,) or not np.all(np.isfinite(np.asarray(v, dtype=float)))):
                problems.append(f"{name} must be three finite numbers, got {v!r}")
        if self.drag is not None and np.any(np.asarray(self.drag, dtype=float) < 0):
            problems.append("drag coefficients must be >= 0")
        if problems:
            raise ValueError("bilevel options: " + "; ".join(problems))
        return self

    def box_half_side(self, radius: float) -> float:
        """Half-side of the box replacing a ball of radius r (§3.5.1): r/√3 (the inscribed cube, our reading,
        as the B-spline backend's ``cube_in_sphere``) or r/(2√3) (the literal "side length r/√3")."""
        return radius / np.sqrt(3.0) if self.box_reading == "inscribed" else radius / (2.0 * np.sqrt(3.0))

    def drag_vector(self) -> np.ndarray:
        """λ actually used in the acceleration constraint: zero unless drag_mode is on, or auto with a wind."""
        wind = np.asarray(self.wind, dtype=float)
        on = self.drag_mode == "on" or (self.drag_mode == "auto" and np.any(wind != 0.0))
        if not on:
            return np.zeros(3)
        return np.asarray(self.drag if self.drag is not None else bebop2_drag(), dtype=float)
