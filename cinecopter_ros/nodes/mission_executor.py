"""Mission executor node: the /mission/execute action; streams the latched trajectory at 100 Hz of graph time.

The node wires callbacks to two pure objects: :class:`cinecopter_ros.mission.latch.FlightLatch` (plans, trajectory
publications and planner states by plan id, the goal rules) and one
:class:`cinecopter_ros.mission.executor.MissionExecutor` per goal (phases, streaming updates, live-amendment
splices, provisional tails). Killing the planner mid-mission leaves the latched trajectory flown: its committed part,
then its provisional tail to rest. Cancel brakes to hover on a smooth stop trajectory. Outside a mission it keeps
streaming the last hold reference, so the drone stays where the mission left it. A mission whose references the
autopilot refuses (its failsafe hovering, /diagnostics) is abandoned where the drone hovers, with the autopilot's
reason (mission/autopilot_watch.py).
"""
from __future__ import annotations

import queue
import sys
import threading
import time
import traceback

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Transform, Twist
from nav_msgs.msg import Odometry
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock as RclpyClock
from rclpy.clock import ClockType
from rclpy.task import Future
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from cinecopter_msgs.action import ExecuteMission
from cinecopter_msgs.msg import CameraReference, FlatSetpoint, FlightPlan, PlanningStatus
from cinecopter_msgs.msg import Trajectory as TrajectoryMsg
from cinecopter_ros.flightplan.prepared import Limits
from cinecopter_ros.mission.autopilot_watch import AUTOPILOT_STATUS, last_flown, refused_references
from cinecopter_ros.mission.executor import FlatReference, MissionExecutor
from cinecopter_ros.mission.heading import plan_heading
from cinecopter_ros.mission.latch import FlightLatch
from cinecopter_ros.camera.controller import CameraControlConfig
from cinecopter_ros.mission.preroll import on_start, preroll_seconds, reference_still
from cinecopter_ros.profiles import find_config_file
from cinecopter_ros.quaternion import xyzw_from_yaw, yaw_from_xyzw
from cinecopter_ros.ros.flightplan_msgs import plan_from_msg
from cinecopter_ros.ros.cdr import subscribe_decoded, take_over_sim_clock
from cinecopter_ros.ros.stamps import stamp_seconds, to_time_msg
from cinecopter_ros.ros.qos import LATCHED, STREAM
from cinecopter_ros.ros.runner import run_node
from cinecopter_ros.ros.trajectory_msgs import TrajectoryMessageError, update_from_msg


def _vec(msg, v) -> None:
    msg.x, msg.y, msg.z = float(v[0]), float(v[1]), float(v[2])


def setpoint_messages(ref: FlatReference, stamp, plan_id: str) -> tuple[MultiDOFJointTrajectory, FlatSetpoint]:
    """The same instant as /mission/setpoint (MultiDOFJointTrajectory, one point) and /mission/flat_setpoint."""
    traj = MultiDOFJointTrajectory()
    traj.header.stamp, traj.header.frame_id = stamp, "map"
    traj.joint_names = ["base_link"]
    point = MultiDOFJointTrajectoryPoint()
    tf = Transform()
    _vec(tf.translation, ref.position)
    tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = xyzw_from_yaw(ref.heading)
    vel, acc = Twist(), Twist()
    _vec(vel.linear, ref.velocity)
    vel.angular.z = float(ref.heading_rate)
    _vec(acc.linear, ref.acceleration)
    point.transforms, point.velocities, point.accelerations = [tf], [vel], [acc]
    sec = int(np.floor(ref.trajectory_time))
    point.time_from_start.sec, point.time_from_start.nanosec = sec, int((ref.trajectory_time - sec) * 1e9)
    traj.points = [point]

    flat = FlatSetpoint(plan_id=plan_id, trajectory_time=float(ref.trajectory_time), heading=float(ref.heading),
                        heading_rate=float(ref.heading_rate))
    flat.header.stamp, flat.header.frame_id = stamp, "map"
    _vec(flat.position, ref.position)
    for name in ("velocity", "acceleration", "jerk", "snap"):
        _vec(getattr(flat, name), getattr(ref, name))
    return traj, flat


_RESERVED = object()  # goal accepted, execute() not started yet (compared with `is`: goal handles define __eq__)


class MissionExecutorNode(Node):
    def __init__(self, **options):
        super().__init__("mission_executor", **options)
        self.approach_speed = float(self.declare_parameter("approach_speed", 1.0).value)
        self.goal_wait = float(self.declare_parameter("goal_wait", 10.0).value)
        period = 1.0 / float(self.declare_parameter("rate", 100.0).value)
        # The 100 Hz stream must never wait for a trajectory's preparation (a paced simulator, like a drone, holds
        # a stalled reference as a failure): plans and trajectories go to a preparation thread that owns the latch
        # (``latch_lock``, also taken by the action's thread), and only the mission, under ``lock``, is shared with
        # the stream.
        self.lock = threading.Lock()
        self.latch_lock = threading.Lock()
        self.latch = FlightLatch()
        self.inbox: queue.Queue = queue.Queue()
        self.preparer = threading.Thread(target=self._prepare_loop, name="prepare", daemon=True)
        self.preparer.start()
        self.drone_position: np.ndarray | None = None
        self.drone_heading = 0.0
        self.camera_xyzw = None  # the actual camera (/camera/pose) when a goal starts: how long the pre-roll is
        self.camera_sub = None
        self.mission_camera_start = None  # the shot's start orientation of the mission flown (3x3)
        self.mission_begin = float("inf")
        self.reference_sub = None  # /camera/reference, only while a mission waits for the camera controller
        path = str(self.declare_parameter("camera_mpc_config", "").value) or str(find_config_file("camera_mpc.yaml") or "")
        self.camera_config = CameraControlConfig.from_yaml(path) if path else CameraControlConfig()
        self.mission: MissionExecutor | None = None
        self.goal_handle = None
        self.done: Future | None = None
        self.feedback_every = max(1, int(round(float(self.declare_parameter("feedback_period", 0.1).value) / period)))
        self.ticks = 0
        self.closing = False
        self.hold: FlatReference | None = None
        self.hold_plan_id = ""
        # In a lockstep simulation the clock waits for this node's setpoint: at the end of what is committed of a
        # plan still being planned the executor then waits for the planner (up to planner_wait s of wall time per
        # wait) instead of flying the provisional tail, as a drone in real time would not outrun it. 0: never (a
        # real drone or a paced simulator cannot be held).
        self.planner_wait = float(self.declare_parameter("planner_wait", 0.0).value)
        self.withheld = None  # ([(now, stamp) of each tick held back], wall time the wait began, last keep-alive)
        self.planner_waits, self.planner_waited = 0, 0.0
        self.last_flat = None
        self.stream_lock = threading.RLock()  # the clock's ticks and the release of withheld ones stream in order
        self.last_published = float("-inf")  # graph time of the last setpoint streamed

        latched = MutuallyExclusiveCallbackGroup()
        self.create_subscription(TrajectoryMsg, "/trajectory/active", self.on_trajectory, LATCHED, callback_group=latched)
        self.create_subscription(PlanningStatus, "/trajectory/status", self.on_status, LATCHED, callback_group=latched)
        self.create_subscription(FlightPlan, "/flight_plan/active", self.on_plan, LATCHED, callback_group=latched)
        self.setpoint_pub = self.create_publisher(MultiDOFJointTrajectory, "/mission/setpoint", STREAM)
        self.flat_pub = self.create_publisher(FlatSetpoint, "/mission/flat_setpoint", STREAM)
        self.period = period
        self.next_tick = float("-inf")
        if self.get_parameter("use_sim_time").value:
            # One tick per /clock message of the period grid, with that message's time: in the simulator's lockstep
            # every period gets its setpoint, whatever order the executor takes the clock and time-source events in.
            self.feed_clock = take_over_sim_clock(self)
            subscribe_decoded(self, Clock, "/clock", self.on_clock, STREAM, callback_group=latched)
        else:
            self.create_timer(period, self.tick, callback_group=MutuallyExclusiveCallbackGroup())
        # The action server lives in a second node with its own single-threaded executor thread: its execute is a
        # coroutine that waits for the whole flight, and a pending coroutine costs the EventsExecutor (which serves
        # the 100 Hz stream here) milliseconds per event, the SingleThreadedExecutor only a list entry per wake-up.
        # No global arguments: the graph's `use_sim_time:=true` would give it a /clock subscription at 100 Hz, and each
        # wake-up also resumes the pending execute coroutine (rclpy re-runs unfinished tasks before it waits).
        self.action_node = Node("mission_executor_action", context=self.context, start_parameter_services=False,
                                use_global_arguments=False)
        self.action = ActionServer(self.action_node, ExecuteMission, "/mission/execute", execute_callback=self.execute,
                                   goal_callback=self.on_goal, cancel_callback=self.on_cancel)
        if self.planner_wait > 0:
            self.create_timer(0.02, self._release, callback_group=latched,
                              clock=RclpyClock(clock_type=ClockType.STEADY_TIME))
        self.odom_sub = None
        self._watch_odometry(True)
        self.abandoning = None  # (reason, graph time flown until): a mission to abandon at the next odometry
        self.action_node.create_subscription(DiagnosticArray, "/diagnostics", self.on_diagnostics, STREAM)
        self.action_executor = SingleThreadedExecutor(context=self.context)
        self.action_executor.add_node(self.action_node)
        self.action_thread = threading.Thread(target=self._spin_action, name="action", daemon=True)
        self.action_thread.start()

    def _spin_action(self) -> None:
        try:
            while self.context.ok() and not self.closing:
                self.action_executor.spin_once(timeout_sec=0.2)
        except Exception:  # noqa: BLE001 - torn down under our feet at shutdown
            if self.context.ok() and not self.closing:
                raise

    def close(self) -> None:
        self.closing = True
        self.inbox.put(None)
        self.preparer.join(timeout=2.0)
        self.action_thread.join(timeout=2.0)
        self.action_executor.remove_node(self.action_node)
        self.action_executor.shutdown()
        self.action.destroy()
        self.action_node.destroy_node()

    def on_clock(self, msg: Clock) -> None:
        """A decoded /clock message (ros.cdr): sets the node's clock, then ticks on the period grid."""
        now = stamp_seconds(msg.clock)
        stamp = to_time_msg(msg.clock)
        if self.feed_clock is not None:
            self.feed_clock(stamp)
        if now + 1e-9 >= self.next_tick or now < self.next_tick - 2 * self.period:  # due, or time jumped back
            self.next_tick = now + self.period
            self.tick(now, stamp)

    # -- inputs -------------------------------------------------------------------------------------------------
    def on_trajectory(self, msg: TrajectoryMsg) -> None:
        try:
            update = update_from_msg(msg)
        except TrajectoryMessageError as exc:
            self.get_logger().error(f"plan {msg.plan_id}: bad trajectory: {exc}")
            return
        self.inbox.put((self.latch.on_trajectory, (update,), update.plan_id))

    def on_status(self, msg: PlanningStatus) -> None:
        self.inbox.put((self.latch.on_status, (msg.plan_id, msg.state, msg.message), ""))

    def on_plan(self, msg: FlightPlan) -> None:
        try:
            plan = plan_from_msg(msg)
        except ValueError as exc:
            self.get_logger().error(f"plan {msg.plan_id}: {exc}")
            return
        self.inbox.put((self.latch.on_plan, (plan,), msg.plan_id))

    def _prepare_loop(self) -> None:
        """The preparation thread: latch what arrived, then prepare and hand over (``_take``)."""
        pending: list[str] = []  # plan ids latched since the last preparation, oldest first
        while True:
            item = self.inbox.get()
            if item is None:
                return
            apply, args, plan_id = item
            try:
                with self.latch_lock:
                    apply(*args)
                if plan_id and plan_id not in pending:
                    pending.append(plan_id)
                # each plan id once per burst, after its newest input: a status that follows a trajectory at once
                # (each window's "ready") must not leave that trajectory unprepared
                while pending and self.inbox.empty():
                    self._take(pending.pop(0))
            except Exception:  # noqa: BLE001 - a bad input must not stop the preparation of the next one
                pending.clear()
                self.get_logger().error(traceback.format_exc())

    def _heading(self, plan, trajectory):
        profile, why = plan_heading(plan, trajectory, self.camera_config.rate_margin)
        if why:
            self.get_logger().warning(f"plan {plan.plan_id if plan else '?'}: {why}")
        return profile

    def _take(self, plan_id: str) -> None:
        """Prepare what a goal for ``plan_id`` flies as soon as it can be (the camera yaw reference takes tens of
        ms), and hand it to the mission in flight when it continues or splices it."""
        with self.lock:
            mission = self.mission
            flown = mission.trajectory_time(self.now()) if mission is not None and mission.plan_id == plan_id else None
        with self.latch_lock:
            inputs = self.latch.inputs(plan_id, self._heading, flown)
        if inputs is None or mission is None:
            return
        update = inputs.update
        if update.plan_id != mission.plan_id and not update.splice_from:
            return  # another plan, for a later mission
        with self.lock:
            if mission is not self.mission:
                return
            reason = mission.amend(inputs, self.now())
        if reason:
            self.get_logger().warning(f"mission {mission.plan_id}: {reason}")
        elif update.splice_from and update.plan_id != mission.plan_id:  # not the spliced plan's own streaming
            self.get_logger().info(f"mission {mission.plan_id}: plan {update.plan_id} takes over at "
                                   f"t = {update.splice_time:.2f} s")

    def on_odom(self, msg: Odometry) -> None:
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        with self.lock:
            self.drone_position = np.array([p.x, p.y, p.z])
            self.drone_heading = yaw_from_xyzw(q.x, q.y, q.z, q.w)
            if self.abandoning and self.mission is not None and not self.mission.finished:
                reason, flown_until = self.abandoning
                self.mission.abandon(reason, self.drone_position, self.drone_heading, flown_until)
                self.abandoning = None

    def on_diagnostics(self, msg: DiagnosticArray) -> None:
        """The autopilot's status (the action node's thread): a mission whose references it refuses is abandoned
        where the drone hovers (mission/autopilot_watch.py), once the odometry tells where that is."""
        for status in msg.status:
            if status.name != AUTOPILOT_STATUS:
                continue
            with self.lock:
                mission = self.mission
                if mission is None or mission.finished or self.abandoning:
                    return
                values = {kv.key: kv.value for kv in status.values}
                now = stamp_seconds(msg.header.stamp)
                reason = refused_references(values, now, self.mission_begin)
                if reason:
                    self.abandoning = (reason, last_flown(values, now))
            if reason:
                self.get_logger().error(f"mission {mission.plan_id}: {reason}: abandoned where the drone hovers")
                self._watch_odometry(True)

    def on_camera_reference(self, msg) -> None:
        """The camera controller answers the mission (its first reference stamped since the goal: its turn starts)
        and, later, holds still on the shot's start (its turn is over): the pre-roll may end (mission/preroll.py)."""
        with self.lock:
            mission = self.mission
            if mission is not None and stamp_seconds(msg.header.stamp) >= self.mission_begin - 1e-9:
                mission.preroll.answered(stamp_seconds(msg.header.stamp))
                q, w = msg.orientation, msg.angular_velocity
                if mission.preroll.seconds > 0:
                    mission.preroll.reference_still = reference_still((q.x, q.y, q.z, q.w), (w.x, w.y, w.z),
                                                                      self.mission_camera_start)
            waiting = mission is not None and mission.phase in ("idle", "approach", "preroll")
        if not waiting and self.reference_sub is not None:
            self.action_node.destroy_subscription(self.reference_sub)  # the action node's thread: ours
            self.reference_sub = None

    def on_camera_pose(self, msg) -> None:
        """Between missions: where the camera is when a goal starts. During a pre-roll: whether the camera is on
        the shot's start yet (the trajectory waits for it, mission/preroll.py); then no longer taken."""
        q = msg.pose.orientation
        with self.lock:
            self.camera_xyzw = (q.x, q.y, q.z, q.w)
            mission = self.mission
            if mission is not None and mission.phase in ("approach", "preroll"):
                mission.preroll.aligned = on_start(self.camera_xyzw, self.mission_camera_start)
                return
        if mission is not None and self.camera_sub is not None and self.odom_sub is None:
            self.action_node.destroy_subscription(self.camera_sub)  # the action node's thread: ours
            self.camera_sub = None

    def _watch_odometry(self, on: bool) -> None:
        """Take /drone/odom only between missions (on the action node, from its thread only).

        Why: the position and heading matter when a goal starts (the approach leg, docs/ros-interfaces.md); during the
        flight the executor streams the latched trajectory, and the odometry (50 Hz, a DDS delivery each) would be
        CPU taken from the lockstep graph. Off, the last position is forgotten: the next goal waits (``goal_wait``)
        for a fresh one.
        """
        if on and self.odom_sub is None:
            self.odom_sub = subscribe_decoded(self.action_node, Odometry, "/drone/odom", self.on_odom, STREAM)
            if self.camera_sub is None:
                self.camera_sub = subscribe_decoded(self.action_node, PoseStamped, "/camera/pose",
                                                    self.on_camera_pose, STREAM)
        elif not on and self.odom_sub is not None:
            # the camera pose stays while a pre-roll waits for the camera (on_camera_pose lets it go after)
            self.action_node.destroy_subscription(self.odom_sub)
            self.odom_sub = None
            with self.lock:
                self.drone_position = None

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    # -- action -------------------------------------------------------------------------------------------------
    def on_goal(self, goal_request) -> GoalResponse:
        # Only a mission under way makes a goal impossible; any other problem aborts it with its reason.
        with self.lock:
            busy = self.goal_handle is not None
            if not busy:
                self.goal_handle = _RESERVED  # until execute() takes it, so two goals cannot both start
        if busy:
            self.get_logger().warning("goal rejected: a mission is under way")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def on_cancel(self, goal_handle) -> CancelResponse:
        with self.lock:
            if self.mission is not None:
                self.mission.cancel(self.now())
        return CancelResponse.ACCEPT

    def _wall_sleep(self, seconds: float) -> Future:
        """A future done after ``seconds`` of wall time (steady clock: sim time may be stalled)."""
        future = Future()

        def fire():
            timer.cancel()
            self.action_node.destroy_timer(timer)
            if not future.done():
                future.set_result(True)

        timer = self.action_node.create_timer(seconds, fire, clock=RclpyClock(clock_type=ClockType.STEADY_TIME))
        return future

    def _abort(self, goal_handle, result, reason: str):
        with self.lock:
            self.goal_handle = None
        goal_handle.abort()
        result.message = reason
        return result

    async def execute(self, goal_handle):
        # A coroutine, so that waiting for the end of the flight holds no executor thread and the action server can
        # stay in an exclusive group (in a reentrant one, a pending result request is handed out again and again
        # while the goal runs, which piles up work in the multi-threaded executor).
        result = ExecuteMission.Result()
        # Discovery may still be delivering the latched trajectory or the first odometry (a graph just started):
        # give them `goal_wait` seconds before calling the goal impossible.
        deadline = time.monotonic() + self.goal_wait
        while True:
            with self.latch_lock, self.lock:
                goal = self.latch.resolve(goal_handle.request.plan_id, self.drone_position is not None)
            if not goal.reason or time.monotonic() > deadline or not self.context.ok():
                break
            await self._wall_sleep(0.1)
        if goal.reason:
            return self._abort(goal_handle, result, goal.reason)
        # The plan (latched on /flight_plan/active) tells where the shot starts: without it the pre-roll cannot be
        # timed and the camera would whip on the first leg. Discovery may deliver it after the trajectory.
        while goal.plan_id not in self.latch.plans and time.monotonic() < deadline and self.context.ok():
            await self._wall_sleep(0.05)
        if goal.plan_id not in self.latch.plans:
            self.get_logger().warning(f"mission {goal.plan_id}: no flight plan on /flight_plan/active after "
                                      f"{self.goal_wait:.0f} s: flown without a camera pre-roll")
        camera_deadline = time.monotonic() + 0.5  # /camera/pose comes with /drone/odom from the simulator
        while self.camera_xyzw is None and time.monotonic() < camera_deadline and self.context.ok():
            await self._wall_sleep(0.05)
        with self.latch_lock:
            inputs = self.latch.inputs(goal.plan_id, self._heading)
            plan = self.latch.plans.get(goal.plan_id)
        with self.lock:
            traj, heading = inputs.trajectory, inputs.heading
            limits = plan.prepared.limits if plan else Limits(traj.max_acceleration, traj.max_jerk, traj.max_snap)
            mission = MissionExecutor(inputs, limits, approach_speed=self.approach_speed)
            preroll = preroll_seconds(self.camera_xyzw, getattr(heading, "camera_start", None),
                                      getattr(heading, "camera_rate", 0.0) or 1.0,
                                      self.camera_config.preroll_acceleration)
            # a camera controller in the graph: the trajectory waits for its first reference of this mission
            camera = self.count_publishers("/camera/reference") > 0
            self.mission_begin = self.now()
            mission.start(self.mission_begin, self.drone_position, self.drone_heading, preroll=preroll,
                          wait_for_camera=camera)
            self.mission_camera_start = getattr(heading, "camera_start", None)
            if camera and self.reference_sub is None:
                self.reference_sub = subscribe_decoded(self.action_node, CameraReference, "/camera/reference",
                                                       self.on_camera_reference, STREAM)
            self.mission, self.goal_handle = mission, goal_handle
            self.done = done = Future()
        with self.latch_lock:  # a publication prepared while the mission was being made
            latest = self.latch.inputs(goal.plan_id, self._heading)
        if latest is not inputs:
            with self.lock:
                mission.amend(latest, self.now())
        self._watch_odometry(False)
        self.get_logger().info(f"mission {goal.plan_id}: {mission.phase}, {traj.duration:.1f} s of trajectory"
                               f"{'' if inputs.update.complete else ' so far (streaming)'}"
                               + (f" after a {preroll:.1f} s camera pre-roll" if preroll > 0 else ""))
        try:
            await done
        finally:
            self._watch_odometry(True)
        with self.lock:
            self.mission, self.goal_handle, self.abandoning = None, None, None
        result.plan_id, result.provisional_tails = mission.plan_id, mission.provisional_tails
        flown = mission.update.end - mission.t0
        if mission.cancelled:
            goal_handle.canceled()
            result.message = f"mission {mission.plan_id} cancelled: braked to hover"
        elif mission.abandoned:
            goal_handle.abort()
            result.message = f"mission {mission.plan_id} abandoned: {mission.abandoned}"
        elif mission.stopped_short:
            goal_handle.abort()
            result.message = (f"mission {mission.plan_id} stopped short: the planner fell behind, the drone stopped at "
                              f"rest at the end of the provisional tail (t = {flown:.2f} s, waypoint "
                              f"{mission.next_waypoint(flown)})")
        else:
            goal_handle.succeed()
            result.success, result.message = True, f"mission {mission.plan_id} flown ({flown:.2f} s)"
        if mission.provisional_tails:
            result.message += f"; {mission.provisional_tails} provisional tail(s) flown"
        if self.planner_waits:
            result.message += (f"; the lockstep simulation waited {self.planner_waits} time(s) for the planner "
                               f"({self.planner_waited:.1f} s wall)")
            self.planner_waits, self.planner_waited = 0, 0.0
        self.get_logger().info(result.message)
        return result

    # -- waiting for the planner (lockstep simulation only) ------------------------------------------------------
    def _awaits_planner(self, mission: MissionExecutor, now: float) -> bool:
        """At the committed end of a plan (not complete) whose planner is alive and has not failed (under ``lock``)."""
        if self.planner_wait <= 0 or not mission.awaits_planner(now):
            return False
        status = self.latch.status.get(mission.plan_id)
        return (status is None or status.state != "failed") and self.count_publishers("/trajectory/active") > 0

    def _release(self) -> None:
        """Steady timer while ticks are held back: fly them once the planner delivered (or failed, or died, or the
        wait is over); meanwhile repeat the last setpoint so that the lockstep keeps waiting for this node."""
        with self.stream_lock:  # no tick of the clock between the release and the ticks released
            self._release_withheld()

    def _release_withheld(self) -> None:
        if self.withheld is None:
            return
        ticks, began, alive = self.withheld
        wall = time.monotonic()
        with self.lock:
            mission = self.mission
            waiting = mission is not None and wall - began < self.planner_wait and \
                self._awaits_planner(mission, ticks[0][0])
        if waiting:
            if wall - alive > 0.25 and self.last_flat is not None:
                self.flat_pub.publish(self.last_flat)  # the same stamp again: flown as before, the lockstep holds
                self.withheld = (ticks, began, wall)
            return
        self.withheld = None
        self.planner_waits += 1
        self.planner_waited += wall - began
        if wall - began >= self.planner_wait:
            self.get_logger().warning(f"mission {mission.plan_id if mission else '?'}: waited {wall - began:.1f} s "
                                      "(wall) for the planner at the committed end: flying the provisional tail")
        self.tick(*ticks[0], wait=False)
        for now, stamp in ticks[1:]:
            self.tick(now, stamp)

    # -- 100 Hz stream ------------------------------------------------------------------------------------------
    def tick(self, now: float | None = None, stamp=None, wait: bool = True) -> None:
        if now is None:
            clock_now = self.get_clock().now()
            now, stamp = clock_now.nanoseconds * 1e-9, clock_now.to_msg()
        with self.stream_lock:
            self._tick(now, stamp, wait)

    def _tick(self, now: float, stamp, wait: bool) -> None:
        """One period of the stream, under ``stream_lock``: its setpoints never go back in time (a consumer that
        differentiates them, or a drone flying the latest one, would see a reference that jumps two periods)."""
        if now < self.last_published - 1e-9:
            self.get_logger().warning(f"tick at t = {now:.3f} s after the setpoint of t = {self.last_published:.3f} s "
                                      "was published: not streamed", throttle_duration_sec=1.0)
            return
        if self.withheld is not None and wait:
            ticks = self.withheld[0]
            # the lockstep pipelines `lockstep_depth` periods (1 by default): the clock may announce the next one
            if now <= ticks[0][0] + 3 * self.period + 1e-9:
                if now > ticks[-1][0] + 1e-9:
                    ticks.append((now, stamp))
                return
            # the clock moved on without our setpoint: it is paced, not in lockstep, and cannot be held
            self.withheld, self.planner_wait = None, 0.0
            self.get_logger().warning("planner_wait: the clock does not wait for the executor (a paced simulator or a "
                                      "real drone): no longer waiting for the planner")
            wait = False
        with self.lock:
            mission, goal_handle = self.mission, self.goal_handle
            if wait and mission is not None and self._awaits_planner(mission, now):
                wall = time.monotonic()
                self.withheld = ([(now, stamp)], wall, wall)
                self.get_logger().info(f"mission {mission.plan_id}: at the committed end ({now:.2f} s): waiting for "
                                       f"the planner (at most {self.planner_wait:.0f} s of wall time)")
                return
            if mission is None:
                ref, plan_id = self.hold, self.hold_plan_id
            else:
                ref, plan_id = mission.reference(now), mission.plan_id
                self.hold, self.hold_plan_id = ref, plan_id
        if ref is None:
            return
        self.last_published = now
        setpoint, flat = setpoint_messages(ref, stamp, plan_id)
        self.flat_pub.publish(flat)  # first: the simulator's lockstep and the camera controller wait for it
        self.last_flat = flat
        self.setpoint_pub.publish(setpoint)
        self.ticks += 1
        if mission is not None and goal_handle is not None and goal_handle is not _RESERVED:
            if mission.finished and self.done is not None and not self.done.done():
                self.done.set_result(True)
            if self.ticks % self.feedback_every and not mission.finished:
                return
            feedback = ExecuteMission.Feedback(trajectory_time=float(ref.trajectory_time),
                                               progress=mission.progress(now),
                                               next_waypoint=mission.next_waypoint(ref.trajectory_time),
                                               plan_id=plan_id, provisional_tails=mission.provisional_tails)
            goal_handle.publish_feedback(feedback)


#: The class nodes/container.py builds when it composes this node into one process with others.
NODE = MissionExecutorNode


def main(args=None) -> int:
    return run_node(MissionExecutorNode, args)


if __name__ == "__main__":
    sys.exit(main())
