"""Waypoint horizon for B-splines (thesis §3.7.3 applied to ch. 4, §4.5.5): solve N_w legs at a time.

Each step solves (4.49) on legs s … s+N_w−1 with the last waypoint of the window forced to *stop*, keeps the first
piece, and restarts from a *constrained* waypoint at the end state Γ of the kept piece. The next step starts from
the previous solution's remaining pieces plus a rest-to-rest piece for the new leg (§3.7.3): that guess is feasible
(the previous window ended at rest), so a step whose solver fails keeps it and the horizon never gets stuck.
``horizon_steps`` yields each step as it is solved (the streaming planner publishes it); ``solve_with_horizon``
collects them.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from ..flightplan.prepared import Limits
from .initialization import brake_to_rest_piece, rest_to_rest_piece, rest_to_rest_pieces
from .min_time import SubProblem
from .options import BSplineOptions
from .piecewise import PieceLayout, end_derivatives
from .window import WindowResult, solve_window


@dataclass
class HorizonStep:
    """One solved window: legs ``first`` … ``first + len(result.pieces) − 1`` of the sub-plan (0-based);
    ``keep`` of its pieces are final, the others are provisional (they end at rest on the window's last waypoint)."""

    first: int
    result: WindowResult
    keep: int
    last: bool
    layout: PieceLayout
    window: SubProblem
    guess: tuple | None = None  # (pieces, dtaus): the feasible start the step was given (None: rest-to-rest)
    use_guess: bool = False  # set by the consumer before the next step: continue from the guess, not the result

    def fallback(self) -> tuple:
        """(pieces, dtaus) the step falls back to: its feasible start, or the rest-to-rest pieces."""
        if self.guess is not None:
            return self.guess
        w = self.window
        return rest_to_rest_pieces(w.waypoints, w.speeds, Limits(w.max_acceleration, w.max_jerk, w.max_snap),
                                   self.layout)


@dataclass
class HorizonResult:
    pieces: list
    dtaus: list
    steps: list = field(default_factory=list)  # WindowResult per step

    @property
    def all_solved(self) -> bool:
        return all(s.solved for s in self.steps)


def _at_rest_on(P, w, L: int) -> bool:
    """The piece with control points P (3, n+1) ends at rest on w: its last L+1 control points are w (C^L stop)."""
    return bool(np.allclose(np.asarray(P, dtype=float)[:, -(L + 1):], np.asarray(w, dtype=float)[:, None], atol=1e-9))


def _ending_at_rest(P_c: list, d_c: list, gamma, end, speed: float, lim: Limits, k: int, n: int, L: int):
    """The guess with its last piece ending at rest on ``end``, as every window ends: a splice's guess taken from
    the trajectory flown passes that waypoint at speed, so its last piece is replaced by a brake to rest there
    from the state where it starts (``gamma`` for a one-piece window). A guess already at rest is kept."""
    if _at_rest_on(P_c[-1], end, L):
        return P_c, d_c
    if len(P_c) > 1:
        gamma = np.asarray(end_derivatives(P_c[-2], d_c[-2], k, L))
    P_b, d_b = brake_to_rest_piece(np.asarray(gamma)[:, :L + 1], lim, speed, k, n, L, end=end)
    return P_c[:-1] + [P_b], d_c[:-1] + [d_b]


def _next_piece(P_prev, d_prev, w_prev, w_next, speed: float, lim: Limits, k: int, n: int, L: int):
    """The guess's piece for the leg after ``P_prev``: rest-to-rest when that piece ends at rest on ``w_prev`` (the
    previous window's stop), else a brake to rest on ``w_next`` from the state where it ends (a splice's guess cut
    where the amendment changed a leg), so that the guess stays continuous."""
    if _at_rest_on(P_prev, w_prev, L):
        return rest_to_rest_piece(w_prev, w_next, speed, lim, k, n, L)
    gamma = np.asarray(end_derivatives(P_prev, d_prev, k, L))
    return brake_to_rest_piece(gamma[:, :L + 1], lim, speed, k, n, L, end=w_next)


def horizon_steps(sub: SubProblem, types: tuple, options: BSplineOptions, horizon: int | None = None,
                  start_type: str = "stop", first_guess=None,
                  first_options: BSplineOptions | None = None) -> Iterator[HorizonStep]:
    """The receding waypoint horizon over a sub-plan, one step at a time; ``types`` are those of waypoints 1..N.

    ``horizon`` N_w (default ``options.horizon``; 0 or ≥ N: one window over the whole sub-plan). ``start_type``
    "constrained" starts from the state ``sub.gamma1`` (a splice) with ``first_guess`` (pieces, dtaus) as the
    first window's start point (None: the rest-to-rest guess, which needs a stop start); ``first_options`` (e.g. a
    shorter time limit) serve the first window's solve."""
    N = len(types)
    Nw = options.horizon if horizon is None else horizon
    first_options = first_options or options
    if Nw <= 0 or Nw > N:
        Nw = N
    k, n, L = options.degree, options.n, options.continuity
    lim = Limits(sub.max_acceleration, sub.max_jerk, sub.max_snap)
    W = np.asarray(sub.waypoints, dtype=float)
    gamma, carry = sub.gamma1, first_guess
    s = 0
    while True:
        m = min(Nw, N - s)
        last = s + m == N
        wtypes = tuple(types[s:s + m - 1]) + ("stop",)
        layout = PieceLayout(start_type, wtypes, k, n, L)
        window = SubProblem(W[s:s + m + 1], gamma, sub.speeds[s:s + m], sub.corridor_radii[s:s + m],
                            sub.sphere_radii[s:s + m + 1], sub.max_acceleration, sub.max_jerk, sub.max_snap,
                            sub.eps_corr, None if sub.corridor_rows is None else tuple(sub.corridor_rows[s:s + m]))
        guess = None
        if carry is not None:
            P_c, d_c = carry
            while len(P_c) < m:  # the window moved by one leg: append a piece for it
                j = s + len(P_c)
                P_new, d_new = _next_piece(P_c[-1], d_c[-1], W[j], W[j + 1], float(sub.speeds[j]), lim, k, n, L)
                P_c, d_c = P_c + [P_new], d_c + [d_new]
            guess = _ending_at_rest(P_c[:m], d_c[:m], gamma, W[s + m], float(sub.speeds[s + m - 1]), lim, k, n, L)
        res: WindowResult = solve_window(layout, window, first_options if s == 0 else options, guess)
        step = HorizonStep(s, res, m if last else 1, last, layout, window, guess)
        yield step
        if last:
            return
        pieces, dtaus = step.fallback() if step.use_guess else (res.pieces, res.dtaus)
        gamma = np.asarray(end_derivatives(pieces[0], dtaus[0], k, L))
        start_type = "constrained"
        carry = (list(pieces[1:]), list(dtaus[1:]))
        s += 1


def solve_with_horizon(sub: SubProblem, types: tuple, options: BSplineOptions) -> HorizonResult:
    """Receding waypoint horizon over a stop-to-stop sub-plan; ``types`` are the types of waypoints 1..N."""
    kept_P, kept_d, steps = [], [], []
    for step in horizon_steps(sub, types, options):
        steps.append(step.result)
        kept_P += list(step.result.pieces[:step.keep])
        kept_d += list(step.result.dtaus[:step.keep])
    return HorizonResult(kept_P, kept_d, steps)
