"""Clamped non-uniform B-splines (thesis §4.2, (4.1)–(4.22)).

Control points are stored as **columns** of a (d, n+1) array, as the thesis writes them. The same functions accept
NumPy arrays (numerical use) and CasADi SX/MX matrices (symbolic use inside the minimum-time NLP), so the NLP and
the numerical reconstruction share one implementation. Evaluation is delegated to ``scipy.interpolate.BSpline``;
derivative/integral control points are hand-written because scipy has no knot-step (Δτ) parameterisation and
cannot differentiate symbolically with respect to the knots, which the NLP needs.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.interpolate import BSpline


def _is_symbolic(a) -> bool:
    return isinstance(a, (ca.SX, ca.MX))


def _scalars(dtau) -> list:
    """Knot steps as a Python list of scalars (floats or CasADi elements)."""
    if _is_symbolic(dtau):
        return [dtau[i] for i in range(dtau.numel())]
    return [float(v) for v in np.asarray(dtau, dtype=float).ravel()]


def knots_from_steps(dtau, k: int, t0: float = 0.0) -> np.ndarray:
    """Clamped knot vector τ (4.12) from the knot steps Δτ (4.11): k+1 copies of each end, internal knots in between."""
    dtau = np.asarray(dtau, dtype=float).ravel()
    inner = t0 + np.concatenate(([0.0], np.cumsum(dtau)))
    return np.concatenate((np.full(k, inner[0]), inner, np.full(k, inner[-1])))


def _window(cum: list, a: int, b: int):
    """Σ_{q=a}^{b} Δτ_q from the cumulative sums cum[j] = Σ_{q<j} Δτ_q."""
    return cum[b + 1] - cum[a]


def _cumulative(steps: list) -> list:
    cum = [0.0 * steps[0]]
    for s in steps:
        cum.append(cum[-1] + s)
    return cum


def derivative_weights(dtau, k: int, l: int) -> list:
    """ρ_j of (4.15) for the l-th derivative, j ∈ [0, n−l]: ρ_j = (k−l+1) / Σ_{q=max(0,j+l−k)}^{min(n−k,j)} Δτ_q."""
    steps = _scalars(dtau)
    n = len(steps) + k - 1
    cum = _cumulative(steps)
    return [(k - l + 1) / _window(cum, max(0, j + l - k), min(n - k, j)) for j in range(n - l + 1)]


def derivative_control_points(P, dtau, k: int, l: int = 1):
    """Control points P^(l) of the l-th derivative (4.13)/(4.18): P^(l) = P D_1 D_2 ... D_l, shape (d, n+1−l).

    Works column-wise rather than with explicit D matrices so that the CasADi graph stays small.
    """
    if l == 0:
        return P
    if l > k:
        raise ValueError(f"derivative order {l} exceeds the degree {k}")
    steps = _scalars(dtau)
    n = len(steps) + k - 1
    cum = _cumulative(steps)
    cur = P
    for level in range(1, l + 1):
        cols = []
        for j in range(n - level + 1):
            rho = (k - level + 1) / _window(cum, max(0, j + level - k), min(n - k, j))
            cols.append((cur[:, j + 1] - cur[:, j]) * rho)
        cur = ca.horzcat(*cols) if _is_symbolic(P) or _is_symbolic(dtau) else np.stack(cols, axis=1)
    return cur


def derivative_matrix(dtau, k: int, l: int) -> np.ndarray:
    """D_l(Δτ) of (4.14), shape (n+2−l, n+1−l), numerical: P^(l) = P^(l−1) D_l."""
    rho = np.array(derivative_weights(dtau, k, l))
    m = rho.size
    D = np.zeros((m + 1, m))
    D[np.arange(m), np.arange(m)] = -rho
    D[np.arange(m) + 1, np.arange(m)] = rho
    return D


def integral_matrix(dtau, k: int, l: int) -> np.ndarray:
    """D_{−l}(Δτ) of (4.20)–(4.21) (corrected 1-based rows), shape (n+l, n+1+l), numerical.

    k and n are those of the curve being integrated l times in total (k+l−1 is its degree before this step).
    Row r (1-based) multiplies control point r−1: q_j = q_0 + Σ_{r=1}^{j} σ_r p_{r−1}.
    """
    steps = np.asarray(dtau, dtype=float).ravel()
    n = steps.size + k - 1
    cum = np.concatenate(([0.0], np.cumsum(steps)))
    rows = n + l
    D = np.zeros((rows, n + 1 + l))
    for r in range(1, rows + 1):
        a, b = max(0, r - k - l), min(n - k, r - 1)
        sigma = (cum[b + 1] - cum[a]) / (k + l)
        D[r - 1, r:] = sigma
    return D


def integral_control_points(P, dtau, k: int, p0=None) -> np.ndarray:
    """Control points of the integral of the clamped B-spline (P, Δτ, degree k): (4.22) with l = 1.

    The result has degree k+1 and one more control point; its knot steps are the same Δτ. p0 is the value of the
    integral at the starting knot (default 0).
    """
    P = np.asarray(P, dtype=float)
    d = P.shape[0]
    p0 = np.zeros(d) if p0 is None else np.asarray(p0, dtype=float)
    # Step from degree k to k+1: (4.20) with the curve's own k (= k_orig + l − 1 with l = 1 here).
    n = P.shape[1] - 1
    steps = np.asarray(dtau, dtype=float).ravel()
    if steps.size != n - k + 1:
        raise ValueError(f"{steps.size} knot steps do not fit {n + 1} control points of degree {k}")
    cum = np.concatenate(([0.0], np.cumsum(steps)))
    kk = k + 1  # degree of the integral
    nn = n + 1
    out = np.zeros((d, nn + 1))
    out[:, 0] = p0
    for j in range(1, nn + 1):
        # q_j − q_{j−1} = p_{j−1} (τ'_{j+kk} − τ'_j) / kk on the integral's knot vector τ' (same steps).
        a, b = max(0, j - kk), min(nn - kk, j - 1)
        out[:, j] = out[:, j - 1] + P[:, j - 1] * (cum[b + 1] - cum[a]) / kk
    return out


def clamped_bspline(P, dtau, k: int, t0: float = 0.0) -> BSpline:
    """scipy BSpline of the clamped curve (4.6): knots (4.12), coefficients (n+1, d). It evaluates the end knot as the
    left limit p_n (thesis Remark 12), which scipy does for the last interval."""
    P = np.asarray(P, dtype=float)
    return BSpline(knots_from_steps(dtau, k, t0), P.T.copy(), k, extrapolate=False)
