"""The minimum-time NLP (4.49) in CasADi, solved by IPOPT with exact derivatives.

Decision vector x (4.48): the knot steps of every piece, then the reduced control points. Cost T(x) = Σ Δτ (4.50).
Constraints, all on control points so the convex hull makes them hold on the whole curve:
* Δτ ≥ Δτ_min;
* every control point that depends on x inside the inscribed n_corr-prism of its leg (4.57);
* the end control point of a piece ending on a sphere waypoint inside the sphere (4.59);
* ‖p^(l)_{i,j}‖² ≤ d²_{i,l} for l = 1..min(k, 4): speed ν_i, a_max, j_max, s_max (4.63). We bound the Euclidean norm of
  each derivative control point (the thesis' form): the sufficient convex-hull condition for ‖ζ^(l)(t)‖ ≤ d_l.

The problem is built once per structure (layout, n_corr, margins) and cached; geometry, speeds and limits are
CasADi parameters, so re-solving a plan of the same shape (a horizon step, a benchmark repetition) costs only IPOPT.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .bspline import derivative_control_points
from .corridor import corridor_inequalities, lateral_basis
from .bspline import _cumulative, _window
from .piecewise import PieceLayout, fixed_end, reconstruct, start_control_points, unpack

DERIVATIVE_NAMES = ("speed", "acceleration", "jerk", "snap")


@dataclass(frozen=True)
class NLPSettings:
    """What shapes the NLP besides the layout. Margins keep the returned point strictly inside (solver tolerance)."""

    n_corr: int = 8
    dtau_min: float = 1e-3
    corridor_margin: float = 1e-6  # m, lateral prism tightening
    sphere_margin: float = 1e-6  # m
    # relative tightening of every derivative bound: the bounds hold on the lifted derivative points, and the ones
    # rebuilt from the position points differ from them by the lifted equalities' ~1e-9 residual times 1/Δτ^l, more
    # than 1e-5 relative in the snap of a piece with knot steps of 0.05-0.06 s. A margin of 1e-6 left that excess to
    # a common time stretch, which breaks a constrained start's jerk continuity: a horizon step rejected by the
    # verifier and the drone stopped at a waypoint in 3 of 18 random walks (seeds 0-5, 20-100 waypoints), none with
    # 5e-5 (docs/benchmarks.md); it costs 5e-5 of a trajectory's duration at most
    derivative_margin: float = 5e-5
    ipopt_tol: float = 1e-8
    max_iter: int = 3000
    mu_strategy: str = "adaptive"  # IPOPT barrier update
    mu_init: float = 0.1  # IPOPT initial barrier parameter (smaller suits a start close to the optimum)
    corridor_shape: str = "prism"  # "prism": inscribed n_corr-gon (4.54), linear; "cylinder": exact, quadratic
    lifted: bool = True  # solve the lifted form (derivative control points as auxiliary variables)


@dataclass
class SubProblem:
    """Numerical data of one stop(or constrained)-to-stop sub-plan."""

    waypoints: np.ndarray  # (N+1, 3)
    gamma1: np.ndarray  # (3, L+1) start state Γ_1
    speeds: np.ndarray  # (N,) ν_i
    corridor_radii: np.ndarray  # (N,)
    sphere_radii: np.ndarray  # (N+1,) radius of each waypoint (0 unless sphere)
    max_acceleration: float
    max_jerk: float
    max_snap: float
    eps_corr: float = 1e-3
    corridor_rows: tuple | None = None  # per leg: (Λ, λ) replacing the leg's prism (4.57), or None (a splice)


@dataclass
class SolveOutcome:
    x: np.ndarray
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    max_violation: float  # of the NLP's own constraints at x (<= 0 means satisfied with its margins)
    geometric_violation: float = 0.0  # corridor and sphere rows only


class MinTimeNLP:
    """Problem (4.49) for one structure; ``solve`` takes the numbers of a SubProblem and a start point."""

    def __init__(self, layout: PieceLayout, settings: NLPSettings):
        self.layout = layout
        self.settings = settings
        self._lock = threading.Lock()  # a CasADi solver object must not run two solves at once
        t_build = time.perf_counter()
        self._build()
        self.build_time_s = time.perf_counter() - t_build

    # -- parameters -----------------------------------------------------------------------------------------------
    def _param_layout(self):
        lay, s = self.layout, self.settings
        N, L = lay.N, lay.L
        nrow = s.n_corr + 2
        sizes = [("W", 3 * (N + 1)), ("G", 3 * (L + 1)), ("nu", N), ("r", N + 1), ("lim", 3),
                 ("Lam", N * nrow * 3), ("lam", N * nrow), ("E", 6 * N), ("rc", N)]
        offsets, off = {}, 0
        for name, size in sizes:
            offsets[name] = (off, off + size)
            off += size
        return offsets, off

    def parameters(self, sub: SubProblem) -> np.ndarray:
        lay, s = self.layout, self.settings
        offsets, total = self._param_layout()
        p = np.zeros(total)

        def put(name, values):
            a, b = offsets[name]
            p[a:b] = np.asarray(values, dtype=float).ravel(order="F")

        W = np.asarray(sub.waypoints, dtype=float).T  # (3, N+1)
        put("W", W)
        put("G", sub.gamma1)
        put("nu", sub.speeds)
        put("r", sub.sphere_radii)
        put("lim", [sub.max_acceleration, sub.max_jerk, sub.max_snap])
        Lams, lams = [], []
        for i in range(lay.N):
            rows = sub.corridor_rows[i] if sub.corridor_rows is not None else None
            Lam, lam = rows if rows is not None else corridor_inequalities(W[:, i], W[:, i + 1], sub.corridor_radii[i],
                                                                           s.n_corr, sub.eps_corr)
            Lams.append(Lam.ravel(order="F"))
            lams.append(lam)
        put("Lam", np.concatenate(Lams))
        put("lam", np.concatenate(lams))
        basis = []
        for i in range(lay.N):
            u = (W[:, i + 1] - W[:, i]) / np.linalg.norm(W[:, i + 1] - W[:, i])
            basis += list(lateral_basis(u))
        put("E", np.stack(basis, axis=1))
        put("rc", sub.corridor_radii)
        return p

    # -- symbolic problem -----------------------------------------------------------------------------------------
    def _constraints(self, X, pieces, ders, W, nu, rad, lim, Lam_all, lam_all, E, rc):
        """Inequalities of (4.49) on the given (symbolic) position and derivative control points."""
        lay, s = self.layout, self.settings
        nrow = s.n_corr + 2
        g, ubg, kinds = [], [], []
        # Which control points depend on the decision variables: one Jacobian-sparsity pass instead of one
        # depends_on per column (that was the quadratic part of the build on long plans).
        cols = [(i, 0, j) for i, P in enumerate(pieces) for j in range(P.shape[1])]
        cols += [(i, l, j) for i in range(len(pieces)) for l in range(1, min(lay.k, 4) + 1)
                 for j in range(ders[i][l - 1].shape[1])]
        exprs = [pieces[i][:, j] if l == 0 else ders[i][l - 1][:, j] for i, l, j in cols]
        rows = set(ca.jacobian_sparsity(ca.vertcat(*exprs), X).get_triplet()[0])
        varies = {c: any(3 * r + q in rows for q in range(3)) for r, c in enumerate(cols)}
        for i, P in enumerate(pieces):
            Lam = ca.reshape(Lam_all[i * nrow * 3:(i + 1) * nrow * 3], nrow, 3)
            lam = lam_all[i * nrow:(i + 1) * nrow]
            tighten = ca.DM.ones(nrow, 1) * s.corridor_margin  # longitudinal too: ε_corr > margin keeps 180° turns feasible
            for j in range(P.shape[1]):
                col = P[:, j]
                if not varies[(i, 0, j)]:
                    continue  # a waypoint: always inside its corridor
                if s.corridor_shape == "prism":
                    g.append(ca.mtimes(Lam, col) - lam + tighten)
                    ubg += [0.0] * nrow
                    kinds += [f"corridor:{i + 1}"] * nrow
                else:  # exact cylinder: longitudinal rows of (4.57) and one convex quadratic lateral row
                    g.append(ca.mtimes(Lam[:2, :], col) - lam[:2] + tighten[:2])
                    rel = col - W[:, i]
                    lat = ca.vertcat(ca.dot(E[:, 2 * i], rel), ca.dot(E[:, 2 * i + 1], rel))
                    r_eff = rc[i] - s.corridor_margin
                    g.append((ca.dot(lat, lat) - r_eff * r_eff) / (2.0 * rc[i]))  # ≈ metres, like the prism rows
                    ubg += [0.0] * 3
                    kinds += [f"corridor:{i + 1}"] * 3
            if lay.end_types[i] == "sphere":
                r_eff = rad[i + 1] - s.sphere_margin
                diff = P[:, -1] - W[:, i + 1]
                g.append((ca.dot(diff, diff) - r_eff * r_eff) / (2.0 * rad[i + 1]))  # ≈ metres
                ubg.append(0.0)
                kinds.append(f"sphere:{i + 1}")
            bounds = [nu[i], lim[0], lim[1], lim[2]]
            continues = lay.end_types[i] != "stop"
            for l in range(1, min(lay.k, 4) + 1):
                Dl = ders[i][l - 1]
                scale = 1.0 / (bounds[l - 1] * bounds[l - 1])
                for j in range(Dl.shape[1]):
                    if l <= lay.L and j == 0:
                        # p^(l)_{i,0} = Γ_i column l: fixed (start), zero (stop) or the previous piece's last
                        # l-th derivative point, already bounded there. Bounding the same value twice makes
                        # the active constraints linearly dependent (LICQ fails) and IPOPT crawls.
                        continue
                    if l <= lay.L and j == Dl.shape[1] - 1:
                        if not continues:
                            continue  # zero at a stop end
                        if l == 1:  # shared with the next piece: the tighter of the two speed bounds
                            scale = 1.0 / (ca.fmin(nu[i], nu[i + 1]) ** 2)
                    col = Dl[:, j]
                    if not varies[(i, l, j)]:
                        continue
                    g.append(ca.dot(col, col) * scale)
                    ubg.append((1.0 - s.derivative_margin) ** 2)
                    kinds.append(f"{DERIVATIVE_NAMES[l - 1]}:{i + 1}")
                    scale = 1.0 / (bounds[l - 1] * bounds[l - 1])
        return g, ubg, kinds

    def _build(self):
        lay, s = self.layout, self.settings
        N, L, k, n = lay.N, lay.L, lay.k, lay.n
        offsets, total = self._param_layout()
        X = ca.SX.sym("x", lay.n_variables())
        Pm = ca.SX.sym("p", total)

        def par(name):
            a, b = offsets[name]
            return Pm[a:b]

        W = ca.reshape(par("W"), 3, N + 1)
        G = ca.reshape(par("G"), 3, L + 1)
        nu, rad, lim = par("nu"), par("r"), par("lim")
        Lam_all, lam_all = par("Lam"), par("lam")
        E, rc = ca.reshape(par("E"), 3, 2 * N), par("rc")

        # Compact form (the thesis' (4.48)): the reference for checking any point and for the output.
        dtaus, reduced = unpack(lay, X)
        pieces = reconstruct(lay, dtaus, reduced, W, G)
        ders = [[derivative_control_points(P, dtaus[i], k, l) for l in range(1, k + 1)] for i, P in enumerate(pieces)]
        g, ubg, kinds = self._constraints(X, pieces, ders, W, nu, rad, lim, Lam_all, lam_all, E, rc)
        self.ubg_compact = np.array(ubg, dtype=float)
        self.kinds = kinds
        self.g_function = ca.Function("g", [X, Pm], [ca.vertcat(*g)])
        self.pieces_function = ca.Function("pieces", [X, Pm], pieces)
        self.n_compact = lay.n_variables()
        n_steps_total = N * lay.n_steps
        cost = ca.sum1(ca.vertcat(*dtaus))

        if not s.lifted:
            self._nlp = {"x": X, "p": Pm, "f": cost, "g": ca.vertcat(*g)}
            self.lbg = np.full(len(ubg), -np.inf)
            self.ubg = self.ubg_compact
            self.n_lifted = 0
        else:
            # Lifted form: the derivative control points P^(l)_i are extra variables tied by the bilinear
            # equalities (k−l+1)^{-1}(τ_{j+k+1} − τ_{j+l}) p^(l)_j = p^(l−1)_{j+1} − p^(l−1)_j ((4.13) multiplied
            # out), and Γ_{i+1} is read from them. Same feasible set and optimum as the compact form, but every
            # constraint is a low-degree polynomial (no 1/Δτ), which IPOPT handles far better (cf. multiple shooting).
            lifted, eqs = [], []
            pieces_l, ders_l = [], []
            gamma = G
            for i, end_type in enumerate(lay.end_types):
                start = start_control_points(gamma, dtaus[i], k, L)
                cols = [start[:, c] for c in range(L + 1)] + [reduced[i][:, c] for c in range(reduced[i].shape[1])]
                cols += fixed_end(end_type, W[:, i + 1], L, None)
                P = ca.horzcat(*cols)
                steps = [dtaus[i][q] for q in range(lay.n_steps)]
                cum = _cumulative(steps)
                prev, dl = P, []
                for l in range(1, k + 1):
                    V = ca.SX.sym(f"d{i}_{l}", 3, n + 1 - l)
                    lifted.append(ca.vec(V))
                    for j in range(n + 1 - l):
                        width = _window(cum, max(0, j + l - k), min(n - k, j)) / (k - l + 1)
                        eqs.append(V[:, j] * width - (prev[:, j + 1] - prev[:, j]))
                    dl.append(V)
                    prev = V
                pieces_l.append(P)
                ders_l.append(dl)
                gamma = ca.horzcat(P[:, n], *[dl[l - 1][:, n - l] for l in range(1, L + 1)])
            Z = ca.vertcat(*lifted)
            XZ = ca.vertcat(X, Z)
            gl, ubl, _ = self._constraints(XZ, pieces_l, ders_l, W, nu, rad, lim, Lam_all, lam_all, E, rc)
            E = ca.vertcat(*eqs)
            self._nlp = {"x": XZ, "p": Pm, "f": cost, "g": ca.vertcat(E, *gl)}
            self.lbg = np.concatenate((np.zeros(E.numel()), np.full(len(ubl), -np.inf)))
            self.ubg = np.concatenate((np.zeros(E.numel()), np.array(ubl, dtype=float)))
            self.n_lifted = Z.numel()
            # Lifted values of a compact point: its derivative control points, in the order of Z.
            self._lift_function = ca.Function("lift", [X, Pm], [ca.vertcat(*[ca.vec(D) for dl in ders for D in dl])])
        self.lbx = np.full(self.n_compact + self.n_lifted, -np.inf)
        self.ubx = np.full(self.n_compact + self.n_lifted, np.inf)
        self.lbx[:n_steps_total] = s.dtau_min
        self._solvers = {}

    def _solver(self, timeout_s: float):
        key = round(float(timeout_s), 3)
        with self._lock:
            return self._solver_locked(key, timeout_s)

    def _solver_locked(self, key, timeout_s: float):
        if key not in self._solvers:
            opts = {
                "ipopt.print_level": 0,
                "ipopt.sb": "yes",
                "print_time": False,
                "ipopt.tol": self.settings.ipopt_tol,
                "ipopt.constr_viol_tol": 1e-9,
                "ipopt.max_iter": self.settings.max_iter,
                "ipopt.max_wall_time": float(timeout_s),
                "ipopt.mu_strategy": self.settings.mu_strategy,
                "ipopt.mu_init": self.settings.mu_init,
                # MUMPS without its two scalings: 10-17 % less CPU per horizon step, the same iterations and no more
                # fallback steps on the random walks, durations within 0.13 % (docs/benchmarks.md)
                "ipopt.mumps_scaling": 0,
                "ipopt.mumps_permuting_scaling": 0,
                "error_on_fail": False,
            }
            self._solvers[key] = ca.nlpsol("min_time", "ipopt", self._nlp, opts)
        return self._solvers[key]

    def violation(self, x, p) -> float:
        """Largest violation of the compact NLP's constraints at the compact point x (≤ 0: feasible with margins)."""
        x = np.asarray(x, dtype=float)[:self.n_compact]
        gv = np.asarray(self.g_function(x, p)).ravel()
        ns = self.layout.N * self.layout.n_steps
        v = float(np.max(self.settings.dtau_min - x[:ns]))
        if gv.size:
            v = max(v, float(np.max(gv - self.ubg_compact)))
        return v

    def geometric_violation(self, x, p) -> float:
        """Largest violation of the corridor and sphere rows only (a time stretch cannot repair those)."""
        x = np.asarray(x, dtype=float)[:self.n_compact]
        gv = np.asarray(self.g_function(x, p)).ravel() - self.ubg_compact
        mask = np.array([k.startswith(("corridor", "sphere")) for k in self.kinds], dtype=bool)
        return float(np.max(gv[mask])) if mask.any() else -np.inf

    def solve(self, sub: SubProblem, x0: np.ndarray, timeout_s: float = 10.0) -> SolveOutcome:
        """IPOPT from the compact point x0; returns the compact part of the solution."""
        p = self.parameters(sub)
        solver = self._solver(timeout_s)
        x0 = np.asarray(x0, dtype=float)
        if self.n_lifted:
            x0 = np.concatenate((x0, np.asarray(self._lift_function(x0, p)).ravel()))
        with self._lock:
            t0 = time.perf_counter()
            res = solver(x0=x0, p=p, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
            elapsed = time.perf_counter() - t0
            stats = dict(solver.stats())
        x = np.asarray(res["x"]).ravel()[:self.n_compact]
        return SolveOutcome(x=x, success=bool(stats.get("success", False)), status=str(stats.get("return_status")),
                            iterations=int(stats.get("iter_count", -1)), solve_time_s=elapsed,
                            max_violation=self.violation(x, p), geometric_violation=self.geometric_violation(x, p))

    def control_points(self, sub: SubProblem, x) -> list[np.ndarray]:
        """Full control points of every piece at x (the same reconstruction as inside the NLP)."""
        out = self.pieces_function(x, self.parameters(sub))
        if not isinstance(out, (list, tuple)):
            out = [out]
        return [np.asarray(P) for P in out]


_CACHE: dict = {}
_CACHE_LOCK = threading.Lock()


def get_nlp(layout: PieceLayout, settings: NLPSettings) -> MinTimeNLP:
    """The cached NLP for this structure (built on first use)."""
    key = (layout, settings)
    with _CACHE_LOCK:
        nlp = _CACHE.get(key)
    if nlp is None:
        nlp = MinTimeNLP(layout, settings)
        with _CACHE_LOCK:
            _CACHE.setdefault(key, nlp)
    return nlp
