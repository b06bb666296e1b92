"""Trajectory planner node: plans the active flight plan in receding horizon while the drone flies it.

Each accepted plan on /flight_plan/active becomes a stream (``planning.streaming.plan_stream``, thesis §3.7.3):
its first verified window is published on /trajectory/active at once (state `ready` on /trajectory/status), then
each later window, with ``committed``, ``complete`` (interfaces.md §2.1). ``horizon: 0`` plans each plan whole (one
publication). Planning runs in a worker thread that steps the unfinished streams in turn, newest first, so a plan
flown keeps being planned ahead of the drone while the next one is prepared.

A plan the server activated live (its ``amends``: the plan in flight) is spliced: the worker picks a splice time on
the trajectory flown, ahead of the drone (whose trajectory time it follows on the mission's feedback) by its own
measured planning latency, plans the amended plan from the reference state there (a constrained start) and publishes
it with ``splice_from``/``splice_time``. A splice that cannot be planned in time, or that would change the waypoint
the drone flies towards, leaves the flight unchanged and says why (state `failed` for the amended plan id).
"""
from __future__ import annotations

import dataclasses
import sys
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass

import numpy as np
from nav_msgs.msg import Path
from rclpy.node import Node

from cinecopter_msgs.action import ExecuteMission
from cinecopter_msgs.msg import FlightPlan, PlanningStatus
from cinecopter_msgs.msg import Trajectory as TrajectoryMsg
from cinecopter_ros.flightplan.accepted import AcceptedPlan
from cinecopter_ros.mission.amendment import SplicePoint, splice_point, waypoint_passage
from cinecopter_ros.mission.splice_timing import MissionClock, splice_budget
from cinecopter_ros.mission.updates import TrajectoryUpdate
from cinecopter_ros.planning.backends import BACKENDS, PlannerSettings
from cinecopter_ros.planning.streaming import StartState, plan_stream
from cinecopter_ros.ros.flightplan_msgs import plan_from_msg
from cinecopter_ros.ros.qos import LATCHED, STREAM
from cinecopter_ros.ros.runner import run_node
from cinecopter_ros.ros.trajectory_msgs import trajectory_to_msg, trajectory_to_path

#: Unfinished streams kept (the newest ones); an older one is dropped when a newer plan needs the room.
MAX_STREAMS = 4
#: /trajectory/path is re-sampled every this many steps of a stream (and on its first and last).
PATH_EVERY = 10


@dataclass
class Stream:
    """One plan being planned: its updates, the latest one published, and what it splices (if anything)."""

    plan: AcceptedPlan
    updates: object  # Iterator[StreamUpdate]
    started: float  # monotonic s
    splice_from: str = ""
    splice_time: float = 0.0
    latest: TrajectoryUpdate | None = None
    steps: int = 0
    solve_time: float = 0.0
    done: bool = False
    paused: bool = False  # replaced by a splice: planned further only for a later splice of it

    @property
    def live(self) -> bool:
        return not self.done and not self.paused

    @property
    def plan_id(self) -> str:
        return self.plan.plan_id


class TrajectoryPlannerNode(Node):
    def __init__(self, **options):
        super().__init__("trajectory_planner", **options)
        self.backend = str(self.declare_parameter("backend", "bspline").value)
        if self.backend not in BACKENDS:
            raise ValueError(f"parameter backend: {self.backend!r} is not one of {sorted(BACKENDS)}")
        self.settings = PlannerSettings(
            horizon=int(self.declare_parameter("horizon", 0).value),
            control_points=int(self.declare_parameter("control_points", 11).value),
            timeout_s=float(self.declare_parameter("timeout_s", 10.0).value),
            wind=tuple(float(v) for v in self.declare_parameter("wind", [0.0, 0.0, 0.0]).value),
            dense_safe=bool(self.declare_parameter("dense_safe", False).value),
        )
        self.path_dt = float(self.declare_parameter("path_dt", 0.1).value)
        self.status_pub = self.create_publisher(PlanningStatus, "/trajectory/status", LATCHED)
        self.traj_pub = self.create_publisher(TrajectoryMsg, "/trajectory/active", LATCHED)
        self.path_pub = self.create_publisher(Path, "/trajectory/path", LATCHED)
        self.pending: FlightPlan | None = None
        self.wake = threading.Condition()
        self.stopping = False
        self.streams: list[Stream] = []  # newest first (worker thread only)
        self.clock = MissionClock()  # under self.wake
        # wall seconds of the recent horizon steps and splices: what a splice must leave room for
        self.step_times: deque = deque(maxlen=8)
        self.worker = threading.Thread(target=self._work, name="planner", daemon=True)
        self.worker.start()
        self.create_subscription(FlightPlan, "/flight_plan/active", self.on_plan, LATCHED)
        # the drone's trajectory time, for splices (10 Hz feedback of the executor's action)
        self.create_subscription(ExecuteMission.Impl.FeedbackMessage, "/mission/execute/_action/feedback",
                                 self.on_feedback, STREAM)

    def on_plan(self, msg: FlightPlan) -> None:
        with self.wake:
            self.pending = msg  # only the newest: two amendments in quick succession, the last one wins
            self.wake.notify()

    def on_feedback(self, msg) -> None:
        with self.wake:
            self.clock.on_feedback(msg.feedback.plan_id, msg.feedback.trajectory_time, time.monotonic())

    def _status(self, plan_id: str, state: str, message: str, solve_time: float = 0.0, steps: int = 0) -> None:
        msg = PlanningStatus(plan_id=plan_id, state=state, message=message, backend=self.backend,
                             solve_time=float(solve_time), steps=int(steps))
        msg.header.stamp = self.get_clock().now().to_msg()
        self.status_pub.publish(msg)
        # one call site per severity: rclpy refuses a call site whose severity changes ("Logger severity cannot be
        # changed between calls"), which turned a failed plan after a good one into an internal error
        if state == PlanningStatus.STATE_FAILED:
            self.get_logger().error(f"{plan_id}: {state}: {message}")
        else:
            self.get_logger().info(f"{plan_id}: {state}: {message}")

    # -- worker -------------------------------------------------------------------------------------------------
    def _work(self) -> None:
        while True:
            with self.wake:
                while self.pending is None and not self.stopping and not any(s.live for s in self.streams):
                    self.wake.wait()
                if self.stopping:
                    return
                plan, self.pending = self.pending, None
            try:
                if plan is not None:
                    self._start(plan)
                else:
                    self._advance()
            except Exception as exc:  # never let one plan kill the planner
                self.get_logger().error(traceback.format_exc())
                plan_id = plan.plan_id if plan is not None else "?"
                self._status(plan_id, PlanningStatus.STATE_FAILED, f"internal error: {type(exc).__name__}: {exc}")

    def _settings(self, plan: AcceptedPlan) -> PlannerSettings:
        return dataclasses.replace(self.settings, drone=plan.drone)

    def _start(self, msg: FlightPlan) -> None:
        """A new active plan: a splice when the server activated it live, else a stream from its start."""
        self._status(msg.plan_id, PlanningStatus.STATE_PLANNING, f"{self.backend} backend")
        try:
            plan = plan_from_msg(msg)
        except ValueError as exc:
            self._status(msg.plan_id, PlanningStatus.STATE_FAILED, str(exc))
            return
        if msg.amends:
            self._splice(plan, msg.amends)
            return
        stream = Stream(plan, plan_stream(self.backend, plan.prepared, self._settings(plan)), time.monotonic())
        if self._step(stream):
            self._keep(stream)

    @property
    def latency_s(self) -> float:
        """The planning latency a splice must leave room for: the median of the recent steps (the splice timing
        doubles it, and retries once from a later splice when a window took longer)."""
        return float(np.median(self.step_times)) if self.step_times else 0.5

    def _keep(self, stream: Stream) -> None:
        self.streams = [s for s in self.streams if s.plan_id != stream.plan_id]
        self.streams.insert(0, stream)
        del self.streams[MAX_STREAMS:]

    def _advance(self) -> None:
        """One step of the oldest unfinished stream that is behind (round robin, newest plans first)."""
        live = [s for s in self.streams if s.live]
        if live:
            self._step(min(live, key=lambda s: s.steps))

    def _step(self, stream: Stream) -> bool:
        """Plan and publish the next window of ``stream``; False when it failed (status says why)."""
        try:
            update = next(stream.updates)
        except StopIteration:
            stream.done = True
            return stream.latest is not None
        stream.steps += 1
        stream.solve_time += update.step_time_s
        self.step_times.append(update.step_time_s)
        traj = update.trajectory
        if traj is None:
            stream.done = True
            self._status(stream.plan_id, PlanningStatus.STATE_FAILED, update.message, stream.solve_time, stream.steps)
            return False
        stream.done = update.complete
        msg = trajectory_to_msg(traj, stream.plan_id, margins=update.margins, solve_time=stream.solve_time,
                                iterations=update.iterations, dense_excess=update.dense_excess,
                                committed=update.committed, complete=update.complete,
                                splice_from=stream.splice_from, splice_time=stream.splice_time)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.traj_pub.publish(msg)
        stream.latest = TrajectoryUpdate(stream.plan_id, traj, update.committed, update.complete,
                                         stream.splice_from, stream.splice_time)
        if stream.steps == 1 or update.complete or stream.steps % PATH_EVERY == 0:
            path = trajectory_to_path(traj, self.path_dt, stamp_offset=traj.pieces[0].t0 if stream.splice_from else 0.0)
            path.header.stamp = msg.header.stamp
            self.path_pub.publish(path)
        fallback = " (fallback)" if update.fallback else ""
        what = "complete" if update.complete else f"{update.committed}/{len(traj.pieces)} pieces committed"
        splice = f"; splices {stream.splice_from} at t = {stream.splice_time:.2f} s" if stream.splice_from else ""
        self._status(stream.plan_id, PlanningStatus.STATE_READY,
                     f"{traj.duration:.2f} s{fallback}, {what} after {stream.steps} horizon step(s) "
                     f"({time.monotonic() - stream.started:.3f} s since activation); {update.message}{splice}",
                     stream.solve_time, stream.steps)
        return True

    # -- live amendments ----------------------------------------------------------------------------------------
    def _base(self, amends: str) -> tuple[Stream | None, Stream | None]:
        """(stream of the trajectory to splice, the splice it would replace): the amended plan replaces a splice the
        drone has not reached yet (the last amendment wins, never a mix), else it splices the plan flown."""
        by_id = {s.plan_id: s for s in self.streams}
        base = by_id.get(amends)
        if base is not None and base.splice_from and base.splice_from in by_id:
            with self.wake:
                ahead = self.clock.now(time.monotonic()) < base.splice_time
            if ahead:
                return by_id[base.splice_from], base
        return base, None

    def _splice(self, plan: AcceptedPlan, amends: str) -> None:
        refuse = lambda why: self._status(plan.plan_id, PlanningStatus.STATE_FAILED,  # noqa: E731
                                          f"live amendment of {amends} not spliced, the flight goes on unchanged: {why}")
        with self.wake:
            flying = self.clock.flying(time.monotonic())
        base, replaced = self._base(amends)
        if base is None or base.latest is None or not flying:
            refuse(f"no trajectory of {amends} in flight here" if flying else "no mission in flight")
            return
        for attempt in (1, 2):  # a second try from a later splice when the first found nothing or came too late
            started = time.monotonic()
            # the splice must fall on a waypoint passage the base plan has committed (a mid-leg splice has only a
            # brake-to-rest guess, which IPOPT often cannot repair): plan the base ahead first if needed
            while True:
                with self.wake:
                    earliest = self.clock.earliest_splice(time.monotonic(), self.latency_s)
                passage = waypoint_passage(base.latest.trajectory, earliest)
                if base.done or base.latest.committed_end >= (earliest if passage is None else passage) - 1e-9:
                    break
                self._step(base)
            point = splice_point(base.latest, base.plan, plan, earliest)
            if isinstance(point, str):
                refuse(point)
                return
            planning = time.monotonic()
            with self.wake:
                left = self.clock.wall_left(planning, point.time)
            settings = dataclasses.replace(self._settings(plan),
                                           first_timeout_s=splice_budget(left, self.settings.timeout_s))
            stream = Stream(plan, plan_stream(self.backend, plan.prepared, settings, start=_start_state(point)),
                            started, splice_from=base.plan_id, splice_time=point.time)
            first = next(stream.updates, None)
            latency = time.monotonic() - planning
            self.step_times.append(latency)
            with self.wake:
                in_time = self.clock.in_time(time.monotonic(), point.time)
                now = self.clock.now(time.monotonic())
            found = first is not None and first.trajectory is not None
            if found and in_time:
                break
            if not found and attempt == 2:
                refuse(f"the planner found no trajectory from the splice at t = {point.time:.2f} s within "
                       f"{settings.first_timeout_s:g} s" + (f": {first.message}" if first is not None else ""))
                return
            if attempt == 2:
                refuse(f"the splice at t = {point.time:.2f} s could not be planned in time ({latency:.2f} s of "
                       f"planning; the drone is at t = {now:.2f} s)")
                return
        stream.updates = _prepend(first, stream.updates)
        if self._step(stream):
            if replaced is not None:
                replaced.done = True  # the last amendment wins
            base.paused = True  # replaced from the splice on: nothing more of it is flown
            self._keep(stream)

    def close(self) -> None:
        with self.wake:
            self.stopping = True
            self.wake.notify()


def _start_state(point: SplicePoint) -> StartState:
    p, v, a, j = point.state
    return StartState(time=point.time, position=p, velocity=v, acceleration=a, jerk=j, leg=point.leg,
                      following=point.following)


def _prepend(first, rest):
    yield first
    yield from rest


#: The class nodes/container.py builds when it composes this node into one process with others.
NODE = TrajectoryPlannerNode


def main(args=None) -> int:
    return run_node(TrajectoryPlannerNode, args)


if __name__ == "__main__":
    sys.exit(main())
