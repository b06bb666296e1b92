"""Where a live amendment takes over the trajectory flown (interfaces.md §2.1, thesis §3.7.3's constrained start)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cinecopter_ros.flightplan.accepted import AcceptedPlan, disagreement
from cinecopter_ros.mission.updates import TrajectoryUpdate
from cinecopter_ros.planning.streaming import at_waypoint


#: Relative speed excess tolerated at the splice (the planner's own verification tolerance is of this order).
SPEED_TOLERANCE = 1e-6


@dataclass(frozen=True)
class SplicePoint:
    """The splice: trajectory time on the replaced trajectory, the reference state there (rows p, v, a, j, ENU) and
    the 1-based leg the drone flies then (the same leg of the amended plan)."""

    time: float
    state: tuple  # four (3,) arrays
    leg: int
    following: tuple = ()  # the replaced trajectory's pieces from the splice on: the planner's first guess


def waypoint_passage(trajectory, t: float) -> float | None:
    """The first instant >= t at which ``trajectory`` passes a waypoint into a flight leg (a piece boundary not
    followed by a hold), or None. A splice there restarts the horizon from a constrained waypoint, as each
    horizon step does, and the pieces flown after it are the first window's guess (a splice in mid-leg has only a
    brake-to-rest guess, which leaves the corridor when the drone cannot stop before the waypoint)."""
    pieces = trajectory.pieces
    for a, b in zip(pieces, pieces[1:]):
        if a.t1 >= t - 1e-9 and getattr(b, "kind", "bspline") != "hold" and b.segment != a.segment:
            return float(a.t1)
    return None


def splice_point(base: TrajectoryUpdate, flown: AcceptedPlan, amended: AcceptedPlan,
                 earliest: float) -> SplicePoint | str:
    """The splice at ``earliest`` on ``base`` (the latest trajectory of the plan flown), or why there is none: the
    flight ends first, or the amendment changes the waypoint the drone flies towards by then."""
    t = max(earliest, float(base.trajectory.pieces[0].t0))
    passage = waypoint_passage(base.trajectory, t)
    # the committed end itself is a passage the next horizon step restarts from: committed for good too
    if passage is not None and passage <= base.committed_end + 1e-9:
        t = passage
    if t >= base.end:
        return (f"too late: the trajectory of {base.plan_id} ends at t = {base.end:.2f} s, before the earliest "
                f"splice this planner can meet (t = {t:.2f} s)")
    leg, following = base.trajectory.after(t)
    why = disagreement(flown.plan, amended.plan, leg)
    if why:
        return f"too late to splice before waypoint {leg} (the drone flies towards it at t = {t:.2f} s): {why}"
    values = base.trajectory.derivatives(t, 4)
    flight_leg = amended.prepared.legs[leg - 1].hold == 0
    if t != passage and flight_leg and at_waypoint(amended.prepared, leg, values[0]):
        return (f"too late: the drone reaches waypoint {leg} at the earliest splice (t = {t:.2f} s), with no later "
                f"waypoint passage planned to splice at")
    speed, allowed = float(np.linalg.norm(values[1])), float(amended.prepared.legs[leg - 1].speed)
    if flight_leg and speed > allowed * (1 + SPEED_TOLERANCE):
        return (f"the drone flies leg {leg} at {speed:.2f} m/s at the earliest splice (t = {t:.2f} s), above that "
                f"leg's amended speed {allowed:.2f} m/s: amend the speed of the legs after it")
    return SplicePoint(t, tuple(values[i] for i in range(4)), leg, following)
