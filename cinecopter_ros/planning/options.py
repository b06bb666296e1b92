"""Options of the B-spline backend (thesis §4.5.1 defaults; the thesis leaves n_corr, ε_corr, Δτ_min open)."""
from __future__ import annotations

from dataclasses import dataclass

from .min_time import NLPSettings


@dataclass(frozen=True)
class BSplineOptions:
    degree: int = 4  # k (4.1): lowest degree giving C^3
    continuity: int = 3  # L: C^L at the connections (jerk continuous)
    control_points: int = 11  # n+1 per piece (7 knot steps with k = 4)
    n_corr: int = 8  # sides of the inscribed corridor prism (4.55): keeps r cos(π/8) of the radius; more sides
    #                  keep more but cost IPOPT time (docs/benchmarks.md)
    corridor_shape: str = "prism"  # "prism" (thesis (4.54), linear rows) or "cylinder" (one exact quadratic row)
    eps_corr: float = 1e-3  # m, longitudinal corridor tolerance ε_corr (4.52)–(4.53)
    dtau_min: float = 0.05  # s, lower bound on every knot step (4.49); 1e-3 lets IPOPT wander into 1/Δτ blow-ups
    horizon: int = 0  # waypoint horizon N_w (§3.7.3); 0 solves every stop-to-stop sub-plan whole
    initialization: str = "bob"  # "bob" (Proposition 3, method 1) or "smooth" (method 8, §4.6.3)
    timeout_s: float = 10.0  # wall-clock budget of each IPOPT solve
    corridor_margin: float = 1e-6  # m, internal tightening so the returned point is strictly inside
    sphere_margin: float = 1e-6  # m
    derivative_margin: float = NLPSettings.derivative_margin  # relative (min_time.NLPSettings says why so much)
    ipopt_tol: float = 1e-8
    mu_strategy: str = "adaptive"  # IPOPT barrier parameter update ("adaptive" or "monotone")
    max_iter: int = 3000
    lifted: bool = True  # IPOPT on the lifted form (same optimum, better conditioned); False: the compact (4.48)
    verify_samples: int = 400  # dense-grid points per piece in the verifier

    def __post_init__(self):
        if self.degree < 1 or not (0 <= self.continuity < self.degree):
            raise ValueError(f"need 0 <= continuity < degree, got L={self.continuity}, k={self.degree}")
        n = self.control_points - 1
        if n < max(2 * self.continuity + 1, self.degree):
            raise ValueError(f"control_points={self.control_points} too few for L={self.continuity}, "
                             f"k={self.degree} (need at least {max(2 * self.continuity + 2, self.degree + 1)})")
        if self.corridor_shape not in ("prism", "cylinder"):
            raise ValueError(f"corridor_shape must be 'prism' or 'cylinder', got {self.corridor_shape!r}")
        if self.n_corr < 3:
            raise ValueError(f"n_corr must be >= 3, got {self.n_corr}")
        if self.horizon < 0:
            raise ValueError(f"horizon must be 0 (whole plan) or a number of legs >= 1, got {self.horizon}")
        if self.initialization not in ("bob", "smooth"):
            raise ValueError(f"initialization must be 'bob' or 'smooth', got {self.initialization!r}")
        if self.timeout_s <= 0 or self.dtau_min <= 0 or self.eps_corr < 0:
            raise ValueError("timeout_s and dtau_min must be > 0 and eps_corr >= 0")

    @property
    def n(self) -> int:
        return self.control_points - 1

    def nlp_settings(self) -> NLPSettings:
        return NLPSettings(n_corr=self.n_corr, dtau_min=self.dtau_min, corridor_margin=self.corridor_margin,
                           sphere_margin=self.sphere_margin, derivative_margin=self.derivative_margin,
                           ipopt_tol=self.ipopt_tol, max_iter=self.max_iter, lifted=self.lifted, mu_strategy=self.mu_strategy,
                           corridor_shape=self.corridor_shape)
