"""Attitude fusion node (thesis §5.4): /attitude/reference and /gimbal/command for each flat setpoint.

Pairs each /mission/flat_setpoint with the /camera/heading_reference (and /camera/reference) of the same stamp, which
the camera controller publishes for that setpoint; the fused attitude of the reference thrust (acceleration +
gravity + drag) and the NMFC heading goes out with that stamp. Without a camera controller (no heading reference
within ``camera_timeout`` s) it fuses with the setpoint's own heading, so the drone attitude reference never stops.
Gimbal commands beyond the gimbal's limits (EIS cone, joint ranges) are clamped and reported (throttled).
"""
from __future__ import annotations

import collections
import math
import sys
import threading

from geometry_msgs.msg import QuaternionStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from cinecopter_msgs.msg import CameraReference, FlatSetpoint, HeadingReference
from cinecopter_ros.camera.attitude_adapter import AttitudeFusion
from cinecopter_ros.profiles import load_profile
from cinecopter_ros.ros.cdr import subscribe_decoded
from cinecopter_ros.ros.stamps import stamp_seconds, to_time_msg
from cinecopter_ros.ros.qos import STREAM
from cinecopter_ros.ros.runner import run_node
from cinecopter_ros.quaternion import matrix_from_xyzw

JOINTS = ["gimbal_yaw", "gimbal_pitch", "gimbal_roll"]


def _key(stamp) -> tuple:
    return (int(stamp.sec), int(stamp.nanosec))


class AttitudeFusionNode(Node):
    def __init__(self, **options):
        super().__init__("attitude_fusion", **options)
        drone = str(self.declare_parameter("drone", "bebop2").value)
        method = str(self.declare_parameter("method", "auto").value)
        drag = bool(self.declare_parameter("drag", True).value)
        self.camera_timeout = float(self.declare_parameter("camera_timeout", 0.5).value)
        self.fusion = AttitudeFusion.from_profile(load_profile(drone), method, drag)
        self.lock = threading.Lock()
        self.setpoints: collections.OrderedDict = collections.OrderedDict()  # stamp -> FlatSetpoint (not yet fused)
        self.headings: collections.OrderedDict = collections.OrderedDict()  # stamp -> HeadingReference
        self.cameras: collections.OrderedDict = collections.OrderedDict()  # stamp -> CameraReference
        self.last_camera_time = -math.inf
        self.last_camera = None
        self.last_heading = None
        self.last_warn = -math.inf
        self.att_pub = self.create_publisher(QuaternionStamped, "/attitude/reference", STREAM)
        self.gimbal_pub = self.create_publisher(JointState, "/gimbal/command", STREAM)
        subscribe_decoded(self, FlatSetpoint, "/mission/flat_setpoint", self.on_setpoint, STREAM)
        subscribe_decoded(self, HeadingReference, "/camera/heading_reference", self.on_heading, STREAM)
        subscribe_decoded(self, CameraReference, "/camera/reference", self.on_camera, STREAM)
        self.get_logger().info(f"attitude fusion: drone {drone}, method {self.fusion.method}, drag/mass "
                               f"{self.fusion.drag.tolist()}, gimbal {self.fusion.limits.kind}")

    @staticmethod
    def _push(d: collections.OrderedDict, key, value, keep: int = 50) -> None:
        d[key] = value
        while len(d) > keep:
            d.popitem(last=False)

    def on_setpoint(self, msg: FlatSetpoint) -> None:
        k, now = _key(msg.header.stamp), stamp_seconds(msg.header.stamp)
        with self.lock:
            camera_alive = now - self.last_camera_time <= self.camera_timeout
            # pending setpoints whose heading reference never came (camera controller lost): fuse them anyway
            old = [key for key in self.setpoints if now - (key[0] + key[1] * 1e-9) > self.camera_timeout]
            stale = [self.setpoints.pop(key) for key in old]
            last_heading = self.last_heading
            if camera_alive and k not in self.headings:
                self._push(self.setpoints, k, msg)  # its heading reference is on the way
                todo = None
            else:
                todo = (msg, self.headings.pop(k, None), self._camera(k))
            last_camera = self.last_camera
        for sp in stale:  # the camera controller skipped these: its latest heading, not the plan's raw one
            self.fuse(sp, last_heading, last_camera)
        if todo is not None:
            self.fuse(*todo)

    def _camera(self, k):
        cam = self.cameras.pop(k, None)
        return cam if cam is not None else self.last_camera

    def on_heading(self, msg: HeadingReference) -> None:
        k = _key(msg.header.stamp)
        with self.lock:
            self.last_camera_time = max(self.last_camera_time, stamp_seconds(msg.header.stamp))
            self.last_heading = msg
            setpoint = self.setpoints.pop(k, None)
            if setpoint is None:
                self._push(self.headings, k, msg)
                return
            camera = self._camera(k)
        self.fuse(setpoint, msg, camera)

    def on_camera(self, msg: CameraReference) -> None:
        with self.lock:
            self._push(self.cameras, _key(msg.header.stamp), msg)
            self.last_camera = msg

    def fuse(self, sp: FlatSetpoint, heading_msg, camera_msg) -> None:
        heading = heading_msg.heading if heading_msg is not None else sp.heading
        if not math.isfinite(heading):
            heading = 0.0
        a, v = sp.acceleration, sp.velocity
        R_cam = None
        if camera_msg is not None:
            q = camera_msg.orientation
            quat = [q.x, q.y, q.z, q.w]
            if all(map(math.isfinite, quat)) and sum(x * x for x in quat) > 1e-12:
                R_cam = matrix_from_xyzw(quat)
        out = self.fusion.update([a.x, a.y, a.z], [v.x, v.y, v.z], heading, R_cam)
        stamp = to_time_msg(sp.header.stamp)
        att = QuaternionStamped()
        att.header.stamp, att.header.frame_id = stamp, "map"
        att.quaternion.x, att.quaternion.y, att.quaternion.z, att.quaternion.w = map(float, out.quaternion)
        js = JointState(name=list(JOINTS), position=[float(x) for x in out.gimbal.angles])
        js.header.stamp, js.header.frame_id = stamp, "base_link"
        self.att_pub.publish(att)
        self.gimbal_pub.publish(js)
        now = stamp_seconds(sp.header.stamp)
        if (out.held or not out.gimbal.within) and now - self.last_warn > 2.0:
            self.last_warn = now
            self.get_logger().warning("attitude fusion singular: last attitude held" if out.held
                                      else f"gimbal command clamped: {out.gimbal.message}")


#: The class nodes/container.py builds when it composes this node into one process with others.
NODE = AttitudeFusionNode


def main(args=None) -> int:
    return run_node(AttitudeFusionNode, args)


if __name__ == "__main__":
    sys.exit(main())
