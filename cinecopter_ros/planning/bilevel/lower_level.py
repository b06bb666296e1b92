"""Lower level of the bi-level optimisation: the polynomial coefficients for fixed durations (thesis (3.45)–(3.46),
variant (3.39)–(3.41)).

Decision vector x_C (3.40): for piece i and axis a, the degree-n coefficients in normalised time τ (Remark 9), at
``x[(3i + a)(n+1) : (3i + a + 1)(n+1)]``. Every Δt-dependent matrix is a sum of Δt_i^e times a constant matrix
(``basis``), which gives the derivatives with respect to the durations without any numerical differentiation.

Constraints: stop (position, derivatives 1..L zero), lock (position + C^L), sphere (box around the waypoint + C^L,
box half-side from ``BilevelOptions.box_half_side``), constrained start (position and derivatives 1..L imposed),
corridors gridded on the checkpoints τ_j = j/(n_grid−1): 2 longitudinal and the linearised lateral constraints (the
vector (ϱ − w_{i−1}) × u_i in a box centred on O; zero rows, along u_i, are dropped). Checkpoints whose position is
imposed (a stop/lock end) carry no corridor row: there it is implied, and its longitudinal row would be active and
linearly dependent on the equality.

Solution: a QP solver identifies the active inequalities; the QP's KKT system restricted to the equalities and that
active set is then solved exactly (scipy sparse LU) and certified (primal feasible, multipliers ≥ 0). In ``auto``
mode the previous active set is tried first, then DAQP's (a dual active-set method on the dense QP, which also
proves a QP infeasible), then OSQP's, coarse and then accurate; ``osqp`` mode asks OSQP only. The same factorised
KKT matrix gives dx*/dΔt (implicit function theorem on the optimality conditions with the active set fixed) and,
for the contouring variant, dJ*/dΔt by the envelope theorem.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import daqp
import numpy as np
import osqp
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from .basis import checkpoint_taus, derivative_row, gram
from .options import BilevelOptions
from .window import FIXED_POSITION, Window

#: Relative primal tolerance of the active-set KKT re-solve: a row of G x ≤ h it leaves out may exceed its bound by
#: this times 1 + |h| (metres for the corridor and sphere rows).
ACTIVE_SET_TOL = 1e-8

#: DAQP's exit flags, its infinite bound and its sense of an equality row, active and immutable
#: (daqp/include/constants.h).
DAQP_SOLVED, DAQP_INFEASIBLE, DAQP_INF, DAQP_EQUALITY = 1, -1, 1e30, 1 | 4


class LowerLevelError(RuntimeError):
    """The QP could not be solved for these durations: infeasible at them (the upper level's line search probes
    durations too short for the corridors), or a numerical failure."""


@dataclass
class _Term:
    piece: int
    exponent: int
    matrix: object  # sparse (rows, nx) for equalities, (nx, nx) for costs, or (nx,) vector / float


@dataclass
class LowerSolution:
    x: np.ndarray  # (nx,)
    dt: np.ndarray  # (N,)
    lam: np.ndarray  # multipliers of the scaled equalities
    mu: np.ndarray  # multipliers of the active inequalities (≥ 0)
    active: np.ndarray  # indices of the active inequality rows
    cost: float  # J_C (3.39)/(3.45) at x, unscaled, with its constant term u(Δt)
    osqp_calls: int = 0
    notes: list = field(default_factory=list)
    _lu: object = None
    _scales: tuple = ()

    def coefficients(self, degree: int) -> np.ndarray:
        """(N, 3, n+1) normalised-time coefficients."""
        return self.x.reshape(len(self.dt), 3, degree + 1)


class _KKTHead:
    """The KKT matrix [[P, Eᵀ, Gᴬᵀ], [E, 0, 0], [Gᴬ, 0, −δI]] for one (P, E) and the active rows Gᴬ of each
    active-set round, assembled from coordinate triplets: scipy's ``bmat`` took 0.8 ms per matrix here, five times
    the factorisation."""

    def __init__(self, P, E):
        P, E = P.tocoo(), E.tocoo()
        self.nx, self.m = P.shape[0], E.shape[0]
        nx = self.nx
        self.rows = [P.row, E.col, nx + E.row]
        self.cols = [P.col, nx + E.row, E.col]
        self.data = [P.data, E.data, E.data]

    def with_rows(self, GA, delta: float):
        """``GA``: the active rows as (row, col, data, count) triplets (``_csr_rows``)."""
        g_row, g_col, g_data, na = GA
        off = self.nx + self.m
        diag = off + np.arange(na)
        n = off + na
        rows = np.concatenate(self.rows + [g_col, off + g_row, diag])
        cols = np.concatenate(self.cols + [off + g_row, g_col, diag])
        data = np.concatenate(self.data + [g_data, g_data, np.full(na, delta)])
        return sp.csc_matrix((data, (rows, cols)), shape=(n, n))


def _csr_rows(M, rows):
    """Rows ``rows`` of the CSR matrix M as triplets (row in the selection, col, data, row count): the KKT matrix is
    assembled from triplets, and scipy's row indexing built a matrix only to be taken apart again."""
    starts, lengths = M.indptr[rows], M.indptr[rows + 1] - M.indptr[rows]
    local = np.repeat(np.arange(rows.size), lengths)
    idx = np.arange(local.size) - np.repeat(np.cumsum(lengths) - lengths, lengths) + np.repeat(starts, lengths)
    return local, M.indices[idx], M.data[idx], rows.size


def _product(entries, x, n_out: int, transposed: bool = False):
    """M x, or Mᵀ x, for M given by its (rows, cols, values) entries (duplicates add up)."""
    rows, cols, vals = entries
    if transposed:
        rows, cols = cols, rows
    return np.bincount(rows, weights=vals * x[cols], minlength=n_out)


def _scale_rows(M, sigma):
    """diag(σ) M for a CSR matrix M, on its data."""
    return sp.csr_matrix((M.data * np.repeat(sigma, np.diff(M.indptr)), M.indices, M.indptr), shape=M.shape)


def _block(piece: int, axis: int, n: int) -> slice:
    s = (3 * piece + axis) * (n + 1)
    return slice(s, s + n + 1)


class LowerLevel:
    """The QP of one window, assembled once; ``solve(dt)`` for each TOF vector the upper level tries."""

    def __init__(self, window: Window, options: BilevelOptions):
        self.w = window
        self.o = options
        self.n = options.degree
        self.L = options.continuity
        self.N = window.pieces
        self.nx = 3 * self.N * (self.n + 1)
        self._build_equalities()
        self._build_inequalities()
        self._build_cost()
        self._active = np.zeros(0, dtype=int)
        self._warm = None  # (x, y) of the last solution: OSQP's start when the active set changes
        self._dense = None  # DAQP's constant part: (G dense, row senses, lower bounds of G's rows)
        self._piece_index = {}

    # ------------------------------------------------------------------ assembly
    def _position_rows(self, piece: int, tau: float, order: int = 0):
        """3 rows (one per axis) of ϱ_i^(order)(τ) in τ-derivatives (times Δt^−order in time)."""
        m = derivative_row(tau, order, self.n)
        rows = np.zeros((3, self.nx))
        for a in range(3):
            rows[a, _block(piece, a, self.n)] = m
        return rows

    def _build_equalities(self):
        w, L = self.w, self.L
        terms, rhs, order, pieces = [], [], [], []
        row = 0

        def add(blocks, b, l):
            nonlocal row
            for piece, exponent, mat in blocks:
                M = sp.coo_matrix(mat)
                terms.append((piece, exponent, M.row + row, M.col, M.data))
            rhs.extend(b)
            order.extend([l] * 3)
            pieces.extend([tuple(p for p, _, _ in blocks)] * 3)
            row += 3

        W = w.waypoints
        for i, typ in enumerate(w.types):
            before, after = i - 1, i  # piece ending / starting at waypoint i (0-based pieces)
            if typ in FIXED_POSITION:
                pos = W[i]
                if typ == "constrained" and w.start_position is not None:
                    pos = np.asarray(w.start_position, dtype=float)
                if before >= 0:
                    add([(before, 0, self._position_rows(before, 1.0))], pos, 0)
                if after < self.N:
                    add([(after, 0, self._position_rows(after, 0.0))], pos, 0)
            if typ == "stop":
                for l in range(1, L + 1):  # homogeneous: Δt^−l D c = 0 ⟺ D c = 0, no Δt
                    if before >= 0:
                        add([(before, 0, self._position_rows(before, 1.0, l))], np.zeros(3), 0)
                    if after < self.N:
                        add([(after, 0, self._position_rows(after, 0.0, l))], np.zeros(3), 0)
            elif typ == "constrained":  # i == 0: Δt_1^−l D_l(0) c = κ^(l), l = 1..L (and the jerk for a splice)
                for l in range(1, len(w.start_derivatives) + 1):
                    add([(0, -l, self._position_rows(0, 0.0, l))], np.asarray(w.start_derivatives[l - 1]), l)
            elif typ in ("lock", "sphere") and 0 < i < self.N:
                for l in range(0 if typ == "sphere" else 1, L + 1):
                    add([(before, -l, self._position_rows(before, 1.0, l)),
                         (after, -l, -self._position_rows(after, 0.0, l))], np.zeros(3), l)
        self.m_eq = row
        self.eq_terms = [_Term(p, e, sp.csr_matrix((d, (r, c)), shape=(row, self.nx))) for p, e, r, c, d in terms]
        self.eq_rhs = np.asarray(rhs, dtype=float)
        self.eq_order = np.asarray(order, dtype=int)
        self.eq_pieces = pieces

    def _build_inequalities(self):
        w, o = self.w, self.o
        rows, h, kinds = [], [], []
        U = w.directions()
        lengths = w.lengths()
        taus = checkpoint_taus(o.checkpoints)
        for i in range(self.N):
            u = U[i]
            cross = -np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])  # a × u = cross @ a
            half = o.box_half_side(float(w.corridor_radii[i]))
            w0 = w.waypoints[i]
            for j, tau in enumerate(taus):
                if (j == 0 and w.types[i] in FIXED_POSITION) or (j == len(taus) - 1 and w.types[i + 1] in FIXED_POSITION):
                    continue
                P = self._position_rows(i, tau)  # (3, nx): ϱ(τ) per axis
                rows.append(-(u @ P)); h.append(-(u @ w0) + o.eps_corr); kinds.append(("corridor", i, j))
                rows.append(u @ P); h.append(u @ w0 + lengths[i] + o.eps_corr); kinds.append(("corridor", i, j))
                kept = []  # lateral rows in position space; parallel ones (e.g. legs in a coordinate plane) once
                for k in range(3):
                    nk = np.linalg.norm(cross[k])
                    if nk < 1e-12 or any(abs(abs(cross[k] @ q) / (nk * np.linalg.norm(q)) - 1.0) < 1e-9 for q in kept):
                        continue
                    # Among parallel components keep the tightest: the one of largest norm.
                    par = [cross[m] for m in range(3) if np.linalg.norm(cross[m]) > 1e-12 and
                           abs(abs(cross[k] @ cross[m]) / (nk * np.linalg.norm(cross[m])) - 1.0) < 1e-9]
                    ck = max(par, key=np.linalg.norm)
                    kept.append(ck)
                    r = ck @ P
                    c = ck @ w0
                    rows.append(r); h.append(half + c); kinds.append(("corridor", i, j))
                    rows.append(-r); h.append(half - c); kinds.append(("corridor", i, j))
        for i in range(1, self.N):
            if w.types[i] != "sphere":
                continue
            half = o.box_half_side(float(w.radii[i]))
            P = self._position_rows(i - 1, 1.0)
            for a in range(3):
                rows.append(P[a]); h.append(w.waypoints[i, a] + half); kinds.append(("sphere", i, a))
                rows.append(-P[a]); h.append(-w.waypoints[i, a] + half); kinds.append(("sphere", i, a))
        self.G = sp.csr_matrix(np.array(rows)) if rows else sp.csr_matrix((0, self.nx))
        h = np.asarray(h, dtype=float)
        # The active set accepts a row exceeded by ACTIVE_SET_TOL (1 + |h|); tightened by twice that, every row holds
        # for the true geometry. Without it a sphere's box, whose corners touch the ball, let an end point 0.2 µm
        # outside it, 200 times what the verifier allows: step 25 of the 50-waypoint walk of seed 8 was rejected
        # and the stream ended there (docs/benchmarks.md).
        self.h = h - 2.0 * ACTIVE_SET_TOL * (1.0 + np.abs(h))
        self.ineq_kinds = kinds

    def _build_cost(self):
        """J_C = x^T H x + f^T x + u with H, f, u sums of Δt_i^e terms."""
        n, w, o = self.n, self.w, self.o
        self.cost_terms, self.lin_terms, self.const_terms = [], [], []

        def axis_diag(piece, M, weight):
            blk = sp.lil_matrix((self.nx, self.nx))
            for a in range(3):
                s = _block(piece, a, n)
                blk[s, s] = weight * M
            return sp.csr_matrix(blk)

        for i in range(self.N):
            if o.variant == "min_jerk":  # (3.45): ∫ ‖ϱ^(3)‖² dt = Δt^−5 Σ_a c_a^T G_3 c_a
                self.cost_terms.append(_Term(i, -5, axis_diag(i, gram(3, n), 1.0)))
                continue
            mu = o.weights
            for r, weight in ((2, mu.acceleration), (3, mu.jerk), (4, mu.snap)):
                if weight > 0:
                    self.cost_terms.append(_Term(i, 1 - 2 * r, axis_diag(i, gram(r, n), weight)))
            U = w.directions()[i]
            nu = float(w.speeds[i])
            w0 = w.waypoints[i]
            # Velocity error μ_v ∫ ‖ν u − ϱ'‖² dt = μ_v (ν² Δt − 2 ν u·(ϱ(1) − ϱ(0)) + Δt^−1 Σ c^T G_1 c)
            self.cost_terms.append(_Term(i, -1, axis_diag(i, gram(1, n), mu.velocity)))
            lin = np.zeros(self.nx)
            dm = derivative_row(1.0, 0, n) - derivative_row(0.0, 0, n)
            for a in range(3):
                lin[_block(i, a, n)] += -2.0 * mu.velocity * nu * U[a] * dm
            self.lin_terms.append(_Term(i, 0, lin))
            self.const_terms.append(_Term(i, 1, mu.velocity * nu ** 2))
            # Contouring μ_c ∫ ‖(ϱ − w_{i−1}) × u‖² dt = μ_c Δt ∫ (ϱ − w)^T P (ϱ − w) dτ, P = I − u u^T
            Pm = np.eye(3) - np.outer(U, U)
            G0 = gram(0, n)
            blk = sp.lil_matrix((self.nx, self.nx))
            for a in range(3):
                for b in range(3):
                    if abs(Pm[a, b]) > 0:
                        blk[_block(i, a, n), _block(i, b, n)] = mu.contour * Pm[a, b] * G0
            self.cost_terms.append(_Term(i, 1, sp.csr_matrix(blk)))
            lin = np.zeros(self.nx)
            Pw = Pm @ w0
            for b in range(3):
                lin[_block(i, b, n)] += -2.0 * mu.contour * Pw[b] * G0[0]
            self.lin_terms.append(_Term(i, 1, lin))
            self.const_terms.append(_Term(i, 1, mu.contour * float(w0 @ Pm @ w0)))

    # ------------------------------------------------------------------ Δt-dependent matrices
    def _flat(self, terms):
        """Concatenate a term list once: entries (rows, cols, data) with their piece and exponent."""
        key = id(terms)
        if key not in self._piece_index:
            rows, cols, data, piece, expo, scalars = [], [], [], [], [], []
            for t in terms:
                if np.isscalar(t.matrix):
                    scalars.append((t.piece, t.exponent, float(t.matrix)))
                    continue
                if sp.issparse(t.matrix):
                    M = sp.coo_matrix(t.matrix)
                    r, c, d = M.row, M.col, M.data
                else:
                    v = np.asarray(t.matrix, dtype=float)
                    c = np.flatnonzero(v)
                    r, d = np.zeros_like(c), v[c]
                rows.append(r); cols.append(c); data.append(d)
                piece.append(np.full(d.size, t.piece)); expo.append(np.full(d.size, t.exponent))
            cat = (lambda a, dtype: np.concatenate(a).astype(dtype) if a else np.zeros(0, dtype))
            self._piece_index[key] = (cat(rows, int), cat(cols, int), cat(data, float), cat(piece, int),
                                      cat(expo, float), scalars)
        return self._piece_index[key]

    def _coefficients(self, terms, dt, deriv: int | None = None):
        """Entry values of Σ Δt_p^e M (deriv None) or of its derivative with respect to Δt_deriv, and the scalar."""
        rows, cols, data, piece, expo, scalars = self._flat(terms)
        dtp = dt[piece] if piece.size else np.zeros(0)
        if deriv is None:
            coef = dtp ** expo
            scalar = sum(dt[p] ** e * v for p, e, v in scalars)
        else:
            coef = np.where(piece == deriv, expo * dtp ** (expo - 1.0), 0.0)
            scalar = sum(e * dt[p] ** (e - 1) * v for p, e, v in scalars if p == deriv)
        return data * coef, scalar

    def _csr_pattern(self, terms, shape):
        """The CSR structure of a term list's sum, fixed whatever Δt, and where each entry adds into it: summing
        the entries with a bincount then costs no sort (scipy's COO conversion sorted them on every call, a third
        of a horizon step)."""
        key = ("csr", id(terms))
        if key not in self._piece_index:
            rows, cols = self._flat(terms)[:2]
            uniq, where = np.unique(rows * shape[1] + cols, return_inverse=True)
            indptr = np.concatenate([[0], np.cumsum(np.bincount(uniq // shape[1], minlength=shape[0]))])
            self._piece_index[key] = (where, uniq % shape[1], indptr)
        return self._piece_index[key]

    def _sum(self, terms, dt, shape, deriv: int | None = None):
        """Σ Δt_p^e M (deriv None) or its derivative with respect to Δt_deriv; returns (matrix or vector, scalar)."""
        vals, scalar = self._coefficients(terms, dt, deriv)
        if len(shape) == 2:
            where, indices, indptr = self._csr_pattern(terms, shape)
            data = np.bincount(where, weights=vals, minlength=indices.size)
            return sp.csr_matrix((data, indices, indptr), shape=shape), scalar
        return np.bincount(self._flat(terms)[1], weights=vals, minlength=shape[0]), scalar

    def _derivative_entries(self, terms, dt, k: int):
        """∂M/∂Δt_k as (rows, cols, values) entries, never built as a matrix: it is only multiplied by vectors
        (:func:`_product`)."""
        rows, cols = self._flat(terms)[:2]
        return rows, cols, self._coefficients(terms, dt, k)[0]

    def _scales(self, dt, P):
        """Frozen scalings (objective s, equality rows σ): they do not change x*, so the sensitivities computed
        with them held constant are exact; they only keep the KKT matrix well conditioned. ``P``: the QP's 2H at dt."""
        s = 1.0 / max(0.5 * float(np.abs(P.data).max(initial=0.0)), 1e-300)
        sigma = np.ones(self.m_eq)
        for r in range(self.m_eq):
            if self.eq_order[r] > 0:
                sigma[r] = min(dt[p] for p in self.eq_pieces[r]) ** self.eq_order[r]
        return s, sigma

    def qp_matrices(self, dt):
        """(P, q, E, e) unscaled: J = ½ x^T P x + q^T x + const, E x = e."""
        H, _ = self._sum(self.cost_terms, dt, (self.nx, self.nx))
        f, _ = self._sum(self.lin_terms, dt, (self.nx,))
        _, u = self._sum(self.const_terms, dt, (self.nx,))
        E, _ = self._sum(self.eq_terms, dt, (self.m_eq, self.nx))
        return 2.0 * H, f, E, self.eq_rhs, u

    # ------------------------------------------------------------------ solve
    def solve(self, dt) -> LowerSolution:
        dt = np.asarray(dt, dtype=float)
        if dt.shape != (self.N,) or not np.all(np.isfinite(dt)) or np.any(dt <= 0):
            raise LowerLevelError(f"durations must be {self.N} positive numbers, got {dt}")
        P, q, E, e, u = self.qp_matrices(dt)
        s, sigma = self._scales(dt, P)
        Ps, qs, Es, es = s * P, s * q, _scale_rows(E, sigma), sigma * e
        notes, calls = [], 0
        if self.o.lower_solver != "osqp":
            sol = self._active_set(Ps, qs, Es, es, self._active, rounds=10)
            if sol is not None:
                return self._finish(sol, dt, P, q, u, s, sigma, calls, notes)
            active = self._daqp(Ps, qs, Es, es)
            if active is not None:
                sol = self._active_set(Ps, qs, Es, es, active)
                if sol is not None:
                    return self._finish(sol, dt, P, q, u, s, sigma, calls, notes)
        # OSQP proposes the active set, coarse first, then at high accuracy if the first could not be certified.
        for eps, iters in ((self.o.osqp_eps, 4000), (1e-8, 40000)):
            active = self._osqp(Ps, qs, Es, es, eps, iters)
            calls += 1
            sol = self._active_set(Ps, qs, Es, es, active)
            if sol is not None:
                return self._finish(sol, dt, P, q, u, s, sigma, calls, notes)
        raise LowerLevelError("the active set found by OSQP could not be certified (KKT conditions)")

    def _finish(self, sol, dt, P, q, u, s, sigma, calls, notes):
        x, lam, mu, active, lu = sol
        self._active = active
        y = np.zeros(self.m_eq + self.G.shape[0])
        y[:self.m_eq] = lam
        y[self.m_eq + active] = mu
        self._warm = (x, y)
        cost = float(0.5 * x @ (P @ x) + q @ x + u)
        return LowerSolution(x, dt.copy(), lam, mu, active, cost, calls, notes, lu, (s, sigma))

    def _daqp(self, Ps, qs, Es, es):
        """The active set by DAQP (a dual active-set method on the dense QP), or None when it ends otherwise than
        solved; raises LowerLevelError when it proves the QP infeasible at these durations.

        Why before OSQP: these QPs are small (72 coefficients, about 40 equalities and 200 rows for a 3-leg window)
        and their active sets a few rows, where a dual active-set method takes a few pivots. On two 20-waypoint walks
        and a 50-waypoint one, DAQP took 0.4 ms a call where OSQP took 20 ms (4.5 s in all), and OSQP took
        15 000-23 000 iterations to call an infeasible QP infeasible, DAQP about 150 pivots."""
        m = Es.shape[0]
        if self._dense is None:
            sense = np.concatenate([np.full(m, DAQP_EQUALITY), np.zeros(self.G.shape[0])]).astype(np.int32)
            self._dense = (self.G.toarray(), sense, np.full(self.G.shape[0], -DAQP_INF))
        G, sense, no_lower = self._dense
        x, _f, flag, info = daqp.solve(Ps.toarray(), qs, np.vstack([Es.toarray(), G]), np.concatenate([es, self.h]),
                                       np.concatenate([es, no_lower]), sense)
        if flag == DAQP_INFEASIBLE:
            raise LowerLevelError("DAQP: the QP is infeasible at these durations")
        if flag != DAQP_SOLVED or not np.all(np.isfinite(x)):
            return None
        return np.flatnonzero(np.asarray(info["lam"])[m:] != 0.0)

    def _osqp(self, Ps, qs, Es, es, eps: float, iters: int) -> np.ndarray:
        A = sp.vstack([Es, self.G]).tocsc()
        lo = np.concatenate([es, np.full(self.G.shape[0], -np.inf)])
        hi = np.concatenate([es, self.h])
        prob = osqp.OSQP()
        # Moderate accuracy is enough: OSQP only proposes the active set, which the KKT re-solve certifies.
        prob.setup(sp.triu(Ps).tocsc(), qs, A, lo, hi, verbose=False, eps_abs=eps, eps_rel=eps, max_iter=iters,
                   polishing=True, adaptive_rho=True)
        if self._warm is not None:
            prob.warm_start(x=self._warm[0], y=self._warm[1])
        res = prob.solve(raise_error=False)
        status = str(res.info.status).lower()
        if ("solved" not in status and "maximum iterations" not in status) or res.x is None or \
                not np.all(np.isfinite(res.x)):
            raise LowerLevelError(f"OSQP: {res.info.status}")
        y = res.y[self.m_eq:]
        slack = self.h - self.G @ res.x
        scale = 1.0 + np.abs(self.h)
        strong = y > 1e-4 * max(1e-12, np.abs(y).max(initial=0.0))
        return np.flatnonzero(strong & (slack < 1e-3 * scale))

    def _active_set(self, Ps, qs, Es, es, active, rounds: int = 40):
        """Solve the KKT system on ``active`` and refine it until the KKT conditions hold (primal active-set
        steps: while rows outside the set are violated, add the most violated row of each checkpoint; once
        primal feasible, drop the most negative multiplier of each checkpoint). None if that does not settle within ``rounds``."""
        active = np.unique(np.asarray(active, dtype=int))
        tol_p = ACTIVE_SET_TOL * (1.0 + np.abs(self.h))  # metres: rounding of G x at these coordinates
        head = _KKTHead(Ps, Es)
        for _ in range(rounds):
            GA = _csr_rows(self.G, active)
            # −δI on the active block keeps K invertible if two active rows are (nearly) dependent.
            # (SuperLU: dense LAPACK was slower here, its threads competing on a loaded machine.)
            rhs = np.concatenate([-qs, es, self.h[active]])
            try:
                lu = splu(head.with_rows(GA, -1e-12))
                z = lu.solve(rhs)
            except (RuntimeError, ValueError):
                return None
            if not np.all(np.isfinite(z)):
                return None
            x = z[:self.nx]
            lam = z[self.nx:self.nx + self.m_eq]
            mu = z[self.nx + self.m_eq:]
            excess = self.G @ x - self.h if self.G.shape[0] else np.zeros(0)
            viol = excess > tol_p
            viol[active] = False  # rows in the set hold as equalities (up to rounding)
            neg = mu < -1e-9 * max(1.0, np.abs(mu).max(initial=0.0))
            if not viol.any() and not neg.any():
                return x, lam, mu, active, lu
            if viol.any():
                # Add the most violated row of each checkpoint only: rows of one point are often parallel.
                add = {}
                for r in np.flatnonzero(viol):
                    key = self.ineq_kinds[r][:2] if self.ineq_kinds[r][0] == "sphere" else self.ineq_kinds[r]
                    if key not in add or excess[r] > excess[add[key]]:
                        add[key] = r
                active = np.unique(np.concatenate([active, np.array(list(add.values()), dtype=int)]))
            else:  # primal feasible: drop the negative multipliers, the most negative of each checkpoint
                drop = {}
                for r in np.flatnonzero(neg):
                    key = self.ineq_kinds[active[r]]
                    if key not in drop or mu[r] < mu[drop[key]]:
                        drop[key] = r
                active = np.delete(active, list(drop.values()))
        return None

    # ------------------------------------------------------------------ sensitivities
    def sensitivity(self, sol: LowerSolution) -> np.ndarray:
        """dx*/dΔt (nx, N) from the differentiated KKT system with the active set fixed."""
        dt = sol.dt
        s, sigma = sol._scales
        nA = sol.active.size
        R = np.zeros((self.nx + self.m_eq + nA, self.N))
        slam = sigma * sol.lam
        for k in range(self.N):
            dH, dE = self._derivative_entries(self.cost_terms, dt, k), self._derivative_entries(self.eq_terms, dt, k)
            dq, _ = self._sum(self.lin_terms, dt, (self.nx,), deriv=k)
            dEt_lam = _product(dE, slam, self.nx, transposed=True)
            R[:self.nx, k] = -(s * 2.0 * _product(dH, sol.x, self.nx) + s * dq + dEt_lam)
            R[self.nx:self.nx + self.m_eq, k] = -sigma * _product(dE, sol.x, self.m_eq)
        dz = sol._lu.solve(R)
        return dz[:self.nx]

    def cost_gradient(self, sol: LowerSolution) -> np.ndarray:
        """dJ_C*/dΔt: envelope theorem, ∂/∂Δt of the Lagrangian at (x*, λ*) (the inequalities do not depend on Δt)."""
        dt = sol.dt
        s, sigma = sol._scales
        g = np.zeros(self.N)
        for k in range(self.N):
            dHx = _product(self._derivative_entries(self.cost_terms, dt, k), sol.x, self.nx)
            df, _ = self._sum(self.lin_terms, dt, (self.nx,), deriv=k)
            _, du = self._sum(self.const_terms, dt, (self.nx,), deriv=k)
            dEx = _product(self._derivative_entries(self.eq_terms, dt, k), sol.x, self.m_eq)
            g[k] = sol.x @ dHx + df @ sol.x + du + (sol.lam @ (sigma * dEx)) / s
        return g
