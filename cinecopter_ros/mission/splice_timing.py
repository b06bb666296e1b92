"""When a live amendment can take over (interfaces.md §2.1): the drone's trajectory time, extrapolated from the
mission's feedback, and a splice time far enough ahead for the planner's own measured latency."""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

#: Trajectory-time margin (s) between the splice and the drone when the splice is published: the executor takes it
#: on its next tick (10 ms) after DDS delivers it.
PUBLISH_MARGIN = 0.3
#: The planner's latency is multiplied by this before it is turned into trajectory time.
LATENCY_SAFETY = 2.0
#: The time limits (wall s) a splice's first window may get: a few only, each being a solver object of its own.
SPLICE_BUDGETS_S = (0.25, 0.5, 1.0, 2.0, 4.0)
#: Wall seconds of feedback the mission's pace is measured over.
PACE_WINDOW_S = 1.0


def splice_budget(wall_left: float, timeout_s: float) -> float:
    """The time limit of a splice's first-window solves: the smallest of SPLICE_BUDGETS_S that covers the wall time
    left before the drone reaches the splice (``timeout_s`` beyond them), never above the planner's ``timeout_s``. A
    solve that runs longer plans a splice already flown past; stopped, it leaves time for a later splice."""
    covering = [b for b in SPLICE_BUDGETS_S if b >= wall_left]
    return min(covering[0] if covering else float(timeout_s), float(timeout_s))


@dataclass
class MissionClock:
    """The trajectory time of the mission in flight from its feedback (plan id, trajectory time, at wall time).

    The graph may run faster than real time: the rate of trajectory time per wall second is measured over the
    feedbacks of the last ``PACE_WINDOW_S`` wall seconds rather than assumed (a spliced plan's trajectory time
    goes on from the plan it replaces, so the plan id does not matter). Why a window and not the last two
    feedbacks: on a loaded machine feedbacks delivered late arrive bunched, and two of them 0.1 s of trajectory
    time apart that arrive 5 ms apart give 20 times the pace, with which a live amendment's earliest splice is
    extrapolated.
    """

    stale_after: float = 1.5  # wall s without feedback: no mission in flight
    plan_id: str = ""
    trajectory_time: float = 0.0
    wall: float | None = None
    rate: float = 1.0
    _advances: deque = field(default_factory=deque, repr=False)  # (wall s, trajectory s) between feedbacks

    def on_feedback(self, plan_id: str, trajectory_time: float, wall: float) -> None:
        if self.wall is not None and wall > self.wall:
            dtraj, dwall = trajectory_time - self.trajectory_time, wall - self.wall
            if dtraj > 0:  # a hold (0) or a restart (< 0) says nothing of the pace
                self._advances.append((dwall, dtraj))
                span = sum(w for w, _ in self._advances)
                while len(self._advances) > 1 and span - self._advances[0][0] >= PACE_WINDOW_S:
                    span -= self._advances.popleft()[0]
                if span > 1e-3:
                    self.rate = min(max(sum(t for _, t in self._advances) / span, 0.05), 100.0)
        self.plan_id, self.trajectory_time, self.wall = plan_id, float(trajectory_time), wall

    def flying(self, wall: float) -> bool:
        return self.wall is not None and wall - self.wall < self.stale_after

    def now(self, wall: float) -> float:
        """The trajectory time the drone flies at ``wall`` (extrapolated)."""
        if self.wall is None:
            return 0.0
        return self.trajectory_time + self.rate * max(0.0, wall - self.wall)

    def earliest_splice(self, wall: float, latency_s: float) -> float:
        """The earliest splice time a plan whose first window takes ``latency_s`` wall seconds can meet."""
        return self.now(wall) + self.rate * LATENCY_SAFETY * latency_s + PUBLISH_MARGIN

    def wall_left(self, wall: float, splice_time: float) -> float:
        """Wall seconds from ``wall`` during which a splice at ``splice_time`` can still be published in time: what
        planning it may take (a solve that runs longer plans a splice the drone has already passed)."""
        return max(0.0, (splice_time - PUBLISH_MARGIN / 2 - self.now(wall)) / self.rate)

    def in_time(self, wall: float, splice_time: float) -> bool:
        """Whether a splice published at ``wall`` reaches the executor before the drone reaches it."""
        return self.wall_left(wall, splice_time) > 0.0
