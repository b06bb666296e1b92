"""Streaming receding-horizon planning (thesis §3.7.3, §4.5.5): a plan planned while it is flown.

``plan_stream`` runs the waypoint horizon of either backend as a generator. Each step solves a window of N_w legs
ending at rest on a waypoint (forced stop), keeps its first piece for good (*committed*) and restarts from the
constrained waypoint at that piece's end state; the rest of the window is *provisional*: a drone that reaches the
end of what is committed can fly it and stop at rest inside the corridors. Each step is verified on its new pieces
only (``verifier.verify_pieces``, continuity checked against the last committed piece), so the work per step does
not grow with the plan and the total is linear in the number of waypoints.

A splice (``StartState``) starts from a reference state in the middle of leg ``leg``: the partial leg is planned in
the cylinder around the segment from the start point to waypoint ``leg`` whose radius is the leg's radius less the
start point's distance from the leg's axis, so it lies inside the original corridor (which the verifier checks);
the position, velocity, acceleration and jerk are imposed at the start (constrained waypoint; the bi-level backend,
C² by design (thesis §3.5.3), imposes position, velocity and acceleration).
"""
from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Callable, Iterator

import numpy as np

from ..flightplan.prepared import PreparedPlan
from .backends import plan_with
from .initialization import time_scale_factor
from .outcome import DENSE_KINDS, PlannerSettings
from .trajectory import PolynomialPiece, Trajectory
from .verifier import VerificationReport, cylinder_margin, verify_pieces

MIN_SPLICE_DISTANCE = 0.05  # m: a splice closer than this to waypoint ``leg`` leaves no partial leg to plan


@dataclass(frozen=True)
class StartState:
    """Constrained start of a splice (thesis §3.7.3's constrained waypoint): the reference state at the splice."""

    time: float  # s, trajectory time of the splice on the replaced trajectory; the new trajectory starts there
    position: np.ndarray  # (3,) ENU, m
    velocity: np.ndarray  # (3,)
    acceleration: np.ndarray
    jerk: np.ndarray
    leg: int  # 1-based leg of the NEW plan the drone is on at the splice
    following: tuple = ()  # the replaced trajectory's pieces from the splice on (first window's guess), if any

    def gamma(self) -> np.ndarray:
        """Γ (3, 4): position, velocity, acceleration, jerk as columns (4.35)."""
        return np.stack([np.asarray(v, dtype=float).reshape(3)
                         for v in (self.position, self.velocity, self.acceleration, self.jerk)], axis=1)

    @classmethod
    def on(cls, trajectory: Trajectory, t: float, leg: int | None = None) -> "StartState":
        """The reference state of ``trajectory`` at time t (the leg flown there unless given), with its pieces
        from t on when t is a piece boundary."""
        d = trajectory.derivatives(t, 4)
        leg_then, following = trajectory.after(t)
        return cls(float(t), d[0], d[1], d[2], d[3], int(leg_then if leg is None else leg), following)


@dataclass
class StreamUpdate:
    trajectory: Trajectory | None  # committed pieces first, then provisional ones ending at rest at a waypoint;
    #                                None only when nothing could be planned (the reason in ``message``)
    committed: int  # trajectory pieces [0:committed] never change again for this plan id
    complete: bool  # True on the last update: the whole plan is planned (every piece committed)
    message: str
    step: int  # 1-based horizon step that produced this update
    step_time_s: float  # wall time of that step (solver + verification)
    iterations: int  # solver iterations of that step
    margins: dict  # verifier's worst margin per constraint for the published trajectory
    dense_excess: dict  # relative excess of speed, acceleration, jerk between checkpoints; corridor in metres
    fallback: bool
    cpu_time_s: float = 0.0  # process CPU time of that step
    total_iterations: int = 0  # solver iterations of every step so far


@dataclass
class _Candidate:
    """What a backend proposes for one step; ``alternative`` is its feasible start, used if this one fails."""

    committed: list
    provisional: list
    iterations: int
    fallback: bool
    notes: list = field(default_factory=list)
    alternative: "_Candidate | None" = None
    chosen: "_Candidate | None" = None  # set by the core before asking for the next step


class _State:
    """What the core has committed so far; the backends read ``t`` (end of the committed pieces)."""

    def __init__(self, t0: float):
        self.t = t0
        self.pieces: list = []
        self.report = VerificationReport()
        self.dense = {k: 0.0 for k in DENSE_KINDS}
        self.published: list = []  # the last verified publication (committed + provisional, ending at rest)


# ---------------------------------------------------------------------------------------------------- backends
def _splice_subplans(prepared: PreparedPlan, start: StartState | None) -> list[tuple[int, int]]:
    subs = prepared.subplans()
    if start is None:
        return subs
    return [(max(a, start.leg - 1), b) for a, b in subs if b >= start.leg]


def _bspline_steps(prepared: PreparedPlan, settings: PlannerSettings, start: StartState | None, state: _State,
                   horizon: int) -> Iterator[_Candidate]:
    from .horizon import horizon_steps
    from .options import BSplineOptions
    from .planner import hold_piece, pieces_to_bspline, subproblem

    options = BSplineOptions(horizon=horizon, control_points=settings.control_points, timeout_s=settings.timeout_s)
    first_options = _first_window_options(options, settings)
    k, n = options.degree, options.n
    for a, b in _splice_subplans(prepared, start):
        legs = prepared.legs[a:b]
        if b == a + 1 and legs[0].hold > 0:
            yield _Candidate([hold_piece(prepared.waypoints[a].position, legs[0].hold, state.t, a + 1, k, n)], [], 0,
                             False)
            continue
        sub, types = subproblem(prepared, a, b, options)
        start_type, first_guess = "stop", None
        if start is not None and a == start.leg - 1:
            sub, first_guess = _spliced_subproblem(sub, start, options)
            start_type = "constrained"
        steps = horizon_steps(sub, types, options, horizon, start_type, first_guess, first_options)
        first_options = None  # the stream's first window only
        for step in steps:
            res = step.result
            leg0 = a + 1 + step.first

            def candidate(pieces, dtaus, iterations, fallback, notes):
                kept, t = pieces_to_bspline(pieces[:step.keep], dtaus[:step.keep], state.t, leg0, k)
                prov, _ = pieces_to_bspline(pieces[step.keep:], dtaus[step.keep:], t, leg0 + step.keep, k)
                return _Candidate(kept, prov, iterations, fallback, list(notes))

            cand = candidate(res.pieces, res.dtaus, res.iterations, not res.solved, res.notes)
            if res.solved:
                P_g, d_g = step.fallback()
                cand.alternative = candidate(P_g, d_g, res.iterations, True,
                                             res.notes + ["optimised window failed verification: its start kept"])
            yield cand
            step.use_guess = cand.chosen is cand.alternative and cand.alternative is not None


def _first_window_options(options, settings: PlannerSettings):
    """A backend's options for the stream's first window: ``settings.first_timeout_s`` as their time limit, or None
    (the same options as every window)."""
    if settings.first_timeout_s is None:
        return None
    return dataclasses.replace(options, timeout_s=float(settings.first_timeout_s))


def _spliced_subproblem(sub, start: StartState, options):
    """The sub-plan from the splice: its legs and corridors unchanged (the partial leg keeps its whole corridor, which
    holds the start point: the replaced trajectory flew inside it), Γ_1 = the start state; the first window's start
    point: the replaced pieces that still fit (``_following_guess``), else a piece from the state to rest on
    waypoint ``leg`` (``brake_to_rest_piece``). A corridor narrowed around start → waypoint instead left no room for
    the replaced piece itself (a splice at a sphere's edge: 0.30 m of 1.07 m), so the brake guess left it by 12.7 m
    and the amendment was refused."""
    from .initialization import brake_to_rest_piece

    W = np.asarray(sub.waypoints, dtype=float)
    radius = float(sub.corridor_radii[0])
    gamma = start.gamma()
    new = dataclasses.replace(sub, gamma1=gamma)
    k, n, L = options.degree, options.n, options.continuity

    def inside(P):  # with a tenth of the radius to spare for the solver
        return bool(np.all(cylinder_margin(P.T, W[0], W[1], 0.9 * radius, 0.5 * sub.eps_corr) >= 0.0))

    guess = _following_guess(start, k, n, new)
    if guess is not None:
        return new, guess
    from ..flightplan.prepared import Limits
    lim = Limits(sub.max_acceleration, sub.max_jerk, sub.max_snap)
    P, d = brake_to_rest_piece(gamma[:, :L + 1], lim, float(sub.speeds[0]), k, n, L, end=W[1], inside=inside)
    return new, ([P], [d])


def _following_guess(start: StartState, k: int, n: int, sub):
    """(pieces, dtaus) of the replaced trajectory from a splice at a waypoint passage, leg by leg, when they are
    B-spline pieces of this layout (degree k, n + 1 control points) starting at the splice, as far as they still fit
    the amended sub-plan ``sub``: feasible for the legs the amendment leaves unchanged, only the window's final stop
    to be found by the solver. Else None. A piece of a leg the amendment moved is no guess: 6.8 m outside its new
    corridor, IPOPT spent the planner's whole 10 s budget from it and the amendment was refused."""
    legs = len(sub.corridor_radii)
    pieces = [p for p in start.following[:legs] if getattr(p, "kind", "") == "bspline"]
    if not pieces or abs(pieces[0].t0 - start.time) > 1e-9 or pieces[0].segment != start.leg:
        return None
    out_P, out_d = [], []
    for j, p in enumerate(pieces):
        if p.degree != k or p.control_points.shape[0] != n + 1 or p.segment != start.leg + j \
                or not _fits_leg(p.control_points, p.knot_steps, k, sub, j):
            break
        out_P.append(p.control_points.T.copy())
        out_d.append(p.knot_steps.copy())
    return (out_P, out_d) if out_P else None


def _fits_leg(P, dtau, k: int, sub, j: int) -> bool:
    """The control points P ((n+1, 3)) inside leg j's corridor of ``sub`` (its convex hull then is: the B-spline
    piece too), up to the NLP's tolerances, ending on waypoint j+1 (in its sphere), and within the leg's speed and
    the limits (an amendment may have lowered them: a piece at the old speed is no feasible guess)."""
    a, b = np.asarray(sub.waypoints[j], float), np.asarray(sub.waypoints[j + 1], float)
    if np.linalg.norm(b - a) < 1e-9:
        return False
    P = np.asarray(P, float)
    margin = cylinder_margin(P, a, b, float(sub.corridor_radii[j]), sub.eps_corr)
    bounds = (float(sub.speeds[j]), sub.max_acceleration, sub.max_jerk, sub.max_snap)
    return bool(np.all(margin >= -1e-6) and np.linalg.norm(P[-1] - b) <= float(sub.sphere_radii[j + 1]) + 1e-6
                and time_scale_factor(P.T, dtau, k, bounds, headroom=0.0) <= 1.0 + 1e-6)


def _bilevel_steps(prepared: PreparedPlan, settings: PlannerSettings, start: StartState | None, state: _State,
                   horizon: int) -> Iterator[_Candidate]:
    from .bilevel.backend import hold_polynomial, options_from_settings, window_of
    from .bilevel.solve import InfeasibleWindow, hover_check, receding_steps
    from .bilevel.window import Window

    opts = dataclasses.replace(options_from_settings(settings), horizon=horizon)
    first_opts = _first_window_options(opts, settings)
    reason = hover_check(prepared.limits, opts)
    if reason:
        raise InfeasibleWindow(reason)
    q = np.arange(opts.degree + 1)[:, None]
    for a, b in _splice_subplans(prepared, start):
        legs = prepared.legs[a:b]
        if b == a + 1 and legs[0].hold > 0:
            yield _Candidate([hold_polynomial(prepared.waypoints[a].position, state.t, legs[0].hold, a + 1,
                                              opts.degree)], [], 0, False)
            continue
        win = window_of(prepared, a, b)
        if start is not None and a == start.leg - 1:
            # Position, velocity and acceleration imposed: the backend's own continuity C^L, L = 2 (imposing the
            # jerk as well leaves the SQP without a feasible step on some splices; its lock waypoints are C^2 too).
            d = start.gamma()
            win = Window(win.waypoints, ("constrained",) + win.types[1:], win.radii, win.corridor_radii, win.speeds,
                         win.legs, d[:, 1:opts.continuity + 1].T.copy(), d[:, 0].copy())
        steps = receding_steps(win, prepared.limits, opts, None, None, 0.0, horizon, first_opts)
        first_opts = None  # the stream's first window only
        for step in steps:
            r = step.result
            pieces, t = [], state.t
            for j, (c, dt) in enumerate(zip(r.coefficients, r.dt)):
                pieces.append(PolynomialPiece(t, t + float(dt), c.T / dt ** q, a + 1 + step.first + j))
                t += float(dt)
            yield _Candidate(pieces[:step.keep], pieces[step.keep:], r.iterations, r.fallback, list(r.notes))


STREAM_BACKENDS: dict[str, Callable] = {"bspline": _bspline_steps, "bilevel": _bilevel_steps}
# What each backend's verification must pass: the B-spline backend guarantees every constraint exactly; the
# bi-level one the structure (waypoints, continuity, start) exactly and the bounds at its checkpoints, reporting
# the excess in between (dense_excess).
STRUCTURAL = ("waypoint", "continuity", "hold", "start_state", "provisional_end")


def _accepts(backend: str, rep: VerificationReport) -> bool:
    if backend == "bspline":
        return rep.passed
    return all(rep.margins[n] >= -rep.allowance(n) for n in rep.margins if n.startswith(STRUCTURAL))


def _dense_excess(backend: str, pieces: list, prepared, rep: VerificationReport, settings) -> dict:
    out = {k: 0.0 for k in DENSE_KINDS}
    out["corridor"] = max(0.0, -rep.margins.get("corridor/grid", 0.0))
    if backend == "bilevel":
        from .bilevel.backend import options_from_settings
        from .bilevel.dense import pieces_excess

        opts = options_from_settings(settings)
        out.update(pieces_excess(pieces, prepared, opts.drag_vector(), np.asarray(opts.wind, dtype=float)))
    return out


def _merge_dense(a: dict, b: dict) -> dict:
    return {k: max(a.get(k, 0.0), b.get(k, 0.0)) for k in DENSE_KINDS}


# ---------------------------------------------------------------------------------------------------- the core
def at_waypoint(prepared: PreparedPlan, leg: int, position) -> bool:
    """True when ``position`` lies within MIN_SPLICE_DISTANCE of waypoint ``leg``: no partial leg left to plan."""
    return bool(np.linalg.norm(prepared.positions[leg] - np.asarray(position, float)) < MIN_SPLICE_DISTANCE)


def _check_start(prepared: PreparedPlan, start: StartState) -> None:
    N = len(prepared.legs)
    if not (1 <= int(start.leg) <= N):
        raise ValueError(f"start.leg {start.leg} is not a leg of this plan (1..{N})")
    leg = prepared.legs[start.leg - 1]
    if leg.hold > 0:
        raise ValueError(f"start.leg {start.leg} is a hold leg: a splice starts on a flight leg")
    g = start.gamma()
    if not (np.all(np.isfinite(g)) and np.isfinite(start.time)):
        raise ValueError("start: time, position, velocity, acceleration and jerk must be finite (3 numbers each)")
    W = prepared.positions
    w0, w1 = W[start.leg - 1], W[start.leg]
    u = (w1 - w0) / np.linalg.norm(w1 - w0)
    rel = g[:, 0] - w0
    along = float(rel @ u)
    offset = float(np.linalg.norm(rel - along * u))
    if offset >= leg.corridor_radius:
        raise ValueError(f"start: position {g[:, 0].tolist()} is {offset:.3f} m from the axis of leg {start.leg}, "
                         f"outside its corridor (radius {leg.corridor_radius:g} m)")
    if at_waypoint(prepared, start.leg, g[:, 0]):
        raise ValueError(f"start: position within {MIN_SPLICE_DISTANCE} m of waypoint {start.leg}: splice on the "
                         f"next leg instead")


def plan_stream(backend: str, prepared: PreparedPlan, settings: PlannerSettings | None = None,
                start: StartState | None = None) -> Iterator[StreamUpdate]:
    """Receding waypoint horizon (thesis §3.7.3, §4.5.5) as a generator: yields after each verified window.

    settings.horizon == 0: one update, the whole plan at once (complete=True). Never yields a trajectory the
    verifier did not pass; never raises for a validated plan (a failed step yields its feasible fallback, flagged;
    if even that fails, an update without trajectory says why and the stream ends). Raises ValueError for an
    unknown backend or a start state that does not lie on the plan."""
    settings = settings or PlannerSettings()
    if backend not in STREAM_BACKENDS:
        raise ValueError(f"backend {backend!r} is not available (have: {', '.join(sorted(STREAM_BACKENDS))})")
    if start is not None:
        _check_start(prepared, start)
    if settings.horizon == 0 and start is None:
        yield _whole_plan(backend, prepared, settings)
        return
    yield from _stream(backend, prepared, settings, start)


def _whole_plan(backend: str, prepared, settings) -> StreamUpdate:
    t0, c0 = time.perf_counter(), time.process_time()
    out = plan_with(backend, prepared, settings)
    traj = out.trajectory
    dense = {k: float(out.dense_excess.get(k, 0.0)) for k in DENSE_KINDS}
    return StreamUpdate(traj, len(traj.pieces) if traj is not None else 0, traj is not None, out.message, 1,
                        time.perf_counter() - t0, out.iterations, dict(out.margins), dense,
                        bool(traj is not None and traj.fallback), time.process_time() - c0, out.iterations)


def _trajectory(backend: str, prepared, pieces: list, fallback: bool) -> Trajectory:
    guarantee = "exact" if backend == "bspline" else "checkpoints"
    return Trajectory.for_plan(prepared, pieces, backend=backend, guarantee=guarantee, fallback=fallback)


def _stream(backend: str, prepared, settings, start) -> Iterator[StreamUpdate]:
    from .bilevel.solve import InfeasibleWindow

    horizon = int(settings.horizon)
    continuity = 3 if backend == "bspline" else 2
    eps_corr = 1e-3 if backend == "bspline" else 0.0
    bspline = backend == "bspline"
    state = _State(float(start.time) if start is not None else 0.0)
    start_state = start.gamma().T[:continuity + 1] if start is not None else None
    steps = STREAM_BACKENDS[backend](prepared, settings, start, state, horizon)
    any_fallback, total_it, step_no, final = False, 0, 0, None
    wall, cpu = time.perf_counter(), time.process_time()
    while True:
        try:
            cand = next(steps)
        except StopIteration:
            break
        except (InfeasibleWindow, ValueError, RuntimeError) as exc:
            yield _failure(backend, prepared, state, f"step {step_no + 1} failed: {type(exc).__name__}: {exc}",
                           step_no + 1, wall, cpu, total_it)
            return
        step_no += 1
        total_it += cand.iterations
        chosen, reports, first_problems = None, None, None
        for option in (cand, cand.alternative):
            if option is None:
                continue
            reports = _verify(option, prepared, state, start_state, continuity, eps_corr, bspline)
            if all(_accepts(backend, r) for r in reports):
                chosen = option
                break
            if first_problems is None:
                first_problems = "; ".join(p for r in reports for p in r.problems)
        cand.chosen = chosen
        if chosen is None:
            yield _failure(backend, prepared, state, f"step {step_no}: no verified trajectory ({first_problems}; "
                           f"{'; '.join(cand.notes)})", step_no, wall, cpu, total_it)
            return
        rep_c, rep_p = reports
        any_fallback |= chosen.fallback
        state.pieces += chosen.committed
        state.t = chosen.committed[-1].t1
        state.report.merge(rep_c)
        state.dense = _merge_dense(state.dense, _dense_excess(backend, chosen.committed, prepared, rep_c, settings))
        published = state.pieces + chosen.provisional
        state.published = list(published)
        margins = VerificationReport()
        margins.merge(state.report)
        dense = dict(state.dense)
        if chosen.provisional:
            margins.merge(rep_p)
            dense = _merge_dense(dense, _dense_excess(backend, chosen.provisional, prepared, rep_p, settings))
        complete = not chosen.provisional and state.pieces[-1].segment == len(prepared.legs)
        notes = "; ".join(n for n in chosen.notes if "rejected" in n or "failed" in n or "fallback" in n)
        msg = (f"{'fallback: ' if chosen.fallback else ''}step {step_no}: legs {chosen.committed[0].segment}.."
               f"{published[-1].segment} planned to t={published[-1].t1:.3f} s, {len(state.pieces)} pieces committed"
               + (f"; {notes}" if notes else ""))
        update = StreamUpdate(_trajectory(backend, prepared, list(published), any_fallback), len(state.pieces),
                              complete, msg, step_no, time.perf_counter() - wall, cand.iterations,
                              dict(margins.margins), dense, chosen.fallback, time.process_time() - cpu, total_it)
        wall, cpu = time.perf_counter(), time.process_time()
        if horizon == 0 and not complete:
            final = update  # whole windows: one update at the end
            continue
        yield update
    if final is not None and horizon == 0:
        yield final


def _verify(option: _Candidate, prepared, state: _State, start_state, continuity, eps_corr, bspline):
    previous = state.pieces[-1] if state.pieces else None
    kw = dict(continuity_order=continuity, eps_corr=eps_corr, check_control_points=bspline)
    rep_c = verify_pieces(option.committed, prepared, previous=previous,
                          start_state=start_state if previous is None else None,
                          **kw)
    rep_p = VerificationReport()
    if option.provisional:
        rep_p = verify_pieces(option.provisional, prepared, previous=option.committed[-1], end_at_rest=True, **kw)
    return rep_c, rep_p


def _failure(backend, prepared, state: _State, message: str, step: int, wall: float, cpu: float,
             total_it: int) -> StreamUpdate:
    """Nothing more can be planned: the last publication stays (committed pieces, then its provisional tail that
    ends at rest), flagged, with the reason."""
    traj = _trajectory(backend, prepared, list(state.published), True) if state.published else None
    return StreamUpdate(traj, len(state.pieces), False, message, step, time.perf_counter() - wall, 0,
                        dict(state.report.margins), dict(state.dense), True, time.process_time() - cpu, total_it)


def warm_up(backend: str, settings: PlannerSettings | None = None) -> int:
    """Build ahead of time what the first update would otherwise wait for: for the B-spline backend the NLP of every
    window layout of the horizon (start stop or constrained; windows of 1..N_w legs; lock or sphere inside);
    returns the number of NLPs built (0 for the bi-level backend, whose problems are assembled per window)."""
    import itertools

    settings = settings or PlannerSettings()
    if backend != "bspline" or settings.horizon <= 0:
        return 0
    from .min_time import get_nlp
    from .options import BSplineOptions
    from .piecewise import PieceLayout

    options = BSplineOptions(horizon=settings.horizon, control_points=settings.control_points,
                             timeout_s=settings.timeout_s)
    count = 0
    for m in range(1, settings.horizon + 1):
        for inner in itertools.product(("lock", "sphere"), repeat=m - 1):
            for start_type in ("stop", "constrained"):
                layout = PieceLayout(start_type, tuple(inner) + ("stop",), options.degree, options.n,
                                     options.continuity)
                get_nlp(layout, options.nlp_settings())._solver(options.timeout_s)
                count += 1
    return count
