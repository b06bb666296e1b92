"""Upper level: the durations (thesis (3.47)–(3.49), variant (3.42)–(3.44)), by SQP [Fletcher].

min_Δt J(Δt) s.t. Δt ≥ ε and the checkpoint constraints g(Δt) ≤ 0 (``checkpoints``), where J = Σ Δt_i (3.47) for
the retained method and J = J_C(Δt, C*(Δt)) (3.42) for the contouring variant.

Gradients: dg/dΔt from the lower level's KKT sensitivities (implicit function theorem on the QP optimality
conditions with its active set fixed), dJ_C*/dΔt by the envelope theorem. Chosen over finite differences because
they cost one extra back-substitution with the already factorised KKT matrix per duration instead of N extra QP
solves, and are exact where the active set does not change (finite differences straddle active-set changes and
need a step tuned to the QP tolerance).

Each iteration solves, with qpOASES (active set, through CasADi), the ℓ∞-elastic QP in the relative step y (Δt ← Δt (1 + y)):
    min ∇J·D y / F + ½ y D B D y / F + M t   s.t.  g + ∇g D y ≤ t, t ≥ 0, −ρ ≤ y ≤ ρ, Δt (1 + y) ≥ ε,
with B a damped-BFGS (Powell) Lagrangian Hessian, ρ a trust radius and F = J(Δt_0) a scale. The step is accepted
by a backtracking line search on the merit J/F + μ max(0, max g); a trial point where the lower level fails counts
as infinitely bad (the step is halved), which is how an infeasible or failed lower level is handled. Limits:
``max_iterations`` and ``timeout_s``; the best feasible iterate is kept.
"""
from __future__ import annotations

import contextlib
import os
import sys
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import osqp
import scipy.sparse as sp

from .checkpoints import CheckpointConstraints
from .lower_level import LowerLevel, LowerLevelError, LowerSolution


@dataclass
class SQPResult:
    dt: np.ndarray
    solution: LowerSolution | None
    iterations: int
    converged: bool
    feasible: bool  # every checkpoint constraint holds (max g ≤ 0)
    status: str
    objective: float
    max_violation: float
    lower_solves: int = 0
    osqp_calls: int = 0
    history: list = field(default_factory=list)  # (objective, max violation) per accepted iterate


class _Evaluator:
    def __init__(self, lower: LowerLevel, cons: CheckpointConstraints, variant: str):
        self.lower, self.cons, self.variant = lower, cons, variant
        self.solves = 0
        self.osqp = 0

    def point(self, dt, jac: bool):
        """(lower solution, checkpoint values, J, ∇J); the Jacobians only with ``jac`` (reusing the last solve)."""
        last = getattr(self, "_last", None)
        if last is not None and np.array_equal(last[0], dt):
            sol = last[1]
        else:
            sol = self.lower.solve(dt)
            self.solves += 1
            self.osqp += sol.osqp_calls
            self._last = (np.array(dt, dtype=float), sol)
        n = self.lower.n
        C = sol.coefficients(n)
        dC = None
        if jac:
            dC = self.lower.sensitivity(sol).reshape(self.lower.N, 3, n + 1, self.lower.N)
        vals = self.cons.evaluate(C, dt, dC)
        if self.variant == "min_jerk":
            f, gf = float(np.sum(dt)), np.ones_like(dt)
        else:
            f = sol.cost
            gf = self.lower.cost_gradient(sol) if jac else None
        return sol, vals, f, gf


_QP_CACHE: dict = {}
NEAR_FEASIBLE = 1e-4  # log-excess (0.01 %) accepted at convergence, then removed by a common stretch
TOL_GAIN = 2e-5  # relative objective decrease predicted by the sub-problem below which the SQP stops


@contextlib.contextmanager
def _quiet_stdout():
    """qpOASES prints its copyright banner on C stdout when a solver is created: silence that fd meanwhile."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _qp_solver(N: int, m: int):
    """qpOASES (dense online active set, through CasADi) for the small SQP sub-problem: N + 1 variables, one row
    per checkpoint constraint near activity; exact active sets and multipliers (OSQP, first order, stalls on these
    nearly parallel rows, and CasADi's HiGHS interface returned unusable points on some of them)."""
    key = (N, m)
    if key not in _QP_CACHE:
        with _quiet_stdout():
            solver = ca.conic("sqp_step", "qpoases", {"h": ca.Sparsity.dense(N + 1, N + 1),
                                                      "a": ca.Sparsity.dense(m, N + 1)},
                              {"printLevel": "none", "error_on_fail": False})
        _QP_CACHE[key] = [solver, False]
    return _QP_CACHE[key]


def _qp_step(gs, B, g, Js, rho, smin, F, M):
    """ℓ∞-elastic SQP sub-problem in y = Δ log Δt: returns (y, elastic slack, constraint multipliers)."""
    N, m = gs.size, g.size
    H = np.zeros((N + 1, N + 1))
    H[:N, :N] = 0.5 * (B + B.T) / F
    H[N, N] = 1e-6  # the elastic slack has no curvature; a tiny one keeps H positive definite
    A = np.hstack([Js, -np.ones((m, 1))])
    gq = np.concatenate([gs / F, [M]])
    lbx = np.concatenate([np.maximum(smin, -rho), [0.0]])
    ubx = np.concatenate([np.full(N, rho), [np.inf]])
    x = lam = None
    entry = _qp_solver(N, m)
    solver = entry[0]
    try:
        if entry[1]:
            res = solver(h=H, g=gq, a=A, lba=-np.inf * np.ones(m), uba=-g, lbx=lbx, ubx=ubx)
        else:  # the first call creates the qpOASES object, which prints its banner
            with _quiet_stdout():
                res = solver(h=H, g=gq, a=A, lba=-np.inf * np.ones(m), uba=-g, lbx=lbx, ubx=ubx)
            entry[1] = True
        if solver.stats().get("success", False):
            x, lam = np.asarray(res["x"]).ravel(), np.asarray(res["lam_a"]).ravel()
    except RuntimeError:
        pass
    if x is None or not np.all(np.isfinite(x)):
        # qpOASES failed: OSQP, slower, as a second opinion.
        prob = osqp.OSQP()
        AA = sp.vstack([sp.csc_matrix(A), sp.eye(N + 1)], format="csc")
        prob.setup(sp.triu(sp.csc_matrix(H)).tocsc(), gq, AA, np.concatenate([np.full(m, -np.inf), lbx]),
                   np.concatenate([-g, ubx]), verbose=False, eps_abs=1e-8, eps_rel=1e-8, max_iter=20000,
                   polishing=True)
        r = prob.solve(raise_error=False)
        if r.x is None or "solved" not in str(r.info.status).lower() or not np.all(np.isfinite(r.x)):
            return None, None, None
        x, lam = r.x, r.y[:m]
    return x[:N], max(0.0, float(x[N])), np.maximum(lam, 0.0)


def _trust_region_step(gs, B, vals, Js, rho, dt, eps_dt, F, mu_pen):
    """The ℓ∞-elastic QP step within the trust radius ρ: (y, elastic slack t, multipliers λ of every row) or
    (None, …) if the sub-problem fails. Rows far from active cannot become active within the trust region (an
    r-th derivative changes by at most e^(rρ)); leaving them out keeps the sub-problem well conditioned (at a stop
    ‖q‖ ≈ 0 and g ≈ log EPS has a huge, meaningless gradient)."""
    near = vals.g > -(4.0 * rho + 1.0)
    y, t, lam_near = _qp_step(gs, B, vals.g[near], Js[near], rho, np.log(eps_dt / dt), F, max(10.0, 10.0 * mu_pen))
    lam = np.zeros(vals.g.size)
    if y is not None:
        lam[near] = lam_near
    return y, t, lam


def _line_search(ev, dt, y, eps_dt, f, viol, phi0, slope, merit, tol_feasibility):
    """Backtracking on the merit J/F + μ max(0, max g) from Δt along the log step y: the accepted
    (trial, solution, values, J, ∇J), or None. A trial where the lower level fails halves the step."""
    alpha = 1.0
    while alpha >= 1e-3:
        trial = np.maximum(dt * np.exp(alpha * y), eps_dt)
        try:
            tsol, tvals, tf, tgf = ev.point(trial, False)  # the Jacobian only once accepted
        except LowerLevelError:
            alpha *= 0.5
            continue
        tv = tvals.max_violation
        # Armijo on the merit, or (against the Maratos effect near the solution) any decrease of J that
        # stays within NEAR_FEASIBLE of the bounds, which the final stretch removes.
        if merit(tf, tv) <= phi0 + 1e-4 * alpha * min(slope, 0.0) or \
                (tv <= max(tol_feasibility, min(viol, NEAR_FEASIBLE)) and tf <= f):
            tsol, tvals, tf, tgf = ev.point(trial, True)
            return (trial, tsol, tvals, tf, tgf), alpha
        alpha *= 0.5
    return None, alpha


def _bfgs_update(B, s_k, y_k):
    """Damped BFGS (Powell): B stays positive definite whatever the curvature s_k·y_k."""
    Bs = B @ s_k
    sBs = float(s_k @ Bs)
    if sBs <= 1e-300:
        return B
    sy = float(s_k @ y_k)
    theta = 1.0 if sy >= 0.2 * sBs else 0.8 * sBs / (sBs - sy)
    r = theta * y_k + (1.0 - theta) * Bs
    sr = float(s_k @ r)
    if sr <= 1e-300:
        return B
    return B - np.outer(Bs, Bs) / sBs + np.outer(r, r) / sr


def solve_durations(lower: LowerLevel, cons: CheckpointConstraints, dt0, variant: str = "min_jerk",
                    eps_dt: float = 0.05, max_iterations: int = 100, timeout_s: float = 10.0,
                    tol_feasibility: float = 1e-7, tol_step: float = 1e-6) -> SQPResult:
    """SQP in s = log Δt (keeps Δt > 0 and makes the stretched constraints linear); see the module docstring:
    each iteration a trust-region QP step (``_trust_region_step``), a line search (``_line_search``) and a
    damped BFGS update of the Lagrangian Hessian (``_bfgs_update``)."""
    t_end = time.perf_counter() + timeout_s
    ev = _Evaluator(lower, cons, variant)
    eps_dt = np.asarray(eps_dt, dtype=float)  # scalar or per piece
    dt = np.maximum(np.asarray(dt0, dtype=float), eps_dt)
    try:
        sol, vals, f, gf = ev.point(dt, True)
    except LowerLevelError as exc:
        return SQPResult(dt, None, 0, False, False, f"lower level failed at the initial guess: {exc}", np.nan,
                         np.inf, ev.solves, ev.osqp)
    F = max(abs(f), 1e-9)
    # Hessian of J in log Δt: diag(Δt) for J = Σ Δt (exact at the start); |∂J/∂s| as a guess otherwise.
    B = np.diag(np.maximum(np.abs(gf * dt), 1e-6 * F))
    mu_pen, rho = 1.0, 1.0
    best, history = None, []
    status, converged, it = "iteration limit", False, 0

    def merit(f_, viol_):
        return f_ / F + mu_pen * viol_

    for it in range(1, max_iterations + 1):
        viol = vals.max_violation
        history.append((f, viol))
        if viol <= tol_feasibility and (best is None or f < best[2]):
            best = (dt.copy(), sol, f, vals)
        if time.perf_counter() > t_end:
            status = "time limit"
            break
        gs, Js = gf * dt, vals.jac * dt[None, :]
        y, t, lam = _trust_region_step(gs, B, vals, Js, rho, dt, eps_dt, F, mu_pen)
        if y is None:
            # The QP solvers' failures here (qpOASES, then OSQP) are numerical, a poorly conditioned elastic QP far
            # from the solution: a smaller trust region is a better-conditioned QP (found on a 50-waypoint walk's
            # constrained-start windows)
            rho *= 0.25
            if rho < 1e-6:
                status = "QP sub-problem failed"
                break
            continue
        # Converged: a negligible step, or a negligible predicted gain on a (nearly) feasible point (there the
        # line search would only chase rounding, the Maratos effect of a linear objective).
        if np.max(np.abs(y)) <= tol_step or (abs(gs @ y) / F <= TOL_GAIN and viol <= NEAR_FEASIBLE and t == 0.0):
            # A residual this small is removed by the final common stretch (time_scale_until_feasible).
            converged = viol <= NEAR_FEASIBLE
            status = "converged" if converged else "stationary point of the infeasibility"
            break
        mu_pen = max(mu_pen, 1.1 * float(np.sum(lam)) + 1e-3)
        slope = gs @ y / F + mu_pen * (t - viol)
        accepted, alpha = _line_search(ev, dt, y, eps_dt, f, viol, merit(f, viol), slope, merit, tol_feasibility)
        if accepted is None:
            if viol <= NEAR_FEASIBLE and abs(gs @ y) / F <= 1e-4:
                converged, status = True, "converged (line search stalled within 1e-4 of the optimum)"
                break
            rho *= 0.25
            if rho < 1e-6:
                status = "line search failed"
                break
            continue
        trial, tsol, tvals, tf, tgf = accepted
        # BFGS on the Lagrangian gradient in log Δt, λ of the QP rescaled by F.
        lam_true = lam * F
        s_k = np.log(trial) - np.log(dt)
        y_k = (tgf * trial + (tvals.jac * trial[None, :]).T @ lam_true) - (gs + Js.T @ lam_true)
        B = _bfgs_update(B, s_k, y_k)
        rho = min(1.0, rho * 2.0) if alpha == 1.0 else rho
        dt, sol, vals, f, gf = trial, tsol, tvals, tf, tgf
    else:
        it = max_iterations
    viol = vals.max_violation
    if (viol <= tol_feasibility or converged) and (best is None or f <= best[2] or best[3].max_violation > 0):
        best = (dt.copy(), sol, f, vals)
    if best is not None:
        bdt, bsol, bf, bvals = best
        return SQPResult(bdt, bsol, it, converged, True, status, bf, bvals.max_violation, ev.solves, ev.osqp,
                         history)
    return SQPResult(dt, sol, it, False, False, status, f, viol, ev.solves, ev.osqp, history)


def time_scale_until_feasible(lower: LowerLevel, cons: CheckpointConstraints, dt, max_rounds: int = 30):
    """Stretch all durations by a common factor c ≥ 1 until every checkpoint constraint holds (g ≤ 0).

    For the minimum-jerk QP a common factor leaves the normalised coefficients unchanged and divides the r-th
    derivative by c^r, so c = exp(max g) is enough (g = log of the relative excess); with drag, wind or the
    contouring cost the loop re-checks. Returns (dt, solution, values) or None."""
    dt = np.asarray(dt, dtype=float).copy()
    for _ in range(max_rounds):
        try:
            sol = lower.solve(dt)
        except LowerLevelError:
            dt *= 1.05
            continue
        vals = cons.evaluate(sol.coefficients(lower.n), dt)
        if vals.max_violation <= 0.0:
            return dt, sol, vals
        # At least 0.1 % per round: a residual that stretching barely reduces must not take many solves.
        dt *= max(np.exp(vals.max_violation) * (1.0 + 1e-9), 1.0 + 1e-3 if _ > 2 else 1.0)
    return None
