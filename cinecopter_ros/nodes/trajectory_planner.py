"""Trajectory planner node: plans the active flight plan with the backend of its `backend` parameter.

Planning runs in a worker thread, so the node keeps answering while IPOPT works; a plan that arrives during planning
is planned next (only the newest one). A plan that cannot be solved yields the feasible fallback (flagged) or
`failed` with the reason, and the last good trajectory stays published under its own plan id.
"""
from __future__ import annotations

import dataclasses
import sys
import threading
import time
import traceback

from nav_msgs.msg import Path
from rclpy.node import Node

from cinecopter_msgs.msg import FlightPlan, PlanningStatus
from cinecopter_msgs.msg import Trajectory as TrajectoryMsg
from cinecopter_ros.planning.backends import BACKENDS, PlannerSettings, plan_with
from cinecopter_ros.ros.flightplan_msgs import prepared_from_msg
from cinecopter_ros.ros.qos import LATCHED
from cinecopter_ros.ros.runner import run_node
from cinecopter_ros.ros.trajectory_msgs import trajectory_to_msg, trajectory_to_path


class TrajectoryPlannerNode(Node):
    def __init__(self):
        super().__init__("trajectory_planner")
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
        self.worker = threading.Thread(target=self._work, name="planner", daemon=True)
        self.worker.start()
        self.create_subscription(FlightPlan, "/flight_plan/active", self.on_plan, LATCHED)

    def on_plan(self, msg: FlightPlan) -> None:
        with self.wake:
            self.pending = msg
            self.wake.notify()

    def _status(self, plan_id: str, state: str, message: str, solve_time: float = 0.0) -> None:
        msg = PlanningStatus(plan_id=plan_id, state=state, message=message, backend=self.backend,
                             solve_time=float(solve_time))
        msg.header.stamp = self.get_clock().now().to_msg()
        self.status_pub.publish(msg)
        # one call site per severity: rclpy refuses a call site whose severity changes ("Logger severity cannot be
        # changed between calls"), which turned a failed plan after a good one into an internal error
        if state == PlanningStatus.STATE_FAILED:
            self.get_logger().error(f"{plan_id}: {state}: {message}")
        else:
            self.get_logger().info(f"{plan_id}: {state}: {message}")

    def _work(self) -> None:
        while True:
            with self.wake:
                while self.pending is None and not self.stopping:
                    self.wake.wait()
                if self.stopping:
                    return
                plan, self.pending = self.pending, None
            try:
                self._plan(plan)
            except Exception as exc:  # never let one plan kill the planner
                self.get_logger().error(traceback.format_exc())
                self._status(plan.plan_id, PlanningStatus.STATE_FAILED, f"internal error: {type(exc).__name__}: {exc}")

    def _plan(self, plan: FlightPlan) -> None:
        self._status(plan.plan_id, PlanningStatus.STATE_PLANNING, f"{self.backend} backend")
        started = time.monotonic()
        try:
            prepared = prepared_from_msg(plan)
        except ValueError as exc:
            self._status(plan.plan_id, PlanningStatus.STATE_FAILED, str(exc))
            return
        outcome = plan_with(self.backend, prepared, dataclasses.replace(self.settings, drone=plan.drone))
        elapsed = time.monotonic() - started
        if outcome.trajectory is None:
            self._status(plan.plan_id, PlanningStatus.STATE_FAILED, outcome.message, elapsed)
            return
        msg = trajectory_to_msg(outcome.trajectory, plan.plan_id, margins=outcome.margins, solve_time=elapsed,
                                iterations=outcome.iterations, dense_excess=outcome.dense_excess)
        msg.header.stamp = self.get_clock().now().to_msg()
        path = trajectory_to_path(outcome.trajectory, self.path_dt)
        path.header.stamp = msg.header.stamp
        self.traj_pub.publish(msg)
        self.path_pub.publish(path)
        note = " (fallback)" if outcome.trajectory.fallback else ""
        self._status(plan.plan_id, PlanningStatus.STATE_READY,
                     f"{outcome.trajectory.duration:.2f} s{note}; {outcome.message}", elapsed)

    def close(self) -> None:
        with self.wake:
            self.stopping = True
            self.wake.notify()


def main(args=None) -> int:
    return run_node(TrajectoryPlannerNode, args)


if __name__ == "__main__":
    sys.exit(main())
