"""Flight-plan server node: validates, stores and serves flight plans; latches the active one (docs/ros-interfaces.md).

A rejected plan changes nothing. Accepted plans are written atomically to the store directory before the client
hears "accepted", so a restart (even after kill -9) serves the same plans and the same active plan. Each plan is
validated once (on submit, or when a restarted server first serves it); the other nodes read its message.

Live amendments (interfaces.md §2.1): a plan activated with ``live`` during a mission must agree with the plan in
flight on every waypoint up to the one the drone flies towards, which the server follows on the mission's feedback;
otherwise it is refused with the reason and nothing changes. Accepted, it is latched with ``amends`` = the plan it
takes over from, and the planner splices it into the flight.
"""
from __future__ import annotations

import sys
import time

from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from cinecopter_msgs.action import ExecuteMission
from cinecopter_msgs.msg import FlightPlan
from cinecopter_msgs.srv import ActivateFlightPlan, GetFlightPlan, ListFlightPlans, SubmitFlightPlan
from cinecopter_ros.flightplan.accepted import disagreement
from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.flightplan.textio import MAX_PLAN_BYTES as MAX_FILE_BYTES
from cinecopter_ros.flightplan.store import PlanStore, StoreError
from cinecopter_ros.paths import run_dir
from cinecopter_ros.ros.flightplan_msgs import plan_to_msg, plan_to_markers
from cinecopter_ros.ros.qos import LATCHED, STREAM
from cinecopter_ros.ros.runner import run_node


class FlightPlanServer(Node):
    def __init__(self, **options):
        super().__init__("flight_plan_server", **options)
        store_dir = self.declare_parameter("store_dir", "").value or str(run_dir() / "plans")
        self.max_waypoints = int(self.declare_parameter("max_waypoints", 500).value)
        self.default_drone = str(self.declare_parameter("default_drone", "bebop2").value)
        self.geofence = {
            "z_min": float(self.declare_parameter("geofence.z_min", 0.0).value),
            "z_max": float(self.declare_parameter("geofence.z_max", 120.0).value),
            "horizontal_radius": float(self.declare_parameter("geofence.horizontal_radius", 1000.0).value),
        }
        self.store = PlanStore.open(store_dir)
        self.validated: dict = {}  # plan id -> ValidationResult of its stored text (validated once)
        self.feedback = None  # latest /mission/execute feedback, and its wall time
        self.feedback_wall = float("-inf")
        self.amends: dict[str, str] = {}  # plan id activated live -> the plan id it took over from
        self.live_head = ""  # the last plan activated live
        self.create_subscription(ExecuteMission.Impl.FeedbackMessage, "/mission/execute/_action/feedback",
                                 self.on_feedback, STREAM)
        self.active_pub = self.create_publisher(FlightPlan, "/flight_plan/active", LATCHED)
        self.markers_pub = self.create_publisher(MarkerArray, "/flight_plan/markers", LATCHED)
        self.create_service(SubmitFlightPlan, "/flight_plan/submit", self.on_submit)
        self.create_service(ListFlightPlans, "/flight_plan/list", self.on_list)
        self.create_service(GetFlightPlan, "/flight_plan/get", self.on_get)
        self.create_service(ActivateFlightPlan, "/flight_plan/activate", self.on_activate)
        self.get_logger().info(f"store {store_dir}: {len(self.store.plans)} plans, active "
                               f"{self.store.active_plan_id or 'none'}")
        if self.store.active_plan_id:
            self.publish_active()

    def _validate(self, text: str):
        return parse_and_validate(text, max_waypoints=self.max_waypoints, geofence=self.geofence,
                                  default_drone=self.default_drone)

    def _result_of(self, plan_id: str):
        """The validation of a stored plan, done once per plan id (None when there is no such plan)."""
        stored = self.store.get(plan_id)
        if stored is None:
            return None
        if plan_id not in self.validated:
            self.validated[plan_id] = self._validate(stored.text)
        return self.validated[plan_id]

    def _message_of(self, plan_id: str, amends: str = "") -> FlightPlan | None:
        stored = self.store.get(plan_id)
        if stored is None:
            return None
        result = self._result_of(plan_id)
        if result.errors:  # a stored plan that no longer validates (profile changed): served as text only
            self.get_logger().warning(f"{plan_id}: no longer valid: {'; '.join(result.errors)}")
            msg = FlightPlan(plan_id=plan_id, name=stored.name, plan_text=stored.text)
            msg.warnings = list(result.errors)
            return msg
        msg = plan_to_msg(result, plan_id=plan_id, text=stored.text)
        msg.amends = amends
        msg.header.stamp = self.get_clock().now().to_msg()
        return msg

    def publish_active(self, amends: str = "") -> None:
        try:
            self._publish_active(amends)
        except Exception as exc:  # the plan is stored and active; a display problem must not take the server down
            self.get_logger().error(f"cannot publish the active plan: {type(exc).__name__}: {exc}")

    def _publish_active(self, amends: str) -> None:
        plan_id = self.store.active_plan_id
        msg = self._message_of(plan_id, amends)
        if msg is None:
            return
        self.active_pub.publish(msg)
        result = self._result_of(plan_id)
        if not result.errors:
            self.markers_pub.publish(plan_to_markers(result, stamp=msg.header.stamp))
        self.get_logger().info(f"active plan {plan_id} ({msg.name})" + (f", live amendment of {amends}" if amends else ""))

    # -- live amendments ----------------------------------------------------------------------------------------
    def on_feedback(self, msg) -> None:
        self.feedback, self.feedback_wall = msg.feedback, time.monotonic()

    def _in_flight(self) -> tuple[str, int] | None:
        """(plan id the flight follows, waypoint the drone flies towards) during a mission, else None. The plan id is
        the last live amendment when the flight is made of it (its splice may still be ahead of the drone)."""
        if self.feedback is None or time.monotonic() - self.feedback_wall > 1.5:
            return None
        flown, head = self.feedback.plan_id, self.live_head
        chain = head
        while chain and chain != flown:
            chain = self.amends.get(chain, "")
        return (head if chain else flown), int(self.feedback.next_waypoint)

    def _live_refusal(self, result) -> tuple[str, str]:
        """('', plan id in flight) when ``result`` (a valid plan) may take over the flight, else (reason, '')."""
        flight = self._in_flight()
        if flight is None:
            return "no mission in flight to amend (activate without live for the next mission)", ""
        flown_id, towards = flight
        flown = self._result_of(flown_id)
        if flown is None or flown.errors:
            return f"the plan in flight ({flown_id}) is not on this server", ""
        why = disagreement(flown.plan, result.plan, towards)
        if why:
            return f"refused: it would change the flown part of {flown_id}: {why}", ""
        return "", flown_id

    def _took_over(self, plan_id: str, flown_id: str) -> None:
        self.amends[plan_id], self.live_head = flown_id, plan_id

    def on_submit(self, request, response):
        response.accepted = False
        text = request.plan_text
        if len(text.encode("utf-8", errors="replace")) > MAX_FILE_BYTES:
            response.errors = [f"plan text is over the {MAX_FILE_BYTES}-byte (1 MiB) limit"]
            return response
        try:
            result = self._validate(text)
        except Exception as exc:  # never let a plan crash the server
            response.errors = [f"internal error while validating: {type(exc).__name__}: {exc}"]
            return response
        response.warnings = list(result.warnings)
        if result.errors:
            response.errors = list(result.errors)
            return response
        flown_id = ""
        if request.activate and request.live:
            reason, flown_id = self._live_refusal(result)
            if reason:
                response.errors = [f"live amendment {reason}"]
                return response
        try:
            response.plan_id = self.store.add(result.plan.name, text, activate=request.activate)
        except OSError as exc:
            response.errors = [f"plan store: cannot write: {exc}"]
            return response
        self.validated[response.plan_id] = result
        response.accepted = True
        self.get_logger().info(f"accepted {response.plan_id} ({result.plan.name}), {len(result.warnings)} warnings")
        if flown_id:
            self._took_over(response.plan_id, flown_id)
        if request.activate:
            self.publish_active(flown_id)
        return response

    def on_list(self, request, response):
        response.plan_ids = list(self.store.plans)
        response.names = [p.name for p in self.store.plans.values()]
        response.active_plan_id = self.store.active_plan_id
        return response

    def on_get(self, request, response):
        msg = self._message_of(request.plan_id)
        response.found = msg is not None
        if msg is not None:
            response.plan = msg
            response.plan_text = msg.plan_text
        return response

    def on_activate(self, request, response):
        if request.plan_id not in self.store.plans:
            response.success = False
            response.message = f"no plan {request.plan_id!r}"
            return response
        flown_id = ""
        if request.live:
            result = self._result_of(request.plan_id)
            reason, flown_id = ("it no longer validates: " + "; ".join(result.errors), "") if result.errors else \
                self._live_refusal(result)
            if reason:
                response.success, response.message = False, f"live amendment {reason}"
                return response
        try:
            self.store.activate(request.plan_id)
        except OSError as exc:
            response.success = False
            response.message = f"plan store: cannot write: {exc}"
            return response
        response.success = True
        if flown_id:
            self._took_over(request.plan_id, flown_id)
            response.message = f"{request.plan_id} is active and takes over the flight of {flown_id}"
        else:
            response.message = f"{request.plan_id} is active (a mission under way keeps its plan until it ends)"
        self.publish_active(flown_id)
        return response


#: The class nodes/container.py builds when it composes this node into one process with others.
NODE = FlightPlanServer


def main(args=None) -> int:
    try:
        return run_node(FlightPlanServer, args)
    except StoreError as exc:
        print(f"fatal: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
