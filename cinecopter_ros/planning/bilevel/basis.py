"""Normalised-time monomial basis of one piece (thesis Remark 9): ϱ_i(t) = Σ_q c_q τ^q, τ = (t − t_{i−1})/Δt_i.

A derivative in time is Δt_i^{−r} times the derivative in τ, so every matrix below is independent of Δt and the
durations enter only as powers of Δt_i: the QP stays well conditioned for long legs and its derivatives with
respect to Δt_i are exponents times the same matrices (used by the KKT sensitivities).
"""
from __future__ import annotations

from functools import lru_cache
from math import factorial

import numpy as np


def derivative_row(tau: float, order: int, degree: int) -> np.ndarray:
    """(degree+1,) row m^(order)(τ) with d^order/dτ^order τ^q = q!/(q−order)! τ^(q−order)."""
    row = np.zeros(degree + 1)
    for q in range(order, degree + 1):
        row[q] = factorial(q) / factorial(q - order) * tau ** (q - order)
    return row


def derivative_rows(taus, order: int, degree: int) -> np.ndarray:
    return np.array([derivative_row(float(t), order, degree) for t in np.atleast_1d(taus)])


@lru_cache(maxsize=None)
def gram(order: int, degree: int) -> np.ndarray:
    """∫_0^1 m^(r)(τ) m^(r)(τ)^T dτ: the cost ∫ (ϱ^(r))² dt of one axis is Δt^(1−2r) c^T gram(r) c."""
    M = np.zeros((degree + 1, degree + 1))
    for j in range(order, degree + 1):
        for k in range(order, degree + 1):
            p = j + k - 2 * order
            M[j, k] = (factorial(j) / factorial(j - order)) * (factorial(k) / factorial(k - order)) / (p + 1)
    M.setflags(write=False)
    return M


def checkpoint_taus(count: int) -> np.ndarray:
    """τ_j = j/(n−1), j = 0..n−1: the grid of (3.43) in normalised time."""
    return np.linspace(0.0, 1.0, count)


def to_local_time(coefficients_tau: np.ndarray, duration: float) -> np.ndarray:
    """Normalised-time coefficients (deg+1, 3) → coefficients in powers of (t − t0): c_q / Δt^q."""
    q = np.arange(coefficients_tau.shape[0])
    return coefficients_tau / duration ** q[:, None]
