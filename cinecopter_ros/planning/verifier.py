"""Independent trajectory verifier shared by both backends (issue 3, item 6).

It uses only the Trajectory's own evaluation (scipy) and the PreparedPlan: none of the NLP's matrices. Checked:
* corridor containment: the true cylinder of each leg (radius r_corr,i, axial extent [−ε_corr, d_i + ε_corr]);
* waypoint validation: stop (position and derivatives 1..L zero), lock (position), sphere (inside the ball at some
  time: the closest grid point or connection time), and the start w_0 at rest;
* continuity of derivatives 0..L at every connection;
* hold legs: the stationary piece stays on its waypoint at rest for exactly ``hold`` seconds;
* derivative bounds: speed ≤ ν_i of the leg flown, ‖a‖ ≤ a_max, ‖j‖ ≤ j_max, ‖s‖ ≤ s_max.
Corridor and bounds are checked on a dense grid **and**, for B-spline pieces, on the (derivative) control points,
which by the convex hull property bound the whole curve. Margins are in SI units and positive when satisfied; for
equalities the margin is ``tolerance − error``. ``passed`` requires every margin ≥ −(rounding allowance).

Tolerances scale with the trajectory (``rounding``): pieces carry absolute times and positions, so evaluating the
l-th derivative at time t of a piece whose shortest knot step is h rounds by about ε (X/h^l + |t| D_{l+1}), ε the
machine epsilon, X the largest coordinate and D_{l+1} the bound on the next derivative. The equality tolerances and
the inequality allowances add that (times ``ROUNDING_FACTOR``) to the fixed ``eq_tol`` / ``ineq_tol``, so a
500-waypoint plan flown far from the origin is not rejected for rounding while a short plan keeps the 1e-9 checks.
``verify_pieces`` checks a contiguous run of pieces (the streaming planner verifies each new window only).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .trajectory import Trajectory

DERIVATIVES = ((1, "speed"), (2, "acceleration"), (3, "jerk"), (4, "snap"))
EQUALITIES = ("continuity", "waypoint_stop", "waypoint_lock", "hold", "start_state", "provisional_end")
EPS = float(np.finfo(float).eps)
ROUNDING_FACTOR = 1e3  # a few hundred floating-point operations per evaluation, each rounding by at most ε


@dataclass
class VerificationReport:
    margins: dict = field(default_factory=dict)  # constraint name -> worst margin (>0 satisfied)
    where: dict = field(default_factory=dict)  # constraint name -> human-readable location of the worst margin
    passed: bool = True
    ineq_tol: float = 1e-9
    eq_tol: float = 1e-9
    problems: list = field(default_factory=list)
    errors: dict = field(default_factory=dict)  # equality name -> largest error (SI)
    allowances: dict = field(default_factory=dict)  # constraint name -> rounding allowance of its worst margin

    def worst(self, inequalities_only: bool = False) -> tuple[str, float]:
        """(name, margin) of the tightest constraint; ``inequalities_only`` skips the equality checks, whose margin
        is always about their tolerance, to show how close the trajectory rides its bounds."""
        names = [n for n in self.margins if not (inequalities_only and n in EQUALITIES)]
        if not names:
            return ("none", float("inf"))
        name = min(names, key=lambda n: self.margins[n])
        return name, self.margins[name]

    def max_error(self, name: str) -> float:
        """Largest error of an equality check (continuity, waypoint_stop, waypoint_lock, hold)."""
        return self.errors.get(name, 0.0)

    def allowance(self, name: str) -> float:
        """How far below zero the margin of ``name`` may go (rounding) and still pass."""
        return self.allowances.get(name, self.ineq_tol)

    def _update(self, name: str, margin: float, where: str, allowance: float | None = None):
        margin = float(margin)
        if name not in self.margins or margin < self.margins[name]:
            self.margins[name] = margin
            self.where[name] = where
            self.allowances[name] = self.ineq_tol if allowance is None else float(allowance)

    def _equality(self, name: str, errors, roundings, where: str):
        """An equality: margin = eq_tol − the largest error beyond the rounding expected there (per component)."""
        errors, roundings = np.atleast_1d(errors), np.atleast_1d(roundings)
        self.errors[name] = max(self.errors.get(name, 0.0), float(errors.max()))
        self._update(name, self.eq_tol - max(0.0, float((errors - roundings).max())), where, self.ineq_tol)

    def merge(self, other: "VerificationReport") -> None:
        """Fold another report (e.g. of the next pieces) into this one: worst margins, problems, passed."""
        for name, m in other.margins.items():
            self._update(name, m, other.where[name], other.allowance(name))
        for name, e in other.errors.items():
            self.errors[name] = max(self.errors.get(name, 0.0), e)
        self.problems += other.problems
        self.passed = self.passed and other.passed

    def summary(self) -> str:
        name, m = self.worst()
        state = "passed" if self.passed else "FAILED: " + "; ".join(self.problems)
        return f"verification {state} (worst margin {name} = {m:.3g} at {self.where.get(name, '-')})"


def _grid(piece, samples: int) -> np.ndarray:
    t = np.linspace(piece.t0, piece.t1, samples)
    knots = getattr(piece, "knots", None)
    if knots is not None:
        t = np.unique(np.concatenate((t, knots[(knots >= piece.t0) & (knots <= piece.t1)])))
    return t


def cylinder_margin(points: np.ndarray, w_prev, w_next, radius: float, eps_corr: float) -> np.ndarray:
    """Per point: the smallest of its distances inside the corridor cylinder of the leg w_prev -> w_next (radius,
    longitudinal tolerance eps_corr), negative outside (4.52)-(4.54)."""
    axis = w_next - w_prev
    d = np.linalg.norm(axis)
    u = axis / d
    rel = points - w_prev
    along = rel @ u
    lateral = np.linalg.norm(rel - along[:, None] * u[None, :], axis=1)
    return np.minimum.reduce([radius - lateral, along + eps_corr, d + eps_corr - along])


def _shortest_step(piece) -> float:
    """Shortest knot step (B-spline) or the duration (polynomial) of a piece: what derivatives divide by."""
    steps = getattr(piece, "knot_steps", None)
    if steps is not None:
        steps = steps[steps > 0]
        if steps.size:
            return float(steps.min())
    return max(float(piece.t1 - piece.t0), 1e-300)


@dataclass(frozen=True)
class Rounding:
    """Rounding scales of a trajectory: largest coordinate X (m), derivative bounds D_1..D_4 (``rounding``)."""

    length: float
    bounds: tuple  # (speed, acceleration, jerk, snap)

    def derivative(self, order: int, t: float, h: float) -> float:
        """Rounding of ζ^(order) evaluated at time t on a piece of shortest knot step h."""
        nxt = self.bounds[order] if order < len(self.bounds) else 0.0
        return ROUNDING_FACTOR * EPS * (self.length / h ** order + abs(t) * nxt)


def rounding_of(pieces, prepared) -> Rounding:
    W = np.array([w.position for w in prepared.waypoints], dtype=float)
    X = max(1.0, float(np.abs(W).max()))
    lim = prepared.limits
    vmax = max([float(l.speed) for l in prepared.legs] + [1.0])
    return Rounding(X, (vmax, lim.max_acceleration, lim.max_jerk, lim.max_snap))


def verify_trajectory(traj: Trajectory, prepared, continuity_order: int = 3, eps_corr: float = 1e-3,
                      samples_per_piece: int = 400, ineq_tol: float = 1e-9, eq_tol: float = 1e-9,
                      check_control_points: bool = True) -> VerificationReport:
    """Verify ``traj`` against the PreparedPlan it was planned for; ``piece.segment`` is the 1-based leg index."""
    segs = [p.segment for p in traj.pieces]
    if segs != list(range(1, len(prepared.legs) + 1)):
        rep = VerificationReport(ineq_tol=ineq_tol, eq_tol=eq_tol, passed=False)
        rep.problems.append(f"pieces fly legs {segs}, expected 1..{len(prepared.legs)} once each in order")
        return rep
    return verify_pieces(traj.pieces, prepared, continuity_order, eps_corr, samples_per_piece, ineq_tol, eq_tol,
                         check_control_points)


def verify_pieces(pieces: list, prepared, continuity_order: int = 3, eps_corr: float = 1e-3,
                  samples_per_piece: int = 400, ineq_tol: float = 1e-9, eq_tol: float = 1e-9,
                  check_control_points: bool = True, previous=None, start_state=None,
                  end_at_rest: bool = False, corridor_radii: dict | None = None) -> VerificationReport:
    """Verify a contiguous run of pieces (legs in order, each once) against the PreparedPlan.

    ``previous``: the already verified piece before the run (continuity is checked against it); without it the run
    must start at rest on w_0, or on ``start_state`` (L+1, 3: position, velocity, ... at the first piece's t0, a
    splice). ``end_at_rest``: the last piece must end at rest on its waypoint (a provisional tail, whatever the
    waypoint's type). ``corridor_radii`` {leg: radius} overrides a leg's corridor radius (tighter checks)."""
    rep = VerificationReport(ineq_tol=ineq_tol, eq_tol=eq_tol)
    if not pieces:
        rep.passed = False
        rep.problems.append("no pieces to verify")
        return rep
    W = np.array([w.position for w in prepared.waypoints], dtype=float)
    legs = prepared.legs
    lim = prepared.limits
    bounds = {"acceleration": lim.max_acceleration, "jerk": lim.max_jerk, "snap": lim.max_snap}
    rnd = rounding_of(pieces, prepared)
    corridor_allow = ineq_tol + ROUNDING_FACTOR * EPS * rnd.length
    L = continuity_order

    segs = [p.segment for p in pieces]
    first = segs[0] if previous is None else previous.segment + 1
    if segs != list(range(first, first + len(pieces))) or not (1 <= first and segs[-1] <= len(legs)):
        rep.passed = False
        rep.problems.append(f"pieces fly legs {segs}, expected {first}..{first + len(pieces) - 1} in order")
        return rep

    p0 = pieces[0]
    h0 = _shortest_step(p0)
    if previous is None:
        if start_state is None:  # at rest on w_0
            target = np.zeros((L + 1, 3))
            target[0] = W[p0.segment - 1]
            name, tag = "waypoint_stop", f"waypoint {p0.segment - 1}"
        else:
            target = np.asarray(start_state, dtype=float)[:L + 1]
            name, tag = "start_state", f"splice t={p0.t0:.3f}"
        errs = [np.linalg.norm(p0.evaluate(p0.t0, q) - target[q]) for q in range(L + 1)]
        rep._equality(name, errs, [rnd.derivative(q, p0.t0, h0) for q in range(L + 1)], tag)

    chain = ([previous] if previous is not None else []) + list(pieces)
    for i, piece in enumerate(chain):
        if previous is not None and i == 0:
            continue
        leg = legs[piece.segment - 1]
        w_prev, w_next = W[piece.segment - 1], W[piece.segment]
        hold = leg.hold > 0
        t = _grid(piece, samples_per_piece)
        h = _shortest_step(piece)
        where = f"leg {piece.segment}"
        if hold:  # stationary piece: on its waypoint, at rest, for the whole hold
            errs = [np.abs(piece.evaluate(t, 0) - w_prev).max()]
            errs += [np.abs(piece.evaluate(t, q)).max() for q in range(1, L + 1)]
            rep._equality("hold", errs, [rnd.derivative(q, piece.t1, h) for q in range(L + 1)], where)
            rep._equality("hold", abs((piece.t1 - piece.t0) - leg.hold), ROUNDING_FACTOR * EPS * abs(piece.t1),
                          f"{where}: duration")
        for order, name in DERIVATIVES:
            if hold and name == "speed":
                continue  # ν = 0 there: the "hold" check covers it
            bound = float(leg.speed) if name == "speed" else bounds[name]
            allow = ineq_tol + rnd.derivative(order, piece.t1, h)
            vals = np.linalg.norm(piece.evaluate(t, order), axis=1)
            rep._update(f"{name}/grid", bound - vals.max(), f"{where}, t={t[int(np.argmax(vals))]:.3f}", allow)
            cps = piece.derivative_control_points(order) if check_control_points else None
            if cps is not None:
                rep._update(f"{name}/control_points", bound - np.linalg.norm(cps, axis=1).max(), where, allow)
        # Corridor: a hold piece stays on its waypoint (checked by the stop rule and zero speed).
        if not hold:
            radius = leg.corridor_radius if corridor_radii is None else corridor_radii.get(piece.segment,
                                                                                           leg.corridor_radius)
            pos = piece.evaluate(t, 0)
            m = cylinder_margin(pos, w_prev, w_next, radius, eps_corr)
            rep._update("corridor/grid", m.min(), f"{where}, t={t[int(np.argmin(m))]:.3f}", corridor_allow)
            cps = piece.derivative_control_points(0) if check_control_points else None
            if cps is not None:
                mc = cylinder_margin(np.asarray(cps), w_prev, w_next, radius, eps_corr)
                rep._update("corridor/control_points", mc.min(), where, corridor_allow)
        # Waypoint reached at the end of this piece.
        wp = prepared.waypoints[piece.segment]
        t_end = piece.t1
        pos_end = piece.evaluate(t_end, 0)
        tag = f"waypoint {piece.segment}"
        at_rest = wp.type == "stop" or (end_at_rest and i == len(chain) - 1)
        if at_rest:
            errs = [np.linalg.norm(pos_end - wp.position)]
            errs += [np.linalg.norm(piece.evaluate(t_end, q)) for q in range(1, L + 1)]
            rep._equality("waypoint_stop" if wp.type == "stop" else "provisional_end", errs,
                          [rnd.derivative(q, t_end, h) for q in range(L + 1)], tag)
        elif wp.type == "lock":
            rep._equality("waypoint_lock", np.linalg.norm(pos_end - wp.position), rnd.derivative(0, t_end, h), tag)
        elif wp.type == "sphere":
            cand = [pos_end[None, :], piece.evaluate(t, 0)]
            if i + 1 < len(chain):
                nxt = chain[i + 1]
                cand.append(nxt.evaluate(_grid(nxt, samples_per_piece), 0))
            dist = np.linalg.norm(np.concatenate(cand) - wp.position, axis=1).min()
            rep._update("waypoint_sphere", wp.radius - dist, tag, corridor_allow)
        # Continuity with the previous piece.
        if i > 0:
            prv = chain[i - 1]
            hh = min(h, _shortest_step(prv))
            jumps = [np.linalg.norm(prv.evaluate(prv.t1, q) - piece.evaluate(piece.t0, q)) for q in range(L + 1)]
            allow = [2.0 * rnd.derivative(q, piece.t0, hh) for q in range(L + 1)]
            rep._equality("continuity", jumps + [abs(piece.t0 - prv.t1)],
                          allow + [ROUNDING_FACTOR * EPS * abs(piece.t0)],
                          f"t={prv.t1:.3f} (legs {prv.segment}/{piece.segment})")

    for name, margin in rep.margins.items():
        if margin < -rep.allowance(name):
            rep.passed = False
            rep.problems.append(f"{name} margin {margin:.3g} at {rep.where[name]}")
    return rep
