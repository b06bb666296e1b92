"""Feasible initial guesses for (4.49) (thesis §4.5.2, Proposition 3 with Appendix C, §4.6.1, §4.6.3).

* ``bob_rest_to_rest``: the Bang-Off-Bang snap rest-to-rest piece of Proposition 3 (k = 4, 11 control points), with
  the digest's corrections ((C.13a) 6th step 2Δ_a, (C.13b) 7 snap values). More control points come from de Boor knot
  insertion (scipy), which keeps the curve and keeps every derivative control point in the hull of the old ones.
* ``uniform_rest_to_rest``: method 3 of §4.6.1 (equally spaced control points, denominator n−2L) for other k, n.
* ``time_scaled``: Proposition 3 does not bound the snap (s = 3 j²/(2a) may exceed s_max): stretching time by c ≥ 1
  divides the l-th derivative by c^l without moving the path, so the smallest c that brings every derivative control
  point inside its bound always exists. The time-scaled rest-to-rest pieces are the planner's fallback.
* ``smooth_nonuniform``: method 8 of §4.6.3 (min Σ‖p^(1)‖² control points with unit steps, then min-time knot steps
  with the control points fixed and continuity (4.88) as equalities).
"""
from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.interpolate import BSpline

from .bspline import derivative_control_points, integral_control_points, knots_from_steps
from .corridor import corridor_inequalities, cube_in_sphere
from .min_time import NLPSettings
from .piecewise import PieceLayout, reconstruct, unpack

# Relative headroom left below each derivative bound by the initial guesses, so that they are strictly inside the
# NLP's own tightened bounds: twice its derivative margin.
INIT_HEADROOM = 2.0 * NLPSettings.derivative_margin


def bob_rest_to_rest(w_prev, w_next, nu: float, a_max: float, j_max: float):
    """Proposition 3 (4.65)–(4.66) / Appendix C: (P (3, 11), Δτ (7,)) of the rest-to-rest BOB-snap piece, k = 4."""
    w_prev = np.asarray(w_prev, dtype=float)
    w_next = np.asarray(w_next, dtype=float)
    d = float(np.linalg.norm(w_next - w_prev))
    if d <= 0.0 or nu <= 0.0 or a_max <= 0.0 or j_max <= 0.0:
        raise ValueError(f"BOB rest-to-rest needs d, nu, a_max, j_max > 0 (got {d}, {nu}, {a_max}, {j_max})")
    u = (w_next - w_prev) / d
    v_tilde = min(nu, 8.0 * a_max ** 2 / (9.0 * j_max))
    s = 3.0 * j_max ** 2 / (2.0 * a_max)
    da = (v_tilde / (2.0 * s)) ** (1.0 / 3.0)
    if 4.0 * v_tilde * da < d:  # (C.2): cruise phase
        dc = d / v_tilde - 4.0 * da
        dtau = np.array([da, 2 * da, da, dc, da, 2 * da, da])
        snap = np.array([s, -s, s, 0.0, -s, s, -s])
    else:  # (C.10): no cruise
        da = (d / (8.0 * s)) ** 0.25
        dtau = np.array([da, 2 * da, 0.5 * da, 0.5 * da, da, 2 * da, da])
        snap = np.array([s, -s, s, s, -s, s, -s])
    # Integrate the snap 4 times (4.22) from rest: jerk, acceleration, velocity start at 0, position at w_{i-1}.
    ctrl = u[:, None] * snap[None, :]
    for degree, p0 in ((0, None), (1, None), (2, None), (3, w_prev)):
        ctrl = integral_control_points(ctrl, dtau, degree, p0)
    # The integration lands on w_i up to rounding; impose the rest states exactly (4.27a, 4.27e).
    ctrl[:, :4] = w_prev[:, None]
    ctrl[:, -4:] = w_next[:, None]
    return ctrl, dtau


def insert_knots(P, dtau, k: int, n_target: int):
    """de Boor knot insertion until the piece has n_target+1 control points (bisecting the second-longest step)."""
    P = np.asarray(P, dtype=float)
    dtau = np.asarray(dtau, dtype=float)
    spl = BSpline(knots_from_steps(dtau, k), P.T.copy(), k)
    while spl.c.shape[0] < n_target + 1:
        inner = spl.t[k:spl.c.shape[0] + 1]
        steps = np.diff(inner)
        # Refine the acceleration/braking phases, not the cruise (the longest step): extra knots there let the
        # optimiser shape the speed changes, which is where time is won.
        order = np.argsort(-steps, kind="stable")
        j = int(order[1]) if steps.size > 1 else int(order[0])
        spl = spl.insert_knot(inner[j] + 0.5 * steps[j])
    n = spl.c.shape[0] - 1
    new_steps = np.diff(spl.t[k:n + 2])
    return np.ascontiguousarray(spl.c.T), new_steps


def uniform_rest_to_rest(w_prev, w_next, k: int, n: int, L: int):
    """Method 3 of §4.6.1 (4.76) with the denominator n−2L: L+1 points on each waypoint, the rest equally spaced;
    unit knot steps (the caller time-scales them)."""
    w_prev = np.asarray(w_prev, dtype=float)
    w_next = np.asarray(w_next, dtype=float)
    frac = np.clip((np.arange(n + 1) - L) / (n - 2 * L), 0.0, 1.0)
    P = w_prev[:, None] + (w_next - w_prev)[:, None] * frac[None, :]
    return P, np.ones(n - k + 1)


def time_scale_factor(P, dtau, k: int, bounds, headroom: float = INIT_HEADROOM) -> float:
    """Smallest c ≥ 1 with ‖p^(l)_j‖ / c^l ≤ (1−headroom) d_l for every derivative control point ((4.71)–(4.75))."""
    c = 1.0
    for l, d in enumerate(bounds, start=1):
        if l > k or d is None:
            continue
        D = derivative_control_points(np.asarray(P, dtype=float), dtau, k, l)
        peak = float(np.max(np.linalg.norm(D, axis=0))) if D.size else 0.0
        if peak > 0.0:
            c = max(c, (peak / ((1.0 - headroom) * d)) ** (1.0 / l))
    return c


def rest_to_rest_piece(w_prev, w_next, nu: float, limits, k: int, n: int, L: int):
    """A feasible rest-to-rest piece with n+1 control points: BOB (k = 4, n ≥ 10) or method 3, then time-scaled."""
    a, j, s = limits.max_acceleration, limits.max_jerk, limits.max_snap
    if k == 4 and n >= 10 and L <= 3:
        P, dtau = bob_rest_to_rest(w_prev, w_next, nu, a, j)
        if n > 10:
            P, dtau = insert_knots(P, dtau, k, n)
            P[:, :L + 1] = np.asarray(w_prev, dtype=float)[:, None]
            P[:, n - L:] = np.asarray(w_next, dtype=float)[:, None]
    else:
        P, dtau = uniform_rest_to_rest(w_prev, w_next, k, n, L)
    c = time_scale_factor(P, dtau, k, (nu, a, j, s))
    return P, dtau * c


def rest_to_rest_pieces(waypoints, speeds, limits, layout: PieceLayout):
    """The fallback trajectory of a sub-plan: a time-scaled rest-to-rest piece on every leg (stops everywhere)."""
    W = np.asarray(waypoints, dtype=float)
    pieces, dtaus = [], []
    for i in range(layout.N):
        P, dt = rest_to_rest_piece(W[i], W[i + 1], float(speeds[i]), limits, layout.k, layout.n, layout.L)
        pieces.append(P)
        dtaus.append(dt)
    return pieces, dtaus


def _brake_candidate(gamma, dtau, k: int, n: int, L: int, end=None):
    """Braking piece for given knot steps: first L+1 control points from Γ (4.43), the last L+1 on one point (rest:
    ``end`` if given, else free), the free ones placed to minimise Σ‖snap control point‖² (linear least squares
    for fixed Δτ)."""
    from .piecewise import start_control_points  # local: avoids a cycle at import time

    start = np.asarray(start_control_points(gamma, dtau, k, L))
    n_free = n - 2 * L - 1  # p_{L+1} … p_{n−L−1}; then p_{n−L} … p_n all equal the rest point
    cols = n_free + (1 if end is None else 0)
    basis = np.zeros((n + 1, cols))
    for c in range(n_free):
        basis[L + 1 + c, c] = 1.0
    fixed = np.zeros((3, n + 1))
    fixed[:, :L + 1] = start
    if end is None:
        basis[n - L:, n_free] = 1.0
    else:
        fixed[:, n - L:] = np.asarray(end, dtype=float)[:, None]
    D = np.eye(n + 1)
    for q in range(1, k + 1):
        D = D @ _dmat(dtau, k, q)
    A = basis.T @ D  # (cols, m): snap control points of each unknown
    b = -(fixed @ D)  # (3, m)
    Xu = np.linalg.lstsq(A.T, b.T, rcond=None)[0].T  # (3, cols)
    return fixed + Xu @ basis.T


def _dmat(dtau, k, l):
    from .bspline import derivative_matrix

    return derivative_matrix(dtau, k, l)


def brake_to_rest_piece(gamma, limits, speed: float, k: int, n: int, L: int, end=None, inside=None):
    """From a moving state Γ (3, L+1), a piece that brakes to rest (on ``end`` if given); returns (P, Δτ).

    The first L+1 control points carry Γ, the last L+1 coincide (rest), the others minimise the snap. Knot steps
    (h, h, h, H, …, H): a small grid over (h, H) keeps the fastest candidate whose derivative control points satisfy
    every bound (and ``inside(P)``, e.g. a corridor), or else the least violating one, so the caller must verify
    it (a state moving too fast for the bounds cannot be braked within them). Never returns NaN.
    """
    gamma = np.asarray(gamma, dtype=float)
    bounds = (speed, limits.max_acceleration, limits.max_jerk, limits.max_snap)
    ns = n - k + 1
    lead = min(L, ns)
    best, best_key = None, None
    for h in np.geomspace(0.05, 20.0, 12):
        for H in np.geomspace(0.05, 100.0, 16):
            dtau = np.concatenate((np.full(lead, h), np.full(ns - lead, H)))
            P = _brake_candidate(gamma, dtau, k, n, L, end)
            if not np.all(np.isfinite(P)):
                continue
            ratio = 0.0
            for l, d in enumerate(bounds, start=1):
                if l > k:
                    break
                Dl = derivative_control_points(P, dtau, k, l)
                ratio = max(ratio, float(np.max(np.linalg.norm(Dl, axis=0))) / ((1.0 - INIT_HEADROOM) * d))
            ok = ratio <= 1.0 and (inside is None or inside(P))
            key = (not ok, dtau.sum() if ok else ratio)
            if best_key is None or key < best_key:
                best, best_key = (P, dtau), key
    return best


# -- method 8 (§4.6.3) ------------------------------------------------------------------------------------------------

def smooth_nonuniform(layout: PieceLayout, waypoints, gamma1, speeds, corridor_radii, sphere_radii, limits,
                      n_corr: int = 16, eps_corr: float = 1e-3, timeout_s: float = 5.0, shrink: float = 0.02,
                      dtau_min: float = 0.05):
    """Method 8: (pieces, dtaus) or None if a stage fails.

    Stage 1 (4.85), l = 1: unit knot steps make the reconstruction linear; minimise ½ΣΣ‖p^(1)_{i,j}‖² (4.78) with the
    corridor prisms (shrunk by ``shrink`` relative, so that the later exact reconstruction stays inside) and the
    inscribed cube of each sphere (4.62). A convex QP, solved by IPOPT (exact, small) through CasADi.
    Stage 2 (4.87): control points fixed, minimise Σ Δτ s.t. derivative bounds and C^L continuity (4.88), from the
    common uniform step that makes stage 1 feasible (a per-piece step would break continuity, digest §5.3).
    """
    lay = layout
    k, n, L, N = lay.k, lay.n, lay.L, lay.N
    W = np.asarray(waypoints, dtype=float)
    if lay.start_type != "stop":
        return None  # the linear reconstruction needs Γ_1 independent of Δτ scaling: only rest starts here
    counts = lay.reduced_counts()
    nred = 3 * sum(counts)
    Xp = ca.SX.sym("xp", nred)
    ones = [ca.DM.ones(lay.n_steps, 1) for _ in range(N)]
    _, reduced = unpack(lay, ca.vertcat(ca.DM.ones(N * lay.n_steps, 1), Xp))
    pieces = reconstruct(lay, ones, reduced, ca.DM(W.T), ca.DM(np.asarray(gamma1, dtype=float)))
    cost, g, ubg = 0, [], []
    for i, P in enumerate(pieces):
        D1 = derivative_control_points(P, ones[i], k, 1)
        cost += 0.5 * ca.sumsqr(D1)
        Lam, lam = corridor_inequalities(W[i], W[i + 1], corridor_radii[i] * (1.0 - shrink), n_corr, 0.0)
        for j in range(P.shape[1]):
            if ca.depends_on(P[:, j], Xp):
                g.append(ca.mtimes(ca.DM(Lam), P[:, j]) - lam)
                ubg += [0.0] * lam.size
        if lay.end_types[i] == "sphere":
            A, b = cube_in_sphere(W[i + 1], sphere_radii[i + 1] * (1.0 - shrink))
            g.append(ca.mtimes(ca.DM(A), P[:, -1]) - b)
            ubg += [0.0] * b.size
    opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.max_wall_time": timeout_s,
            "error_on_fail": False}
    qp = ca.nlpsol("init_qp", "ipopt", {"x": Xp, "f": cost, "g": ca.vertcat(*g)}, opts)
    x0 = np.concatenate([np.linspace(W[i], W[i + 1], m + 2)[1:-1].T.ravel() for i, m in enumerate(counts)])
    res = qp(x0=x0, lbg=-np.inf, ubg=np.array(ubg))
    if not qp.stats().get("success", False):
        return None
    xp = np.asarray(res["x"]).ravel()
    fixed = [np.asarray(P) for P in ca.Function("P", [Xp], pieces)(xp)] if N > 1 else \
        [np.asarray(ca.Function("P", [Xp], pieces)(xp))]
    bounds = lambda i: (float(speeds[i]), limits.max_acceleration, limits.max_jerk, limits.max_snap)  # noqa: E731
    # Common uniform step (4.73)–(4.75) over all pieces: feasible start of stage 2.
    c = max(time_scale_factor(P, np.ones(lay.n_steps), k, bounds(i)) for i, P in enumerate(fixed))
    T = ca.SX.sym("dtau", N * lay.n_steps)
    steps = [T[i * lay.n_steps:(i + 1) * lay.n_steps] for i in range(N)]
    g, ubg, lbg = [], [], []
    ders = []
    for i, P in enumerate(fixed):
        b = bounds(i)
        dl = []
        for l in range(1, min(k, 4) + 1):
            D = derivative_control_points(ca.DM(P), steps[i], k, l)
            dl.append(D)
            for jj in range(D.shape[1]):
                g.append(ca.sumsqr(D[:, jj]) / b[l - 1] ** 2)
                lbg.append(-np.inf)
                ubg.append((1.0 - INIT_HEADROOM) ** 2)
        ders.append(dl)
    for i in range(1, N):  # (4.88): last l-th derivative point of piece i-1 = first of piece i, l = 1..L
        for l in range(1, L + 1):
            g.append(ders[i - 1][l - 1][:, -1] - ders[i][l - 1][:, 0])
            lbg += [0.0] * 3
            ubg += [0.0] * 3
    nlp = ca.nlpsol("init_steps", "ipopt", {"x": T, "f": ca.sum1(T), "g": ca.vertcat(*g)},
                    dict(opts, **{"ipopt.tol": 1e-10, "ipopt.constr_viol_tol": 1e-12, "show_eval_warnings": False}))
    res = nlp(x0=np.full(N * lay.n_steps, max(c, dtau_min)), lbx=dtau_min, lbg=np.array(lbg), ubg=np.array(ubg))
    t = np.asarray(res["x"]).ravel()
    residual = np.max(np.abs(np.asarray(res["g"]).ravel()[np.isfinite(lbg)])) if N > 1 else 0.0
    if not nlp.stats().get("success", False) or residual > 1e-10:
        # (4.88) has 3·L equalities per connection for n−k+1 steps per piece: often over-determined, so stage 2
        # may fail; the common uniform step (method 4) is feasible by construction.
        t = np.full(N * lay.n_steps, max(c, dtau_min))
    return fixed, [t[i * lay.n_steps:(i + 1) * lay.n_steps] for i in range(N)]
