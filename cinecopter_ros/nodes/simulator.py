"""Simulator node: the quadrotor, its autopilot (failsafes, flight controller) and its gimbal; owns the clock.

It publishes /clock, /drone/odom (the autopilot's estimate, covariance filled), /drone/ground_truth (the true state),
/gimbal/joint_states, /camera/pose, /camera/zoom, /tf (map -> base_link -> camera_link, true) and /diagnostics
(autopilot status, tracking and thrust-direction errors, ground angle, the estimate's fix age) every output period
of simulation time, /tf_static (camera_link -> camera_optical) once, latched, and flies the references
/mission/flat_setpoint, /camera/heading_reference and /camera/reference. The fallback heading, that of
/mission/setpoint, is read from /mission/flat_setpoint, which carries the same instant with the same heading (one
message per period fewer to take; the MultiDOFJointTrajectory is the dearest to convert).
With real_time_factor <= 0 the clock runs as fast as the graph allows, in lockstep with the reference publishers.
"""
from __future__ import annotations

import math
import sys
import threading

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.exceptions import ParameterUninitializedException
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from geometry_msgs.msg import TransformStamped
from tf2_msgs.msg import TFMessage

from cinecopter_msgs.msg import CameraReference, FlatSetpoint, HeadingReference
from cinecopter_ros.angles import wrap_angle
from cinecopter_ros.profiles import load_profile
from cinecopter_ros.ros.cdr import subscribe_decoded
from cinecopter_ros.ros.stamps import stamp_seconds, time_msg
from cinecopter_ros.ros.qos import LATCHED, STREAM
from cinecopter_ros.ros.runner import run_node
from cinecopter_ros.sim.controller import FlatSetpoint as CoreSetpoint
from cinecopter_ros.sim.failsafe import HOVER_NONE
from cinecopter_ros.sim.lockstep import Lockstep
from cinecopter_ros.sim.pacing import Pacing
from cinecopter_ros.sim.mismatch import Mismatch
from cinecopter_ros.sim.sensing import sensor_spec
from cinecopter_ros.sim.turbulence import DrydenTurbulence
from cinecopter_ros.sim.quadrotor import SimulationDiverged
from cinecopter_ros.sim.simulator import STATIC_TRANSFORMS, Simulator
from cinecopter_ros.sim.wind import WindModel

def _vec(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def odometry_message(stamp, odom: dict) -> Odometry:
    """nav_msgs/Odometry in map / base_link from Simulator.odometry() or ground_truth()."""
    msg = Odometry()
    msg.header.stamp, msg.header.frame_id, msg.child_frame_id = stamp, "map", "base_link"
    pose, twist = msg.pose, msg.twist
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = map(float, odom["position"])
    o = pose.pose.orientation
    o.x, o.y, o.z, o.w = map(float, odom["orientation_xyzw"])
    twist.twist.linear.x, twist.twist.linear.y, twist.twist.linear.z = map(float, odom["linear_velocity_body"])
    twist.twist.angular.x, twist.twist.angular.y, twist.twist.angular.z = map(float, odom["angular_velocity_body"])
    pose.covariance = odom["pose_covariance"]
    twist.covariance = odom["twist_covariance"]
    return msg


def tf_message(stamp, transforms) -> TFMessage:
    """TFMessage of (parent, child, translation, rotation x, y, z, w) tuples, all at ``stamp``."""
    out = []
    for parent, child, t, q in transforms:
        m = TransformStamped(child_frame_id=child)
        m.header.stamp, m.header.frame_id = stamp, parent
        m.transform.translation.x, m.transform.translation.y, m.transform.translation.z = map(float, t)
        (m.transform.rotation.x, m.transform.rotation.y, m.transform.rotation.z,
         m.transform.rotation.w) = map(float, q)
        out.append(m)
    return TFMessage(transforms=out)


class SimulatorNode(Node):
    def __init__(self, **options):
        super().__init__("simulator", parameter_overrides=[Parameter("use_sim_time", value=False)], **options)
        self.period = float(self.declare_parameter("period", 0.01).value)
        self.rtf = float(self.declare_parameter("real_time_factor", 0.0).value)
        self.idle_rtf = float(self.declare_parameter("idle_real_time_factor", 1.0).value)
        drone = str(self.declare_parameter("drone", "bebop2").value)
        home = [float(v) for v in self.declare_parameter("home", [0.0, 0.0, 2.0]).value]
        yaw = float(self.declare_parameter("home_yaw", 0.0).value)
        # the plan's start_camera (cinecopter fly sets them): camera pitch and roll (rad, FLU) and zoom at the start
        camera = [float(v) for v in self.declare_parameter("home_camera", [0.0, 0.0]).value]
        zoom = float(self.declare_parameter("home_zoom", 1.0).value)
        wind = [float(v) for v in self.declare_parameter("wind", [0.0, 0.0, 0.0]).value]
        gusts = float(self.declare_parameter("gusts", 0.0).value)
        seed = int(self.declare_parameter("seed", 0).value)
        self.output_every = max(1, int(round(float(self.declare_parameter("output_period", 0.02).value) / self.period)))
        self.diag_every = max(1, int(round(float(self.declare_parameter("diagnostics_period", 0.1).value) / self.period)))
        window = float(self.declare_parameter("lockstep_window", 0.5).value)
        max_wait = float(self.declare_parameter("lockstep_max_wait", 1.0).value)
        sensor = str(self.declare_parameter("sensor", "").value)
        mismatch = [float(v) for v in self.declare_parameter("mismatch", [0.0, 0.0, 0.0]).value]
        turbulence = str(self.declare_parameter("turbulence", "none").value)
        self.declare_parameter("sensor_dropouts", Parameter.Type.DOUBLE_ARRAY)
        try:
            dropouts = list(self.get_parameter("sensor_dropouts").value or [])
        except ParameterUninitializedException:
            dropouts = []
        profile = load_profile(drone)
        if len(home) != 3 or not all(map(math.isfinite, home)):
            raise ValueError(f"parameter home: expected [x, y, z], got {home}")
        if len(camera) != 2 or not all(map(math.isfinite, camera + [yaw, zoom])) or zoom <= 0:
            raise ValueError(f"parameters home_yaw, home_camera [pitch, roll], home_zoom: finite (zoom > 0), got "
                             f"{yaw}, {camera}, {zoom}")
        if len(mismatch) != 3:
            raise ValueError(f"parameter mismatch: expected [mass, drag, motor_constant] relative errors, got {mismatch}")
        physics_dt = self.period / 2  # the physics substep (Simulator: >= 200 Hz)
        dryden = None if turbulence in ("", "none") else DrydenTurbulence(turbulence, home[2], wind, seed, physics_dt)
        spec = sensor_spec(profile.physical.get("sensing"), sensor)
        self.sim = Simulator.from_dict(profile.physical, home=home, yaw=yaw,
                                       wind=WindModel(wind, gusts if gusts > 0 else None, seed, turbulence=dryden),
                                       zoom_range=(profile.zoom_min, profile.zoom_max), sensing=spec,
                                       mismatch=Mismatch(*mismatch), seed=seed, dropouts=dropouts, period=self.period,
                                       camera=camera, zoom=zoom, camera_rate=profile.camera_rate)
        depth = int(self.declare_parameter("lockstep_depth", 1).value)
        self.lockstep = Lockstep(window, max_wait, self.period, depth)
        self.pacing = Pacing(self.rtf, self.idle_rtf, self.period, self.lockstep)
        self.lock = threading.Lock()
        self.error = ""
        self.last_rejection = ""  # the newest reference the autopilot refused (NaN, jump), for /diagnostics
        self.worst = {"position_error": 0.0, "thrust_direction_error": 0.0, "ground_angle": 0.0}

        group = ReentrantCallbackGroup()
        subscribe_decoded(self, FlatSetpoint, "/mission/flat_setpoint", self.on_flat, STREAM, callback_group=group)
        subscribe_decoded(self, HeadingReference, "/camera/heading_reference", self.on_heading, STREAM,
                          callback_group=group)
        subscribe_decoded(self, CameraReference, "/camera/reference", self.on_camera, STREAM, callback_group=group)
        self.clock_pub = self.create_publisher(Clock, "/clock", STREAM)
        self.odom_pub = self.create_publisher(Odometry, "/drone/odom", STREAM)
        self.truth_pub = self.create_publisher(Odometry, "/drone/ground_truth", STREAM)
        self.joints_pub = self.create_publisher(JointState, "/gimbal/joint_states", STREAM)
        self.camera_pub = self.create_publisher(PoseStamped, "/camera/pose", STREAM)
        self.zoom_pub = self.create_publisher(Float64, "/camera/zoom", STREAM)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", STREAM)
        self.tf_pub = self.create_publisher(TFMessage, "/tf", STREAM)
        self.tf_static_pub = self.create_publisher(TFMessage, "/tf_static", LATCHED)
        self.tf_static_pub.publish(tf_message(time_msg(self.sim.time), STATIC_TRANSFORMS))
        self.running = True
        self.thread = threading.Thread(target=self.loop, name="simulation", daemon=True)
        self.thread.start()
        self.get_logger().info(f"{drone} hovering at {home}, sensor {spec.name}, mismatch {mismatch}, turbulence "
                               f"{turbulence or 'none'}, real-time factor "
                               f"{'unbounded (lockstep)' if self.rtf <= 0 else self.rtf}")

    # -- references (any thread) --------------------------------------------------------------------------------
    def _reject(self, topic: str, why: str) -> None:
        self.last_rejection = f"{topic}: {why}"
        self.get_logger().warning(f"{topic}: ignored: {why}", throttle_duration_sec=2.0)

    def on_flat(self, msg: FlatSetpoint) -> None:
        stamp = stamp_seconds(msg.header.stamp)
        sp = CoreSetpoint(_vec(msg.position), _vec(msg.velocity), _vec(msg.acceleration), _vec(msg.jerk), _vec(msg.snap))
        heading_ok = math.isfinite(msg.heading) and math.isfinite(msg.heading_rate)
        with self.lock:
            status = self.sim.autopilot.submit_flat_setpoint(sp, stamp)
            if heading_ok:
                self.sim.autopilot.submit_setpoint_heading(wrap_angle(msg.heading), msg.heading_rate, stamp)
        if status != "ok":
            self._reject("/mission/flat_setpoint", status)
        elif not heading_ok:
            self._reject("/mission/flat_setpoint", "heading is not finite")
        self.lockstep.delivered("/mission/flat_setpoint", stamp)

    def on_heading(self, msg: HeadingReference) -> None:
        stamp = stamp_seconds(msg.header.stamp)
        values = (msg.heading, msg.yaw_rate, msg.yaw_acceleration)
        if all(map(math.isfinite, values)):
            with self.lock:
                self.sim.autopilot.submit_camera_heading(*values, stamp)
        else:
            self._reject("/camera/heading_reference", "not finite")
        self.lockstep.delivered("/camera/heading_reference", stamp)

    def on_camera(self, msg: CameraReference) -> None:
        stamp = stamp_seconds(msg.header.stamp)
        q = msg.orientation
        try:
            with self.lock:
                w = msg.angular_velocity
                self.sim.set_camera_reference([q.x, q.y, q.z, q.w], msg.zoom if msg.zoom > 0 else None, stamp,
                                              (w.x, w.y, w.z))
        except ValueError as exc:
            self._reject("/camera/reference", str(exc))
        self.lockstep.delivered("/camera/reference", stamp)

    # -- the simulation loop (its own thread) ---------------------------------------------------------------------
    def loop(self) -> None:
        try:
            self._loop()
        except Exception:  # at shutdown the publishers go away under the loop's feet: that is the end, not an error
            if self.context.ok() and self.running:
                raise

    def _loop(self) -> None:
        step = 0
        self.publish_clock(self.sim.time)
        self.publish_outputs(self.sim.time, step)
        while self.running and self.context.ok():
            now = self.sim.time
            for topic in self.pacing.before_step(now):
                self.get_logger().warning(f"{topic}: no message for t = {now:.2f} s within "
                                          f"{self.lockstep.max_wait:.1f} s of wall time: no longer waited for")
            # The next instant is announced before it is computed: the references for it depend on the time only
            # (the executor streams a latched trajectory, the camera controller follows its setpoints), so the graph
            # computes them while the physics integrates this period; the state at that instant follows.
            self.publish_clock(now + self.period)
            with self.lock:
                if self.error:
                    self.sim.time += self.period  # frozen physics, the clock and the outputs go on
                else:
                    try:
                        out = self.sim.step(self.period)
                        self._log_failsafe(getattr(self, "last", None), out, now)
                        self.last = out
                        for key in self.worst:
                            self.worst[key] = max(self.worst[key], float(getattr(out.control, key)))
                    except SimulationDiverged as exc:
                        self.error = f"simulation diverged at t = {now:.2f} s: {exc}"
                        self.get_logger().error(self.error + " (physics frozen)")
            step += 1
            self.publish_outputs(self.sim.time, step)

    def _log_failsafe(self, before, out, now: float) -> None:
        """A line when the hover failsafe engages or lets go: the log says when the drone stopped flying its
        references and why, where /diagnostics says it only to whoever listened at the time."""
        engaged = bool(out.failsafe) and out.status != HOVER_NONE  # waiting for a first setpoint is no failsafe
        was = before is not None and bool(before.failsafe) and before.status != HOVER_NONE
        if engaged and not was:
            good = self.sim.autopilot.guard.last_good_stamp
            self.get_logger().warning(
                f"hover failsafe at t = {now:.2f} s: {out.status} (last setpoint taken: "
                f"{'none' if good is None else f't = {good:.2f} s'}; last refused: {self.last_rejection or 'none'})")
        elif was and not out.failsafe:
            self.get_logger().info(f"hover failsafe released at t = {now:.2f} s: {out.status}")

    def publish_clock(self, now: float) -> None:
        self.clock_pub.publish(Clock(clock=time_msg(now)))

    def publish_outputs(self, now: float, step: int) -> None:
        """The state at ``now`` (every ``output_period``): odometry, gimbal joints, camera pose and zoom."""
        if step % self.output_every:
            return
        stamp = time_msg(now)
        with self.lock:
            odom = self.sim.odometry()
            truth = self.sim.ground_truth()
            cam_pos, cam_q = self.sim.camera_pose()
            joints = self.sim.gimbal_joints()
            transforms = self.sim.transforms()
            zoom = float(self.sim.zoom.value)
            last = getattr(self, "last", None)
            guard = self.sim.autopilot.guard
            failsafe_times = (guard.hover_since, guard.last_good_stamp)
        self.odom_pub.publish(odometry_message(stamp, odom))
        self.truth_pub.publish(odometry_message(stamp, truth))

        js = JointState(name=list(joints), position=[float(a) for a in joints.values()])
        js.header.stamp = stamp
        self.joints_pub.publish(js)
        pose = PoseStamped()
        pose.header.stamp, pose.header.frame_id = stamp, "map"
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = map(float, cam_pos)
        pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z, pose.pose.orientation.w = map(float, cam_q)
        self.camera_pub.publish(pose)
        self.zoom_pub.publish(Float64(data=zoom))
        self.tf_pub.publish(tf_message(stamp, transforms))
        if step % self.diag_every < self.output_every:
            self.diag_pub.publish(self.diagnostics(stamp, last, failsafe_times))

    def diagnostics(self, stamp, out, failsafe_times=(None, None)) -> DiagnosticArray:
        """``failsafe_times``: (sim time the hover failsafe engaged, stamp of the newest setpoint taken), so a
        reader times the failsafe exactly, not to the diagnostics period."""
        status = DiagnosticStatus(name="simulator/autopilot", hardware_id="sim")
        if self.error:
            status.level, status.message = DiagnosticStatus.ERROR, self.error
        elif out is None:
            status.level, status.message = DiagnosticStatus.OK, "hovering"
        else:
            status.level = DiagnosticStatus.WARN if out.failsafe or out.status != "ok" else DiagnosticStatus.OK
            status.message = out.status
            c = out.control
            values = {"heading_source": out.heading_source, "failsafe": str(bool(out.failsafe)).lower(),
                      "position_error": f"{c.position_error:.6f}",
                      "thrust_direction_error": f"{c.thrust_direction_error:.6f}",
                      "ground_angle": f"{c.ground_angle:.6f}", "saturated": str(bool(c.saturated)).lower(),
                      "fix_age": f"{out.fix_age:.3f}"}
            since, good = failsafe_times
            values["failsafe_since"] = "" if since is None else f"{since:.4f}"
            values["last_setpoint_stamp"] = "" if good is None else f"{good:.4f}"
            values.update({f"max_{k}": f"{v:.6f}" for k, v in self.worst.items()})
            values["last_rejected_reference"] = self.last_rejection
            link = self.sim.camera_reference
            values["camera_reference"], values["camera_rejoins"] = link.state, str(link.rejoins)
            late = self.pacing.late_periods
            values["late_periods"] = str(sum(late.values()))
            values.update({f"late_periods:{t}": str(n) for t, n in sorted(late.items())})
            status.values = [KeyValue(key=k, value=v) for k, v in values.items()]
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = stamp
        return arr

    def close(self) -> None:
        self.running = False
        self.lockstep.release()
        self.thread.join(timeout=2.0)


#: The class nodes/container.py builds when it composes this node into one process with others.
NODE = SimulatorNode


def main(args=None) -> int:
    return run_node(SimulatorNode, args)


if __name__ == "__main__":
    sys.exit(main())
