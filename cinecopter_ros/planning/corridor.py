"""Corridor prisms and sphere polyhedra as linear inequalities (thesis §4.4.2, (4.51)–(4.58); (4.62)).

The cylinder of leg i (axis w_{i−1} → w_i, radius r_corr,i) is replaced by the prism on the regular n_corr-gon
**inscribed** in its cross-section, so a point inside the prism is inside the cylinder. Our rows are the outward edge
normals of that polygon in the lateral basis (e_x, e_y) of (4.54); the thesis writes the same half-planes through û
(a 90° rotation of the polygon), which changes nothing but the polygon's phase.
"""
from __future__ import annotations

import numpy as np


def lateral_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(e_x, e_y) of §4.4.2: e_x the normalised largest of u×x_W, u×y_W, u×z_W; e_y = u × e_x. Works for vertical legs."""
    crosses = [np.cross(u, axis) for axis in np.eye(3)]
    ex = max(crosses, key=np.linalg.norm)
    ex = ex / np.linalg.norm(ex)
    return ex, np.cross(u, ex)


def corridor_inequalities(w_prev, w_next, radius: float, n_corr: int, eps_corr: float = 0.0):
    """(Λ_i, λ_i) of (4.57)–(4.58): Λ_i p − λ_i ≤ 0 ⇔ p inside the inscribed n_corr-prism of leg i.

    Rows: −u, u (longitudinal (4.52)–(4.53) with tolerance ε_corr), then the n_corr lateral half-planes (4.54).
    """
    if n_corr < 3:
        raise ValueError(f"n_corr must be >= 3, got {n_corr}")
    w_prev = np.asarray(w_prev, dtype=float)
    w_next = np.asarray(w_next, dtype=float)
    d = float(np.linalg.norm(w_next - w_prev))
    if d <= 0.0:
        raise ValueError("corridor of a zero-length leg")
    u = (w_next - w_prev) / d
    ex, ey = lateral_basis(u)
    delta = 2.0 * np.pi / n_corr
    angles = (np.arange(n_corr) + 0.5) * delta  # edge normals of the polygon with vertices at q·δ
    normals = np.cos(angles)[:, None] * ex[None, :] + np.sin(angles)[:, None] * ey[None, :]
    Lam = np.vstack([-u, u, normals])
    lam = np.concatenate((
        [-u @ w_prev + eps_corr, u @ w_prev + d + eps_corr],
        normals @ w_prev + radius * np.cos(delta / 2.0),
    ))
    return Lam, lam


def cube_in_sphere(center, radius: float):
    """Inscribed cube of a validation sphere (the linear variant (4.62), the box of ch. 3): A p ≤ b."""
    c = np.asarray(center, dtype=float)
    h = radius / np.sqrt(3.0)
    A = np.vstack([np.eye(3), -np.eye(3)])
    b = np.concatenate((c + h, -c + h))
    return A, b
