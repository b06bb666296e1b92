"""Fixed-step explicit Runge-Kutta 4 (thesis §2 needs a fixed step >= 200 Hz; notes §6.1 item 8).

Hand-written rather than scipy.integrate.solve_ivp: the simulator advances in fixed 10 ms periods with a held input,
and solve_ivp's per-call set-up costs more than the whole period budget (< 1 ms).
"""
from __future__ import annotations

import math


def rk4_step(f, x, dt: float, *args):
    """One classical RK4 step of x' = f(x, *args) (numpy arrays)."""
    k1 = f(x, *args)
    k2 = f(x + (0.5 * dt) * k1, *args)
    k3 = f(x + (0.5 * dt) * k2, *args)
    k4 = f(x + dt * k3, *args)
    return x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def substeps_for(period: float, min_rate_hz: float = 200.0) -> int:
    """Number of equal substeps so that the step is at most 1/min_rate_hz."""
    if not (period > 0.0) or not math.isfinite(period):
        raise ValueError(f"integration period must be > 0 and finite, got {period!r}")
    return max(1, math.ceil(period * min_rate_hz - 1e-9))
