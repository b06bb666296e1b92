"""One bi-level solve of a window, its fallback, and the waypoint horizon (thesis §3.6, §3.7.2–§3.7.3)."""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from .basis import derivative_row, to_local_time
from .checkpoints import CheckpointConstraints
from .initialization import bang_off_bang, initial_durations
from .lower_level import LowerLevel
from .options import BilevelOptions
from .upper_level import NEAR_FEASIBLE, solve_durations, time_scale_until_feasible
from .window import Window


class InfeasibleWindow(RuntimeError):
    """No trajectory can satisfy the checkpoint constraints (e.g. a wind the drone cannot hover in)."""


@dataclass
class WindowResult:
    dt: np.ndarray  # (N,)
    coefficients: np.ndarray  # (N, 3, n+1) normalised-time
    iterations: int
    solve_time_s: float
    status: str
    fallback: bool  # time-scaled BOB initial guess instead of the SQP optimum
    converged: bool
    initial_duration: float
    max_violation: float = 0.0
    lower_solves: int = 0
    osqp_calls: int = 0
    notes: list = field(default_factory=list)

    @property
    def duration(self) -> float:
        return float(np.sum(self.dt))

    def local_coefficients(self) -> list:
        """Per piece (n+1, 3) coefficients in powers of (t − t0), as ``PolynomialPiece`` wants."""
        return [to_local_time(c.T, d) for c, d in zip(self.coefficients, self.dt)]

    def end_state(self, piece: int, order_max: int) -> np.ndarray:
        """Position and derivatives 1..order_max at the end of ``piece`` (κ and κ^(l) of §3.7.3), (L+1, 3)."""
        c, d = self.coefficients[piece], self.dt[piece]
        n = c.shape[1] - 1
        return np.array([(c @ derivative_row(1.0, l, n)) / d ** l for l in range(order_max + 1)])


# The SQP stops within NEAR_FEASIBLE (log-excess) of its bounds; solving against bounds tightened by twice that
# makes the result feasible for the true bounds at a cost of 0.02 % in duration.
SQP_MARGIN = float(np.exp(-2.0 * NEAR_FEASIBLE))


def make_constraints(window: Window, limits, options: BilevelOptions, factors: dict | None = None,
                     margin: float = 1.0):
    legs = np.asarray(window.legs) - 1
    N = len(legs)
    fac = {k: np.full(N, margin) for k in ("speed", "acceleration", "jerk", "snap")}
    if factors:
        fac = {k: margin * np.asarray(factors.get(k, np.ones(len(factors[k]))), dtype=float)[legs]
               for k in fac if k in factors} | {k: v for k, v in fac.items() if k not in factors}
    return CheckpointConstraints(window.speeds, limits.max_acceleration, limits.max_jerk,
                                 limits.max_snap if options.bound_snap else None, options.degree,
                                 options.checkpoints, options.drag_vector(), options.wind, fac,
                                 speed_constraint=options.variant == "min_jerk" or options.contouring_speed_constraint,
                                 fixed_start=len(window.start_derivatives) if window.types[0] == "constrained" else 0)


def hover_check(limits, options: BilevelOptions, factor: float = 1.0) -> str | None:
    """(3.52) at rest is ‖λ v_wind‖ ≤ a_max: if it fails no trajectory, however slow, is feasible."""
    need = float(np.linalg.norm(options.drag_vector() * np.asarray(options.wind, dtype=float)))
    if need >= factor * limits.max_acceleration:
        return (f"the wind {tuple(options.wind)} m/s needs {need:.3g} m/s² of drag compensation at rest, "
                f"not below max_acceleration {limits.max_acceleration:g} (thesis (3.52))")
    return None


def solve_window(window: Window, limits, options: BilevelOptions, factors: dict | None = None,
                 dt0=None, min_durations=None) -> WindowResult:
    """Bi-level solve of one window; falls back to the BOB initial guess stretched until the checkpoint
    constraints hold (flagged) when the SQP ends without a feasible iterate. ``min_durations`` (N,) raise the
    lower bounds ε of (3.49) piece by piece (e.g. Δt_1 ≥ computation time + margin for on-line use, §3.7.3).
    Raises InfeasibleWindow."""
    t0 = time.perf_counter()
    problems = window.check()
    if problems:
        raise InfeasibleWindow("; ".join(problems))
    lengths = window.lengths()
    lower = LowerLevel(window, options)
    cons = make_constraints(window, limits, options, factors)
    cons_sqp = make_constraints(window, limits, options, factors, SQP_MARGIN)
    if dt0 is None:
        dt0 = initial_durations(options.initialization, lengths, window.speeds, limits.max_acceleration,
                                options.arbitrary_duration)
    eps = np.full(window.pieces, options.eps_dt)
    if min_durations is not None:
        eps = np.maximum(eps, np.asarray(min_durations, dtype=float))
    dt0 = np.maximum(np.asarray(dt0, dtype=float), eps)
    res = solve_durations(lower, cons, dt0, options.variant, eps, options.max_iterations,
                          options.timeout_s, options.tol_feasibility, options.tol_step)
    notes = [f"SQP {res.status} after {res.iterations} iterations"]
    if res.solution is None:  # the lower level failed at the guess: the (longer, gentler) BOB guess instead
        bob = np.maximum(bang_off_bang(lengths, window.speeds, limits.max_acceleration), eps)
        res = solve_durations(lower, cons, bob, options.variant, eps, options.max_iterations, options.timeout_s,
                              options.tol_feasibility, options.tol_step)
        notes.append(f"restarted from the BOB guess (3.55): SQP {res.status} after {res.iterations} iterations")
    if res.feasible and res.solution is not None:
        dt, sol = res.dt, res.solution
        # Checked against the true bounds; a residual (not expected, given the margin) is removed by a common
        # stretch when one can remove it.
        viol = cons.evaluate(sol.coefficients(options.degree), dt).max_violation
        if viol > 0.0:
            fixed = time_scale_until_feasible(lower, cons, dt, max_rounds=3)
            if fixed is None:  # e.g. a jerk fixed by a constrained start: re-solve inside the margin
                res2 = solve_durations(lower, cons_sqp, dt, options.variant, eps,
                                       options.max_iterations, options.timeout_s, options.tol_feasibility,
                                       options.tol_step)
                if res2.feasible and res2.solution is not None:
                    notes.append("re-solved with bounds tightened by 0.02 % (SQP residual)")
                    res = dataclasses.replace(res, iterations=res.iterations + res2.iterations)
                    dt, sol = res2.dt, res2.solution
                    viol = cons.evaluate(sol.coefficients(options.degree), dt).max_violation
                fixed = time_scale_until_feasible(lower, cons, dt, max_rounds=3) if viol > 0 else (dt, sol, None)
            if fixed is not None:
                dt, sol, _ = fixed
                viol = 0.0
            else:
                notes.append(f"checkpoint residual {viol:.2g} (relative) left after the SQP")
        return WindowResult(dt, sol.coefficients(options.degree), res.iterations, time.perf_counter() - t0,
                            res.status, False, res.converged, float(np.sum(dt0)), viol, res.lower_solves,
                            res.osqp_calls, notes)
    fixed = time_scale_until_feasible(lower, cons, np.maximum(bang_off_bang(lengths, window.speeds,
                                                                            limits.max_acceleration), eps))
    if fixed is None:
        raise InfeasibleWindow(f"SQP: {res.status}; the stretched BOB guess is not feasible either")
    dt, sol, _ = fixed
    notes.append("fallback: BOB durations (3.55) stretched until the checkpoint constraints hold")
    return WindowResult(dt, sol.coefficients(options.degree), res.iterations, time.perf_counter() - t0,
                        res.status, True, False, float(np.sum(dt0)), 0.0, res.lower_solves, res.osqp_calls, notes)


@dataclass
class HorizonResult:
    dt: np.ndarray
    coefficients: np.ndarray
    steps: list  # WindowResult per step

    @property
    def iterations(self) -> int:
        return sum(s.iterations for s in self.steps)

    @property
    def fallback(self) -> bool:
        return any(s.fallback for s in self.steps)


@dataclass
class RecedingStep:
    """One solved horizon window: pieces ``first`` … of the window; ``keep`` of them are final, the others are
    provisional (they end at rest on the window's last waypoint, forced to stop)."""

    first: int
    result: WindowResult
    keep: int
    last: bool


def shifted_fallback(prev: WindowResult, window: Window, limits, options: BilevelOptions, factors=None,
                     reason: str = "") -> WindowResult:
    """A horizon step's feasible fallback (§3.7.3): the previous window's pieces 1.. (verified there, ending at rest
    on this window's second-to-last waypoint) and a rest-to-rest piece for the new leg. Stretching the durations,
    the window fallback, cannot serve a constrained start, whose imposed derivatives it would change."""
    t0 = time.perf_counter()
    r = _rest_to_rest_last_leg(window, limits, options, factors)
    notes = [f"fallback: previous window shifted and a rest-to-rest last leg ({reason})"]
    return WindowResult(np.concatenate([prev.dt[1:], r.dt]), np.concatenate([prev.coefficients[1:], r.coefficients]),
                        r.iterations, time.perf_counter() - t0, "shifted fallback", True, False,
                        float(np.sum(prev.dt[1:]) + r.initial_duration), r.max_violation, r.lower_solves,
                        r.osqp_calls, notes)


def _rest_to_rest_last_leg(window: Window, limits, options: BilevelOptions, factors=None) -> WindowResult:
    """The window's last leg alone, from rest to rest (a fallback's or a shortened window's last piece)."""
    end = Window(window.waypoints[-2:], ("stop", "stop"), window.radii[-2:], window.corridor_radii[-1:],
                 window.speeds[-1:], window.legs[-1:])
    return solve_window(end, limits, options, factors)


def shortened_window(window: Window, limits, options: BilevelOptions, factors=None, dt0=None) -> WindowResult | None:
    """The window solved over its first N − 1 legs, to rest on waypoint N − 1, then a rest-to-rest piece for its
    last leg: a horizon step over N_w − 1 legs (§3.7.3) shaped as an N_w window, so the next step warm-starts from
    it as from any other. ``dt0`` (N − 1,) the warm start, then the initial guess of the plan's settings. None when
    N < 2 or those solves do not converge either (InfeasibleWindow propagates).
    Why: an SQP that fails over N_w legs from a constrained start can converge over N_w − 1 from the same start, in
    0.02-0.05 s (steps 40 and 41 of the 50-waypoint walk of seed 1, session 22: docs/benchmarks.md)."""
    N = window.pieces
    if N < 2:
        return None
    t0 = time.perf_counter()
    short = Window(window.waypoints[:-1], tuple(window.types[:N - 1]) + ("stop",), window.radii[:-1],
                   window.corridor_radii[:-1], window.speeds[:-1], tuple(window.legs[:-1]),
                   window.start_derivatives, window.start_position)
    r = solve_window(short, limits, options, factors, dt0)
    if r.fallback and dt0 is not None:  # the plan's own initial guess (3.55) instead
        r = solve_window(short, limits, options, factors)
    if r.fallback:
        return None
    end = _rest_to_rest_last_leg(window, limits, options, factors)
    notes = r.notes + [f"solved over {N - 1} legs to rest on waypoint {window.legs[-1]}, then a rest-to-rest last leg"]
    return WindowResult(np.concatenate([r.dt, end.dt]), np.concatenate([r.coefficients, end.coefficients]),
                        r.iterations + end.iterations, time.perf_counter() - t0, r.status, False, r.converged,
                        r.initial_duration + end.initial_duration, max(r.max_violation, end.max_violation),
                        r.lower_solves + end.lower_solves, r.osqp_calls + end.osqp_calls, notes)


#: Wall-clock limit of each SQP of a failed step's retries, as a fraction of the step's own (1 s of the default 10 s):
#: the retries from the shifted fallback's durations that succeeded took 0.07-0.65 s, those that failed 1.5-12.5 s
#: without it (seeded walks of 20, 50 and 100 waypoints). A fraction, not a fixed second, so that a generous
#: per-solve limit (the tests') keeps a loaded machine from changing which retry succeeds.
RETRY_FRACTION = 0.1


def _from_the_shift(prev: WindowResult, window: Window, limits, options: BilevelOptions, factors, reason: str):
    """The step solved again from the durations of its shifted fallback (durations at which a trajectory inside
    every bound exists: those pieces), when the SQP failed from the warm start (the previous durations and (3.55)
    for the new piece, which a constrained start can make infeasible); then from the plan's initial guess, then over
    one leg less (``shortened_window``); the fallback itself (or a shorter stretched one) if those fail too.
    Fallback steps of the seeded walks of 20, 50 and 100 waypoints: 3 of 47 → 0 (50 waypoints, seed 0), 3 → 2 and
    4 of 97 → 2 (50 and 100, seed 1) from the shifted fallback's durations; none left in the 30 walks of seeds 0-9
    with the initial guess (3 steps) and one leg less (once, on a loaded machine) after it."""
    shift = shifted_fallback(prev, window, limits, options, factors, reason)
    retry = dataclasses.replace(options, timeout_s=RETRY_FRACTION * options.timeout_s)
    attempts = (("solved from the shifted fallback's durations", lambda: solve_window(window, limits, retry, factors,
                                                                                         shift.dt)),
                ("solved from the plan's initial guess", lambda: solve_window(window, limits, retry, factors)),
                (f"the {window.pieces}-leg window failed", lambda: shortened_window(window, limits, retry, factors,
                                                                                   shift.dt[:-1])))
    best = shift
    for note, attempt in attempts:
        try:
            r = attempt()
        except InfeasibleWindow:
            continue
        if r is None:
            continue
        if not r.fallback:
            r.notes.insert(0, f"{note} ({reason})")
            return dataclasses.replace(r, iterations=r.iterations + shift.iterations,
                                       solve_time_s=r.solve_time_s + shift.solve_time_s)
        best = r if r.duration < best.duration else best
    return best


def receding_steps(window: Window, limits, options: BilevelOptions, factors: dict | None = None,
                   dt0=None, min_first_duration: float = 0.0, horizon: int | None = None,
                   first_options: BilevelOptions | None = None):
    """Waypoint horizon N_w (§3.7.3) one step at a time: N − N_w + 1 steps over N_w pieces each, the last waypoint
    of each horizon forced to stop; keep the first piece, restart from a constrained waypoint at its end state κ;
    the last step keeps all its pieces. Warm start: the previous durations shifted, plus (3.55) for the new piece.
    ``horizon`` (default ``options.horizon``) 0 or ≥ N: one window; ``first_options`` (e.g. a shorter time limit)
    serve the first window's solves. Raises InfeasibleWindow."""
    Nw = options.horizon if horizon is None else horizon
    first_options = first_options or options
    N, L = window.pieces, options.continuity
    first_min = np.zeros(N)
    first_min[0] = min_first_duration
    if Nw < 1 or N <= Nw:
        yield RecedingStep(0, solve_window(window, limits, first_options, factors, dt0, first_min), N, True)
        return
    W = window.waypoints
    start_position, start_derivatives, prev = window.start_position, window.start_derivatives, None
    for s in range(N - Nw + 1):
        idx = slice(s, s + Nw + 1)
        types = list(window.types[idx])
        types[-1] = "stop"
        if s > 0:
            types[0] = "constrained"
        sub = Window(W[idx], tuple(types), window.radii[idx], window.corridor_radii[s:s + Nw],
                     window.speeds[s:s + Nw], tuple(window.legs[s:s + Nw]), start_derivatives, start_position)
        guess = None if dt0 is None else np.asarray(dt0, dtype=float)[s:s + Nw]
        if prev is not None:
            new = bang_off_bang(sub.lengths()[-1:], sub.speeds[-1:], limits.max_acceleration)
            guess = np.concatenate([prev.dt[1:], new])
        try:
            r = solve_window(sub, limits, first_options if s == 0 else options, factors, guess,
                             first_min[s:s + Nw] if s == 0 else None)
        except InfeasibleWindow as exc:
            if prev is None:
                raise
            r = _from_the_shift(prev, sub, limits, options, factors, f"step failed ({exc})")
        else:
            if r.fallback and prev is not None:
                alt = _from_the_shift(prev, sub, limits, options, factors, "SQP ended on its fallback")
                r = alt if not alt.fallback or alt.duration < r.duration else r
        last = s == N - Nw
        yield RecedingStep(s, r, Nw if last else 1, last)
        state = r.end_state(0, L)
        start_position, start_derivatives, prev = state[0], state[1:], r


def solve_receding(window: Window, limits, options: BilevelOptions, factors: dict | None = None,
                   dt0=None, min_first_duration: float = 0.0) -> HorizonResult:
    """The whole waypoint horizon (``receding_steps`` collected)."""
    dts, coeffs, steps = [], [], []
    for step in receding_steps(window, limits, options, factors, dt0, min_first_duration):
        steps.append(step.result)
        dts.append(step.result.dt[:step.keep])
        coeffs.append(step.result.coefficients[:step.keep])
    return HorizonResult(np.concatenate(dts), np.concatenate(coeffs), steps)
