"""Camera controller node: NMFC heading + smoothed camera references (thesis §5.2-5.3), one message per setpoint.

Latches /flight_plan/active and /trajectory/active by plan id (:class:`cinecopter_ros.mission.latch.FlightLatch`, as
the mission executor: a live amendment's trajectory joined to the one it splices); on each
/mission/flat_setpoint (100 Hz of sim time) of a plan whose trajectory it has, steps the core
:class:`cinecopter_ros.camera.controller.CameraController` at the setpoint's ``trajectory_time`` and publishes
/camera/heading_reference and /camera/reference with the setpoint's stamp. Without a plan or trajectory for the
setpoint it says so (throttled) and keeps the camera still at its last heading (the setpoint's heading at first).
A new plan starts its virtual model from the current heading, so the camera never jumps; a node (re)started mid-flight
starts from the setpoint's heading (what the autopilot flew meanwhile) and the flown camera orientation (/camera/pose).
"""
from __future__ import annotations

import math
import sys
import threading

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node

from cinecopter_msgs.msg import CameraReference, FlatSetpoint, FlightPlan, HeadingReference
from cinecopter_msgs.msg import Trajectory as TrajectoryMsg
from cinecopter_ros.angles import wrap_angle
from cinecopter_ros.camera.controller import CameraController, CameraControlConfig
from cinecopter_ros.camera.subject import SubjectTracker
from cinecopter_ros.profiles import find_config_file, load_profile
from cinecopter_ros.mission.latch import FlightLatch, keeps_references
from cinecopter_ros.ros.flightplan_msgs import plan_from_msg
from cinecopter_ros.ros.intra_process import local_subscribers
from cinecopter_ros.ros.cdr import subscribe_decoded
from cinecopter_ros.ros.stamps import stamp_seconds, to_time_msg
from cinecopter_ros.ros.qos import LATCHED, STREAM
from cinecopter_ros.ros.runner import run_node
from cinecopter_ros.ros.trajectory_msgs import TrajectoryMessageError, update_from_msg
from cinecopter_ros.quaternion import matrix_from_xyzw, xyzw_from_matrix



class CameraControllerNode(Node):
    def __init__(self, **options):
        super().__init__("camera_controller", **options)
        path = str(self.declare_parameter("mpc_config", "").value) or str(find_config_file("camera_mpc.yaml") or "")
        self.config = CameraControlConfig.from_yaml(path) if path else CameraControlConfig()
        self.default_drone = str(self.declare_parameter("drone", "").value)
        self.lock = threading.Lock()
        self.latch = FlightLatch()
        self.controller: CameraController | None = None
        self.controller_key = None
        self.controller_update = None  # the trajectory publication the controller's references were built on
        self.last_ttime: float | None = None
        self.hold_heading: float | None = None
        self.hold_orientation = None  # the camera orientation held while there are no references (x, y, z, w)
        self.last_heading: float | None = None
        self.last_zoom = 1.0
        self.last_stamp: float | None = None
        self.last_cmd = None
        self.reported: set = set()
        self.camera_pose = None  # (position, 3x3 orientation) of the last /camera/pose: the actual camera
        self.started_key = None  # the controller that has been started from the actual camera
        latched = self.latched = MutuallyExclusiveCallbackGroup()
        self.create_subscription(FlightPlan, "/flight_plan/active", self.on_plan, LATCHED, callback_group=latched)
        self.create_subscription(TrajectoryMsg, "/trajectory/active", self.on_trajectory, LATCHED,
                                 callback_group=latched)
        subscribe_decoded(self, FlatSetpoint, "/mission/flat_setpoint", self.on_setpoint, STREAM,
                          callback_group=latched)
        subscribe_decoded(self, PoseStamped, "/camera/pose", self.on_camera_pose, STREAM, callback_group=latched)
        self.trackers: dict[str, SubjectTracker] = {}  # subject name -> its filter (/targets/NAME/pose)
        self.graph_time = None  # newest graph time seen (setpoint or camera pose stamp): "now" for the subjects
        self.diag_state: dict = {}
        self.next_diag = float("-inf")
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", STREAM)
        self.heading_pub = self.create_publisher(HeadingReference, "/camera/heading_reference", STREAM)
        self.camera_pub = self.create_publisher(CameraReference, "/camera/reference", STREAM)
        self.get_logger().info(f"camera controller: T_MPC {self.config.T_mpc} s, weights "
                               f"{self.config.weights.to_dict()} ({path or 'defaults'})")

    # -- inputs -------------------------------------------------------------------------------------------------
    def on_plan(self, msg: FlightPlan) -> None:
        try:
            plan = plan_from_msg(msg)
        except ValueError as exc:
            self.get_logger().error(f"plan {msg.plan_id}: {exc}")
            return
        with self.lock:
            self.latch.on_plan(plan)
        self._prepare(msg.plan_id)

    def on_trajectory(self, msg: TrajectoryMsg) -> None:
        try:
            update = update_from_msg(msg)
        except TrajectoryMessageError as exc:
            self._report(f"build:{msg.plan_id}", f"plan {msg.plan_id}: bad trajectory ({exc}): camera held still", True)
            return
        with self.lock:
            self.latch.on_trajectory(update)
        self._prepare(msg.plan_id)

    def on_camera_pose(self, msg) -> None:
        """A decoded /camera/pose (ros.cdr): the camera that films, where the rate limiter starts from."""
        p, q = msg.pose.position, msg.pose.orientation
        xyzw = np.array([q.x, q.y, q.z, q.w], float)
        if np.all(np.isfinite(xyzw)) and np.linalg.norm(xyzw) > 0.5:
            self.camera_pose = (np.array([p.x, p.y, p.z], float), matrix_from_xyzw(xyzw / np.linalg.norm(xyzw)))
        self._saw_time(stamp_seconds(msg.header.stamp))

    def _saw_time(self, t: float) -> None:
        if math.isfinite(t) and (self.graph_time is None or t > self.graph_time):
            self.graph_time = t

    def _follow(self, names) -> None:
        """Subscribe to the poses of the subjects a plan follows (once per name; the filters outlive plans)."""
        for name in names:
            if name in self.trackers:
                continue
            self.trackers[name] = SubjectTracker(name)
            subscribe_decoded(self, PoseStamped, f"/targets/{name}/pose",
                              lambda msg, name=name: self.on_subject(name, msg), STREAM,
                              callback_group=self.latched)
            self.get_logger().info(f"following subject {name!r} on /targets/{name}/pose")

    def on_subject(self, name: str, msg) -> None:
        """A decoded /targets/NAME/pose: gated and filtered (camera/subject.py); a rejection is said on
        /diagnostics, and the camera keeps its course (the filter's prediction) instead of swinging to it."""
        p = msg.pose.position
        stamp = stamp_seconds(msg.header.stamp)
        now = self.graph_time if self.graph_time is not None else stamp
        cam = self.camera_pose[0] if self.camera_pose is not None else None
        why = self.trackers[name].update(stamp, (p.x, p.y, p.z), now, cam)
        if why:
            self.get_logger().warning(f"/targets/{name}/pose: pose rejected ({self.trackers[name].last_rejection})",
                                      throttle_duration_sec=2.0)

    def _prepare(self, plan_id: str) -> None:
        """Build the references as soon as plan and trajectory are both here (not on the first setpoint), unless
        the setpoints fly another plan now: a live amendment's references are built when its splice comes, from
        the heading then, so the camera hands over without a jump."""
        with self.lock:
            ready = plan_id in self.latch.plans and self.latch.flown(plan_id) is not None
        if ready and (self.controller is None or plan_id == self.controller_key[0]):
            self._controller_for(plan_id)

    def _report(self, key: str, text: str, error: bool = False) -> None:
        if key not in self.reported:
            self.reported.add(key)
            if error:  # one call site per severity (rclpy refuses a call site whose severity changes)
                self.get_logger().error(text)
            else:
                self.get_logger().warning(text)

    def _controller_for(self, plan_id: str, heading: float = math.nan, ttime: float = 0.0) -> CameraController | None:
        with self.lock:
            plan = self.latch.plans.get(plan_id)
            traj = self.latch.flown(plan_id)
            update = self.latch.updates.get(plan_id)
        if plan is None or traj is None:
            missing = "flight plan" if plan is None else "trajectory"
            self._report(f"missing:{plan_id}:{missing}", f"setpoints of plan {plan_id!r} but no {missing} for it: "
                         "camera held still")
            return None
        key = (plan_id, id(traj))
        if self.controller_key == key:
            return self.controller
        if (self.controller_key is not None and self.controller_key[0] == plan_id
                and self.controller_update.splice_from == update.splice_from
                and keeps_references(self.controller_update.committed_end, update, self.last_ttime)):
            return self.controller  # a newer window of the plan filmed: its references still reach far enough
        try:
            profile = load_profile(plan.drone or self.default_drone or None)
            # at the shot's start with the actual camera known, the controller starts from it (start_from, on its
            # first setpoint); mid-flight from the heading published last or, for a node (re)started then, from the
            # setpoint's heading, which the autopilot flies meanwhile; without a camera pose, the last heading
            if self.camera_pose is None:
                start_heading = self.last_heading
            elif ttime > 1e-6:
                start_heading = self.last_heading if self.last_heading is not None else (
                    heading if math.isfinite(heading) else None)
            else:
                start_heading = None
            controller = CameraController(plan.plan, traj, profile, self.config, initial_heading=start_heading)
        except ValueError as exc:
            self._report(f"build:{plan_id}", f"plan {plan_id}: no camera references ({exc}): camera held still", True)
            return None
        for c in controller.conditions:
            self.get_logger().warning(f"plan {plan_id}: {c}")
        self._follow(controller.follow.names)
        controller.follow.trackers = self.trackers
        at_start = ttime <= 1e-6 and (self.last_ttime is None or self.last_ttime <= 1e-6)
        if (at_start and self.controller is not None and self.started_key == self.controller_key
                and self.controller_key[0] == plan_id and self.controller_update.splice_from == update.splice_from):
            controller.continue_from(self.controller)  # the shot started (its pre-roll, maybe): it goes on
            self.started_key = key
        self.controller, self.controller_key, self.controller_update = controller, key, update
        self.get_logger().info(f"plan {plan_id}: camera references ready ({controller.duration:.1f} s)")
        return controller

    def on_setpoint(self, msg) -> None:
        """A decoded FlatSetpoint (ros.cdr)."""
        msg.header.stamp = to_time_msg(msg.header.stamp)  # published again as the references' stamp
        controller = self._controller_for(msg.plan_id, msg.heading, msg.trajectory_time) if msg.plan_id else None
        self.last_ttime = msg.trajectory_time
        if msg.plan_id and (controller is None or self.started_key != self.controller_key) \
                and math.isfinite(msg.trajectory_time) and msg.trajectory_time <= 1e-6:
            # The shot's start: the references must be built (plan and trajectory here), the pre-roll must start
            # from the actual camera, and the node that films must hear the references (discovery is per process:
            # that fly sees its subscription does not mean that this publisher matched it). Until then nothing is
            # published: the executor takes this mission's first reference as "the camera controller runs the
            # shot" and holds the trajectory at its start until it comes (a hold reference would let it start under
            # a camera that jumps once the references flow).
            why = "its camera references" if controller is None else self._camera_unknown_or_deaf()
            if why:
                self._report(f"start:{msg.plan_id}:{why}", f"plan {msg.plan_id}: shot start held until {why} "
                             "(the pre-roll starts from the actual camera)")
                return
        elif controller is not None and self.started_key != self.controller_key and (
                why := self._camera_unknown_or_deaf()):
            # Mid-flight (a node restarted while discovery is slow): resuming needs the camera that films, or the
            # first reference is the plan's, wherever the camera is (an 18.9 deg jump in a chaos flight), and it
            # must hear the references, or it meets them only once its subscriptions match, already turned away
            # from where it held (1.6 and 4.4 deg jumps in chaos flights 205 and 221); held meanwhile, the gimbal
            # keeping its last reference
            self._report(f"resume:{msg.plan_id}:{why}", f"plan {msg.plan_id}: references held until {why} "
                         "(they resume from the actual camera)")
            controller = None
        if controller is not None and math.isfinite(msg.trajectory_time):
            if self.started_key != self.controller_key:
                self.started_key = self.controller_key
                if self.camera_pose is not None and msg.trajectory_time > 1e-6:
                    controller.resume_from(self.camera_pose[1])  # mid-flight: from the camera that films
                elif self.camera_pose is not None:
                    duration = controller.start_from(self.camera_pose[1])
                    if duration > 0:
                        self.get_logger().info(f"plan {msg.plan_id}: {controller.conditions[-1]}")
            stamp = stamp_seconds(msg.header.stamp)
            periods = 1
            if self.last_stamp is not None:
                elapsed = stamp - self.last_stamp
                if elapsed <= 0.0 and self.last_cmd is not None:  # a repeated stamp: the same reference again
                    self.publish(msg.header.stamp, self.last_cmd)
                    return
                # setpoints the graph skipped still count: the virtual model runs on the setpoints' clock
                periods = max(1, min(100, round(elapsed / self.config.control_period)))
            self.last_stamp = stamp
            self._saw_time(stamp)
            self.last_cmd = controller.step(msg.trajectory_time, periods, now=stamp)
            self.publish(msg.header.stamp, self.last_cmd)
            if controller.follow.active:
                self.publish_subjects(msg.header.stamp, stamp, controller)
            if controller.output_limited:
                self._report(f"limited:{msg.plan_id}", f"plan {msg.plan_id}: camera output clamped to the rate "
                             f"limit (a jump of the references at t = {msg.trajectory_time:.2f} s)")
            self.hold_heading = self.hold_orientation = None
            return
        # no references: keep the camera still where it films (heading held, the flown orientation, last zoom);
        # a level camera instead would snap a pitched camera to the horizon in one period. Until the camera that
        # films is known (a node restarted mid-flight), no camera reference at all: the gimbal keeps its last one.
        if self.hold_heading is None:
            h = self.last_heading if self.last_heading is not None else msg.heading
            self.hold_heading = h if math.isfinite(h) else 0.0
        if self.hold_orientation is None and self.camera_pose is not None:
            self.hold_orientation = xyzw_from_matrix(self.camera_pose[1])
        self.publish_hold(msg.header.stamp, self.hold_heading, self.hold_orientation)

    def _camera_unknown_or_deaf(self) -> str:
        """What the references wait for before they start or resume from the actual camera, '' when nothing."""
        return "the first /camera/pose" if self.camera_pose is None else self._camera_deaf()

    def _camera_deaf(self) -> str:
        """What keeps the camera from hearing the references, '' when nothing does: the node that films (the
        publisher of /camera/pose) must subscribe to both, and each publisher must have matched every
        subscription this process discovered."""
        films = {(i.node_namespace, i.node_name) for i in self.get_publishers_info_by_topic("/camera/pose")}
        for pub, topic in ((self.camera_pub, "/camera/reference"), (self.heading_pub, "/camera/heading_reference")):
            subs = self.get_subscriptions_info_by_topic(topic)
            takers = {(i.node_namespace, i.node_name) for i in subs} | local_subscribers(self, topic)
            if not films & takers or pub.get_subscription_count() < len(subs):
                return f"the camera's node subscribes to {topic}"
        return ""

    # -- outputs ------------------------------------------------------------------------------------------------
    def publish(self, stamp, cmd) -> None:
        self.last_heading, self.last_zoom = cmd.heading, cmd.zoom
        h = HeadingReference(heading=wrap_angle(cmd.heading), yaw_rate=cmd.yaw_rate, yaw_acceleration=cmd.yaw_acceleration,
                             feedforward=cmd.feedforward)
        h.header.stamp, h.header.frame_id = stamp, "map"
        c = CameraReference(zoom=cmd.zoom, zoom_rate=cmd.zoom_rate)
        c.header.stamp, c.header.frame_id = stamp, "map"
        q = xyzw_from_matrix(cmd.orientation)
        c.orientation.x, c.orientation.y, c.orientation.z, c.orientation.w = map(float, q)
        c.angular_velocity.x, c.angular_velocity.y, c.angular_velocity.z = map(float, cmd.angular_velocity)
        self.camera_pub.publish(c)  # first: the fusion node fuses when the heading of this stamp arrives
        self.heading_pub.publish(h)

    def publish_subjects(self, stamp_msg, now: float, controller) -> None:
        """/diagnostics for each subject followed: tracking (OK), or looking at the plan's point (WARN: no pose
        yet, poses stopped for over 1 s) and the poses rejected; on every change and once per second."""
        statuses, changed = [], False
        for name in controller.follow.names:
            tr = self.trackers[name]
            tracking = tr.tracking(now)
            if tracking:
                level, text = DiagnosticStatus.OK, f"tracking {name}"
            else:
                where = "no pose yet" if tr.last_received is None else \
                    f"no pose for {now - tr.last_received:.1f} s"
                level, text = DiagnosticStatus.WARN, f"{where} on /targets/{name}/pose: the camera looks at the " \
                    "plan's point (held where the plan gives none)"
            if sum(tr.rejected.values()):
                level = max(level, DiagnosticStatus.WARN)
                text += f"; rejected poses: {tr.status(now)['rejected']}"
            state = (level, tracking, sum(tr.rejected.values()))
            changed |= self.diag_state.get(name) != state
            self.diag_state[name] = state
            st = DiagnosticStatus(name=f"camera_controller/subject/{name}", hardware_id="camera", level=level,
                                  message=text)
            st.values = [KeyValue(key=k, value=v) for k, v in tr.status(now).items()]
            statuses.append(st)
        if not changed and now < self.next_diag:
            return
        self.next_diag = now + 1.0
        arr = DiagnosticArray(status=statuses)
        arr.header.stamp = stamp_msg
        self.diag_pub.publish(arr)
        if changed:
            for st in statuses:
                if st.level != DiagnosticStatus.OK:
                    self.get_logger().warning(f"{st.name}: {st.message}", throttle_duration_sec=1.0)

    def publish_hold(self, stamp, heading: float, orientation_xyzw=None) -> None:
        """The heading held and, once the camera is known (``orientation_xyzw``), its orientation held."""
        h = HeadingReference(heading=wrap_angle(heading), yaw_rate=0.0, yaw_acceleration=0.0, feedforward=0.0)
        h.header.stamp, h.header.frame_id = stamp, "map"
        if orientation_xyzw is not None:
            c = CameraReference(zoom=float(self.last_zoom), zoom_rate=0.0)
            c.header.stamp, c.header.frame_id = stamp, "map"
            c.orientation.x, c.orientation.y, c.orientation.z, c.orientation.w = map(float, orientation_xyzw)
            self.camera_pub.publish(c)  # first: the fusion node fuses when the heading of this stamp arrives
        self.heading_pub.publish(h)


#: The class nodes/container.py builds when it composes this node into one process with others.
NODE = CameraControllerNode


def main(args=None) -> int:
    return run_node(CameraControllerNode, args)


if __name__ == "__main__":
    sys.exit(main())
