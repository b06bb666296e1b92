"""One solve of (4.49) on a window of legs: feasible initial guess, IPOPT, acceptance (used whole or by the horizon)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..flightplan.prepared import Limits
from .initialization import rest_to_rest_pieces, smooth_nonuniform, time_scale_factor
from .min_time import SubProblem, get_nlp
from .options import BSplineOptions
from .piecewise import PieceLayout, pack, reduce_pieces

# The NLP keeps a margin of 1e-6 m on the corridor and sphere constraints and 5e-5 relative on the derivative bounds
# (1e-4 on their squared form); a returned point is accepted if the compact reconstruction violates the tightened
# constraints by less than this (the lifted equalities are solved to ~1e-9, which moves the rebuilt points
# slightly), so it is still strictly inside the true constraints. The independent verifier has the last word.
ACCEPT_VIOLATION = 5e-7
# Largest excess on the (squared, normalised) derivative rows repaired by a time stretch (c − 1 ≈ 1e-3 at most).
DERIVATIVE_REPAIR = 1e-3


@dataclass
class WindowResult:
    pieces: list  # full control points (3, n+1) per leg
    dtaus: list  # knot steps per leg
    solved: bool  # True: IPOPT's point was accepted; False: the feasible initial guess is returned
    status: str
    iterations: int
    solve_time_s: float
    build_time_s: float = 0.0
    initialization: str = "bob"
    initial_duration: float = 0.0
    notes: list = field(default_factory=list)

    @property
    def duration(self) -> float:
        return float(sum(np.sum(d) for d in self.dtaus))


def derivative_bounds(sub: SubProblem, i: int):
    return (float(sub.speeds[i]), sub.max_acceleration, sub.max_jerk, sub.max_snap)


def rescale_into_bounds(layout: PieceLayout, sub: SubProblem, pieces, dtaus, headroom: float = 1e-9):
    """Common time stretch c ≥ 1 of the whole window: removes any residual derivative excess without changing the
    path, the continuity or the reconstruction (scaling every Δτ by c scales the l-th derivative by c^−l)."""
    c = max(time_scale_factor(P, d, layout.k, derivative_bounds(sub, i), headroom)
            for i, (P, d) in enumerate(zip(pieces, dtaus)))
    return [d * c for d in dtaus], c


def solve_window(layout: PieceLayout, sub: SubProblem, options: BSplineOptions, guess=None) -> WindowResult:
    """Solve (4.49) for this window. ``guess`` = (pieces, dtaus) feasible start (default: rest-to-rest BOB pieces,
    or method 8 if asked and it succeeds). Never raises for consistent input: returns the guess if IPOPT fails."""
    nlp = get_nlp(layout, options.nlp_settings())
    p = nlp.parameters(sub)
    notes = []
    init_name = "given"
    rest_guess = None
    if guess is None:
        init_name = "bob"
        guess = rest_guess = rest_to_rest_pieces(sub.waypoints, sub.speeds, _Limits(sub), layout)
        if options.initialization == "smooth" and layout.start_type == "stop":
            try:
                sm = smooth_nonuniform(layout, sub.waypoints, sub.gamma1, sub.speeds, sub.corridor_radii,
                                       sub.sphere_radii, _Limits(sub), options.n_corr, sub.eps_corr,
                                       timeout_s=options.timeout_s, dtau_min=options.dtau_min)
            except (RuntimeError, ValueError) as exc:  # CasADi reports numerical trouble as RuntimeError
                sm = None
                notes.append(f"method 8 initialization failed: {exc}")
            if sm is not None:
                x_sm = pack(layout, sm[1], reduce_pieces(layout, sm[0]))
                if nlp.violation(x_sm, p) <= 0.0:
                    guess, init_name = sm, "smooth"
                else:
                    notes.append("method 8 initial guess infeasible after reconstruction: BOB used")
            else:
                notes.append("method 8 initialization did not converge: BOB used")
    pieces0, dtaus0 = guess
    x0 = pack(layout, dtaus0, reduce_pieces(layout, pieces0))
    v0 = nlp.violation(x0, p)
    if v0 > 0.0:
        notes.append(f"initial guess violates the NLP constraints by {v0:.3g}")
    out = nlp.solve(sub, x0, options.timeout_s)
    init_T = float(sum(np.sum(d) for d in dtaus0))
    # A point IPOPT did not certify (failure, time-out) is not used even if feasible: the fallback is returned.
    # Derivative rows may be violated slightly more: with knot steps near Δτ_min the lifted equalities' ~1e-9
    # residual is amplified by 1/Δτ^l in the rebuilt snap; the common time stretch below removes that exactly.
    ns = layout.N * layout.n_steps
    accepted = (out.success and bool(np.all(np.isfinite(out.x))) and out.geometric_violation <= ACCEPT_VIOLATION
                and out.max_violation <= DERIVATIVE_REPAIR and float(np.min(out.x[:ns])) >= 0.5 * options.dtau_min)
    if accepted:
        pieces = nlp.control_points(sub, out.x)
        dtaus = [np.asarray(out.x[i * layout.n_steps:(i + 1) * layout.n_steps]) for i in range(layout.N)]
        dtaus, _ = rescale_into_bounds(layout, sub, pieces, dtaus)
        if sum(np.sum(d) for d in dtaus) > init_T and v0 <= 0.0:
            accepted = False  # never worse than the feasible start
            notes.append("solver point slower than the initial guess")
    if not accepted:
        notes.append(f"solver point rejected ({out.status}, violation {out.max_violation:.3g})")
        if rest_guess is not None:  # whole sub-plan: the time-scaled rest-to-rest trajectory is the fallback
            pieces0, dtaus0 = rest_guess
        return WindowResult(list(pieces0), list(dtaus0), False, out.status, out.iterations, out.solve_time_s,
                            nlp.build_time_s, init_name, init_T, notes)
    return WindowResult(pieces, dtaus, True, out.status, out.iterations, out.solve_time_s, nlp.build_time_s,
                        init_name, init_T, notes)


def _Limits(sub: SubProblem) -> Limits:
    return Limits(sub.max_acceleration, sub.max_jerk, sub.max_snap)
