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
equalities the margin is ``eq_tol − error``. ``passed`` requires every margin ≥ −``ineq_tol`` (rounding only).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .trajectory import Trajectory

DERIVATIVES = ((1, "speed"), (2, "acceleration"), (3, "jerk"), (4, "snap"))
EQUALITIES = ("continuity", "waypoint_stop", "waypoint_lock", "hold")


@dataclass
class VerificationReport:
    margins: dict = field(default_factory=dict)  # constraint name -> worst margin (>0 satisfied)
    where: dict = field(default_factory=dict)  # constraint name -> human-readable location of the worst margin
    passed: bool = True
    ineq_tol: float = 1e-9
    eq_tol: float = 1e-9
    problems: list = field(default_factory=list)

    def worst(self, inequalities_only: bool = False) -> tuple[str, float]:
        """(name, margin) of the tightest constraint; ``inequalities_only`` skips the equality checks, whose margin
        is always about eq_tol, to show how close the trajectory rides its bounds."""
        names = [n for n in self.margins if not (inequalities_only and n in EQUALITIES)]
        if not names:
            return ("none", float("inf"))
        name = min(names, key=lambda n: self.margins[n])
        return name, self.margins[name]

    def max_error(self, name: str) -> float:
        """Largest error of an equality check (continuity, waypoint_stop, waypoint_lock, hold)."""
        return self.eq_tol - self.margins[name] if name in self.margins else 0.0

    def _update(self, name: str, margin: float, where: str):
        margin = float(margin)
        if name not in self.margins or margin < self.margins[name]:
            self.margins[name] = margin
            self.where[name] = where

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


def _cylinder_margin(points: np.ndarray, w_prev, w_next, radius: float, eps_corr: float) -> np.ndarray:
    axis = w_next - w_prev
    d = np.linalg.norm(axis)
    u = axis / d
    rel = points - w_prev
    along = rel @ u
    lateral = np.linalg.norm(rel - along[:, None] * u[None, :], axis=1)
    return np.minimum.reduce([radius - lateral, along + eps_corr, d + eps_corr - along])


def verify_trajectory(traj: Trajectory, prepared, continuity_order: int = 3, eps_corr: float = 1e-3,
                      samples_per_piece: int = 400, ineq_tol: float = 1e-9, eq_tol: float = 1e-9,
                      check_control_points: bool = True) -> VerificationReport:
    """Verify ``traj`` against the PreparedPlan it was planned for; ``piece.segment`` is the 1-based leg index."""
    rep = VerificationReport(ineq_tol=ineq_tol, eq_tol=eq_tol)
    W = np.array([w.position for w in prepared.waypoints], dtype=float)
    legs = prepared.legs
    lim = prepared.limits
    bounds = {"acceleration": lim.max_acceleration, "jerk": lim.max_jerk, "snap": lim.max_snap}

    segs = [p.segment for p in traj.pieces]
    if segs != list(range(1, len(legs) + 1)):
        rep.passed = False
        rep.problems.append(f"pieces fly legs {segs}, expected 1..{len(legs)} once each in order")
        return rep

    # Start at rest on w_0.
    err0 = max(np.linalg.norm(traj.evaluate(traj.pieces[0].t0, 0) - W[0]),
               *(np.linalg.norm(traj.pieces[0].evaluate(traj.pieces[0].t0, q)) for q in range(1, continuity_order + 1)))
    rep._update("waypoint_stop", eq_tol - err0, "waypoint 0")

    for i, piece in enumerate(traj.pieces):
        leg = legs[piece.segment - 1]
        w_prev, w_next = W[piece.segment - 1], W[piece.segment]
        hold = leg.hold > 0
        t = _grid(piece, samples_per_piece)
        where = f"leg {piece.segment}"
        # Derivative bounds: grid and derivative control points.
        if hold:  # stationary piece: on its waypoint, at rest, for the whole hold
            err = max(np.abs(piece.evaluate(t, 0) - w_prev).max(),
                      *(np.abs(piece.evaluate(t, q)).max() for q in range(1, continuity_order + 1)))
            rep._update("hold", eq_tol - err, where)
            if abs((piece.t1 - piece.t0) - leg.hold) > 1e-9:
                rep._update("hold", -abs((piece.t1 - piece.t0) - leg.hold), f"{where}: duration")
        for order, name in DERIVATIVES:
            if hold and name == "speed":
                continue  # ν = 0 there: the "hold" check covers it
            bound = float(leg.speed) if name == "speed" else bounds[name]
            vals = np.linalg.norm(piece.evaluate(t, order), axis=1)
            rep._update(f"{name}/grid", bound - vals.max(), f"{where}, t={t[int(np.argmax(vals))]:.3f}")
            cps = piece.derivative_control_points(order) if check_control_points else None
            if cps is not None:
                rep._update(f"{name}/control_points", bound - np.linalg.norm(cps, axis=1).max(), where)
        # Corridor: a hold piece stays on its waypoint (checked by the stop rule and zero speed).
        if not hold:
            pos = piece.evaluate(t, 0)
            m = _cylinder_margin(pos, w_prev, w_next, leg.corridor_radius, eps_corr)
            rep._update("corridor/grid", m.min(), f"{where}, t={t[int(np.argmin(m))]:.3f}")
            cps = piece.derivative_control_points(0) if check_control_points else None
            if cps is not None:
                mc = _cylinder_margin(np.asarray(cps), w_prev, w_next, leg.corridor_radius, eps_corr)
                rep._update("corridor/control_points", mc.min(), where)
        # Waypoint reached at the end of this piece.
        wp = prepared.waypoints[piece.segment]
        t_end = piece.t1
        pos_end = piece.evaluate(t_end, 0)
        tag = f"waypoint {piece.segment}"
        if wp.type == "stop":
            err = max(np.linalg.norm(pos_end - wp.position),
                      *(np.linalg.norm(piece.evaluate(t_end, q)) for q in range(1, continuity_order + 1)))
            rep._update("waypoint_stop", eq_tol - err, tag)
        elif wp.type == "lock":
            rep._update("waypoint_lock", eq_tol - np.linalg.norm(pos_end - wp.position), tag)
        elif wp.type == "sphere":
            cand = [pos_end[None, :], piece.evaluate(t, 0)]
            if i + 1 < len(traj.pieces):
                nxt = traj.pieces[i + 1]
                cand.append(nxt.evaluate(_grid(nxt, samples_per_piece), 0))
            dist = np.linalg.norm(np.concatenate(cand) - wp.position, axis=1).min()
            rep._update("waypoint_sphere", wp.radius - dist, tag)
        # Continuity with the next piece.
        if i + 1 < len(traj.pieces):
            nxt = traj.pieces[i + 1]
            jumps = [np.linalg.norm(piece.evaluate(piece.t1, q) - nxt.evaluate(nxt.t0, q))
                     for q in range(continuity_order + 1)]
            gap = abs(nxt.t0 - piece.t1)
            rep._update("continuity", eq_tol - max(max(jumps), gap), f"t={piece.t1:.3f} (legs {piece.segment}/{nxt.segment})")

    for name, margin in rep.margins.items():
        if margin < -ineq_tol:
            rep.passed = False
            rep.problems.append(f"{name} margin {margin:.3g} at {rep.where[name]}")
    return rep
