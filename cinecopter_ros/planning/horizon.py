"""Waypoint horizon for B-splines (thesis §3.7.3 applied to ch. 4, §4.5.5): solve N_w legs at a time.

Each step solves (4.49) on legs s … s+N_w−1 with the last waypoint of the window forced to *stop*, keeps the first
piece, and restarts from a *constrained* waypoint at the end state Γ of the kept piece. The next step starts from
the previous solution's remaining pieces plus a rest-to-rest piece for the new leg (§3.7.3): that guess is feasible
(the previous window ended at rest), so a step whose solver fails keeps it and the horizon never gets stuck.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..flightplan.prepared import Limits
from .initialization import rest_to_rest_piece
from .min_time import SubProblem
from .options import BSplineOptions
from .piecewise import PieceLayout, end_derivatives
from .window import WindowResult, solve_window


@dataclass
class HorizonResult:
    pieces: list
    dtaus: list
    steps: list = field(default_factory=list)  # WindowResult per step

    @property
    def all_solved(self) -> bool:
        return all(s.solved for s in self.steps)


def solve_with_horizon(sub: SubProblem, types: tuple, options: BSplineOptions) -> HorizonResult:
    """Receding waypoint horizon over a stop-to-stop sub-plan; ``types`` are the types of waypoints 1..N."""
    N = len(types)
    Nw = options.horizon
    k, n, L = options.degree, options.n, options.continuity
    lim = Limits(sub.max_acceleration, sub.max_jerk, sub.max_snap)
    W = np.asarray(sub.waypoints, dtype=float)
    kept_P, kept_d, steps = [], [], []
    gamma, start_type, carry = sub.gamma1, "stop", None
    s = 0
    while True:
        m = min(Nw, N - s)
        last = s + m == N
        wtypes = tuple(types[s:s + m - 1]) + ("stop",)
        layout = PieceLayout(start_type, wtypes, k, n, L)
        window = SubProblem(W[s:s + m + 1], gamma, sub.speeds[s:s + m], sub.corridor_radii[s:s + m],
                            sub.sphere_radii[s:s + m + 1], sub.max_acceleration, sub.max_jerk, sub.max_snap,
                            sub.eps_corr)
        guess = None
        if carry is not None:
            P_c, d_c = carry
            if len(P_c) < m:  # the window moved by one leg: append a rest-to-rest piece for it
                P_new, d_new = rest_to_rest_piece(W[s + m - 1], W[s + m], float(sub.speeds[s + m - 1]), lim, k, n, L)
                P_c, d_c = P_c + [P_new], d_c + [d_new]
            guess = (P_c[:m], d_c[:m])
        res: WindowResult = solve_window(layout, window, options, guess)
        steps.append(res)
        if last:
            kept_P += list(res.pieces)
            kept_d += list(res.dtaus)
            break
        kept_P.append(res.pieces[0])
        kept_d.append(res.dtaus[0])
        gamma = np.asarray(end_derivatives(res.pieces[0], res.dtaus[0], k, L))
        start_type = "constrained"
        carry = (list(res.pieces[1:]), list(res.dtaus[1:]))
        s += 1
    return HorizonResult(kept_P, kept_d, steps)
