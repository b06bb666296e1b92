"""Compact piecewise clamped B-spline representation (thesis §4.3, (4.23)–(4.47)).

One clamped B-spline per leg, all of degree k with n+1 control points, C^L at the connections. The first L+1
control points of each piece are not decision variables: they are rebuilt from the start derivatives Γ_i (4.28),
themselves the end derivatives of the previous piece (or the imposed start state). At the end of a piece, L+1
points are fixed for a stop, 1 for a lock, none for a sphere (4.29). The functions take NumPy or CasADi arrays.

We use the direct recursion of the digest (§2.6), equivalent to the matrix forms Γ_i = P_{i−1,end} M_{p→d}
(4.31)–(4.34) with M_{p→d} = J O_1…O_L and P_{i,start} = Γ_i M_{d→p} (4.39)–(4.43) with M_{d→p} = Q_1…Q_L
(corrected product orders): it needs no (L+1)² matrices and keeps the symbolic graph small.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .bspline import _cumulative, _is_symbolic, _scalars, _window

WAYPOINT_END_TYPES = ("stop", "lock", "sphere")
START_TYPES = ("stop", "constrained")


def reduced_count(end_type: str, n: int, L: int) -> int:
    """ñ_i of (4.29): number of free control points of a piece ending on a waypoint of this type."""
    if end_type == "stop":
        return n - 2 * L - 1
    if end_type == "lock":
        return n - L - 1
    if end_type == "sphere":
        return n - L
    raise ValueError(f"unknown waypoint type {end_type!r}")


@dataclass(frozen=True)
class PieceLayout:
    """Structure of a stop(or constrained)-to-stop sub-plan: what fixes the size of the decision vector (4.48)."""

    start_type: str  # "stop" | "constrained"
    end_types: tuple  # type of waypoint i, i = 1..N ("stop" last)
    k: int = 4
    n: int = 10
    L: int = 3

    def __post_init__(self):
        if self.start_type not in START_TYPES:
            raise ValueError(f"start type must be one of {START_TYPES}, got {self.start_type!r}")
        if not self.end_types or self.end_types[-1] != "stop":
            raise ValueError("the last waypoint of a sub-plan must be a stop")
        if any(t not in WAYPOINT_END_TYPES for t in self.end_types):
            raise ValueError(f"waypoint types must be in {WAYPOINT_END_TYPES}: {self.end_types}")
        if not (0 <= self.L < self.k):
            raise ValueError(f"continuity L={self.L} needs 0 <= L < k={self.k}")
        if self.n < 2 * self.L + 1 or self.n < self.k:
            raise ValueError(f"n={self.n} too small: the reconstruction needs n >= max(2L+1, k)")

    @property
    def N(self) -> int:
        return len(self.end_types)

    @property
    def n_steps(self) -> int:
        """n−k+1 knot steps per piece (4.23)."""
        return self.n - self.k + 1

    def reduced_counts(self) -> list[int]:
        return [reduced_count(t, self.n, self.L) for t in self.end_types]

    def n_variables(self) -> int:
        """n_x = N(n−k+1) + 3 Σ ñ_i ((4.48), corrected)."""
        return self.N * self.n_steps + 3 * sum(self.reduced_counts())


def start_control_points(gamma, dtau, k: int, L: int):
    """P_{i,start} = (p_0 … p_L) from the start derivatives Γ = (ζ, ζ', …, ζ^(L)) (4.39)–(4.43).

    Inverts (4.13) column by column: p^(l−1)_{j+1} = p^(l−1)_j + p^(l)_j (τ_{j+k+1} − τ_{j+l}) / (k−l+1).
    """
    steps = _scalars(dtau)
    n = len(steps) + k - 1
    cum = _cumulative(steps)
    # table[l][j] = p^(l)_j, known for l + j <= L; the start derivatives give column 0 of every level.
    table = [[gamma[:, l]] for l in range(L + 1)]
    for j in range(L):
        for l in range(L - j, 0, -1):
            width = _window(cum, max(0, j + l - k), min(n - k, j))
            table[l - 1].append(table[l - 1][j] + table[l][j] * width / (k - l + 1))
    return _hcat(table[0], gamma, dtau)


def end_derivatives(P, dtau, k: int, L: int):
    """Γ_{i+1} = (p_n, p^(1)_{n−1}, …, p^(L)_{n−L}) of a piece (4.19), (4.31)–(4.34): value and derivatives at its end."""
    steps = _scalars(dtau)
    n = len(steps) + k - 1
    cum = _cumulative(steps)
    level = [P[:, c] for c in range(n - L, n + 1)]  # last L+1 control points, ascending
    first_index = n - L  # index in level l of level[0]
    out = [level[-1]]
    for l in range(1, L + 1):
        new = []
        for pos in range(len(level) - 1):
            j = first_index + pos
            rho = (k - l + 1) / _window(cum, max(0, j + l - k), min(n - k, j))
            new.append((level[pos + 1] - level[pos]) * rho)
        level = new
        out.append(level[-1])
    return _hcat(out, P, dtau)


def _hcat(cols, *like):
    if any(_is_symbolic(a) for a in like) or any(_is_symbolic(c) for c in cols):
        return ca.horzcat(*cols)
    return np.stack([np.asarray(c, dtype=float).ravel() for c in cols], axis=1)


def fixed_end(end_type: str, w, L: int, like):
    """Fixed last control points (4.44)–(4.47) corrected: w·1_{1×(L+1)} (stop), w (lock), none (sphere)."""
    count = {"stop": L + 1, "lock": 1, "sphere": 0}[end_type]
    return [w for _ in range(count)]


def reconstruct(layout: PieceLayout, dtaus: list, reduced: list, waypoints, gamma1) -> list:
    """Full control points P_i of every piece (4.44)–(4.47), by the forward recursion over pieces.

    dtaus[i]: knot steps of piece i+1; reduced[i]: P̃_{i+1}, shape (3, ñ); waypoints: (3, N+1) columns;
    gamma1: Γ_1 (3, L+1) (w_0 and zeros for a stop start, the imposed state for a constrained one).
    """
    k, n, L = layout.k, layout.n, layout.L
    pieces = []
    gamma = gamma1
    for i, end_type in enumerate(layout.end_types):
        start = start_control_points(gamma, dtaus[i], k, L)
        cols = [start[:, c] for c in range(L + 1)]
        red = reduced[i]
        cols += [red[:, c] for c in range(red.shape[1])]
        cols += fixed_end(end_type, waypoints[:, i + 1], L, red)
        P = _hcat(cols, gamma, dtaus[i], red, waypoints)
        if P.shape[1] != n + 1:
            raise AssertionError(f"piece {i + 1}: {P.shape[1]} control points instead of {n + 1}")
        pieces.append(P)
        gamma = end_derivatives(P, dtaus[i], k, L)
    return pieces


def reduce_pieces(layout: PieceLayout, pieces: list) -> list:
    """P̃_i (4.30) extracted from full control points: columns L+1 … L+ñ_i. Inverse of ``reconstruct`` for a
    C^L-consistent set of pieces (used to turn an initial guess into a decision vector)."""
    L = layout.L
    return [np.asarray(P, dtype=float)[:, L + 1:L + 1 + m] for P, m in zip(pieces, layout.reduced_counts())]


def stop_gamma(w0, L: int) -> np.ndarray:
    """Γ_1 = (w_0 0_{3×L}) for a stop start (4.35)."""
    g = np.zeros((3, L + 1))
    g[:, 0] = np.asarray(w0, dtype=float)
    return g


def pack(layout: PieceLayout, dtaus: list, reduced: list) -> np.ndarray:
    """Decision vector x (4.48): all knot steps, then P̃^x_i, P̃^y_i, P̃^z_i piece by piece."""
    parts = [np.asarray(d, dtype=float).ravel() for d in dtaus]
    parts += [np.asarray(r, dtype=float).ravel() for r in reduced]  # row-major = x row, then y, then z
    return np.concatenate(parts)


def unpack(layout: PieceLayout, x):
    """Inverse of ``pack``; works on a NumPy vector or a CasADi column."""
    ns = layout.n_steps
    dtaus, reduced, off = [], [], 0
    for _ in range(layout.N):
        dtaus.append(x[off:off + ns])
        off += ns
    for m in layout.reduced_counts():
        if _is_symbolic(x):
            block = ca.reshape(x[off:off + 3 * m], m, 3).T if m else ca.SX(3, 0) if isinstance(x, ca.SX) else ca.MX(3, 0)
        else:
            block = np.asarray(x[off:off + 3 * m], dtype=float).reshape(3, m)
        reduced.append(block)
        off += 3 * m
    return dtaus, reduced
