"""The running graph as a live rerun recording: the same entities, timeline and blueprint as the ``.rrd`` of a bag
(``rerun_view``), logged message by message as they arrive (no rclpy here: ``cli/view.py`` subscribes and calls the
``on_*`` methods with decoded messages, rclpy's or rosbags', which share field names).

Timeline ``sim_time``: the messages' header stamps (simulation time on a simulated graph, whose clock starts at 0, as
the bag view's). The flown path is re-logged every ``TRAIL_EVERY`` odometry messages, so the viewer is not flooded.
"""
from __future__ import annotations

import numpy as np

from cinecopter_ros.ros.stamps import stamp_nanoseconds
from cinecopter_ros.viz import lens, metrics
from cinecopter_ros.viz.flight_data import _read_plan
from cinecopter_ros.viz.scene import SUBJECT_COLOUR
from cinecopter_ros.viz.rerun_view import (SERIES, TIMELINE, blueprint, log_drone_body, log_pinhole_static,
                                           log_plan)

TRAIL_EVERY = 10


def _vec(v) -> list:
    return [v.x, v.y, v.z]


def _quat(q) -> list:
    return [q.x, q.y, q.z, q.w]


class LiveScene:
    """Log what arrives from the graph into a rerun recording stream ``rec``."""

    def __init__(self, rec, hfov_deg: float | None = None):
        import rerun as rr

        self.rr, self.rec = rr, rec
        self.hfov_deg = hfov_deg
        self.counts: dict[str, int] = {}
        self._plan = None
        self._path = np.zeros((0, 3))
        self._trajectory = None
        self._trail: list = []
        self._setpoint = None
        self._camera_started = False
        self._last_ns = 0
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        log_drone_body(rec, rr)
        for path, colour in SERIES.items():
            rec.log(path, rr.SeriesLines(colors=[colour], names=[path.rsplit("/", 1)[-1]], widths=[1.5]), static=True)

    @staticmethod
    def default_blueprint():
        return blueprint()

    def _at(self, msg) -> None:
        self._last_ns = stamp_nanoseconds(msg.header.stamp)
        self.rec.set_time(TIMELINE, duration=self._last_ns * 1e-9)

    def _count(self, topic: str) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def _scalar(self, path: str, value: float) -> None:
        if np.isfinite(value):
            self.rec.log(path, self.rr.Scalars(float(value)))

    # the plan -----------------------------------------------------------------------------------------------------
    def on_plan(self, msg) -> None:
        self._count("/flight_plan/active")
        self._plan = msg
        if self.hfov_deg is None:
            self.hfov_deg = lens.horizontal_fov_deg(msg.drone)
        self._log_plan()

    def on_path(self, msg) -> None:
        self._count("/trajectory/path")
        self._path = np.array([_vec(p.pose.position) for p in msg.poses], dtype=float).reshape(-1, 3)
        self._log_plan()

    def on_trajectory(self, msg) -> None:
        self._count("/trajectory/active")
        self._trajectory = msg

    def _log_plan(self) -> None:
        if self._plan is not None:
            waypoints, legs, _ = _read_plan(self._plan)
            log_plan(self.rec, self.rr, waypoints, legs, self._path)

    # motion ------------------------------------------------------------------------------------------------------
    def on_odom(self, msg) -> None:
        """/drone/odom: the drone's pose, the flown path, the flown speed (twist in base_link: its norm)."""
        self._count("/drone/odom")
        rr = self.rr
        self._at(msg)
        p = _vec(msg.pose.pose.position)
        self.rec.log("world/drone", rr.Transform3D(translation=p, quaternion=_quat(msg.pose.pose.orientation)))
        self._scalar("plots/speed/flown", float(np.linalg.norm(_vec(msg.twist.twist.linear))))
        if self._setpoint is not None:
            self._scalar("plots/errors/tracking_m", float(np.linalg.norm(np.subtract(p, self._setpoint))))
        self._trail.append(p)
        if len(self._trail) % TRAIL_EVERY == 1:
            self.rec.log("world/trajectory/flown", rr.LineStrips3D([self._trail], colors=[(255, 127, 14)],
                                                                   radii=0.02))

    def on_setpoint(self, msg) -> None:
        """/mission/flat_setpoint: the reference point, its speed and the ν_i of the leg flown."""
        self._count("/mission/flat_setpoint")
        rr = self.rr
        self._at(msg)
        self._setpoint = _vec(msg.position)
        self.rec.log("world/reference", rr.Points3D([self._setpoint], radii=0.06, colors=[(31, 119, 180)]))
        self._scalar("plots/speed/reference", float(np.linalg.norm(_vec(msg.velocity))))
        for name, v in (("acceleration", msg.acceleration), ("jerk", msg.jerk), ("snap", msg.snap)):
            self._scalar(f"plots/{name}/reference", float(np.linalg.norm(_vec(v))))
        if self._trajectory is not None and self._trajectory.plan_id == msg.plan_id and self._trajectory.pieces:
            legs = metrics.legs_at(np.array([msg.trajectory_time]), self._trajectory)
            self._scalar("plots/speed/limit", float(metrics.speed_limits_at(legs, self._trajectory)[0]))

    def on_camera_pose(self, msg) -> None:
        """/camera/pose: the pinhole's pose (the frustum and the view through the lens follow it)."""
        self._count("/camera/pose")
        rr = self.rr
        self._at(msg)
        q = _quat(msg.pose.orientation)
        self.rec.log("world/camera", rr.Transform3D(translation=_vec(msg.pose.position), quaternion=q))
        if not self._camera_started:
            self._camera_started = True
            log_pinhole_static(self.rec, rr)
            self._log_zoom(1.0)
        angles = np.degrees(metrics.camera_angles(np.array([q])))[0]
        for k, axis in enumerate(("yaw", "pitch", "roll")):
            self._scalar(f"plots/camera/{axis}/flown", angles[k])

    def on_zoom(self, msg) -> None:
        """/camera/zoom (no header: at the last stamp seen; the simulator publishes it with /camera/pose): the
        pinhole's focal length z·f₀."""
        self._count("/camera/zoom")
        self.rec.set_time(TIMELINE, duration=self._last_ns * 1e-9)
        self._scalar("plots/camera/zoom/flown", float(msg.data))
        if self._camera_started:
            self._log_zoom(float(msg.data))

    def _log_zoom(self, zoom: float) -> None:
        k = lens.intrinsics(zoom, self.hfov_deg or lens.NOMINAL_HFOV_DEG)[0]
        self.rec.log("world/camera/frustum", self.rr.Pinhole(image_from_camera=k.T.copy(),
                                                             resolution=list(lens.RESOLUTION)))

    def on_subject(self, name: str, msg) -> None:
        """/targets/NAME/pose: the subject where the tracker saw it (a NaN pose is not drawn)."""
        self._count(f"/targets/{name}/pose")
        p = _vec(msg.pose.position)
        if not np.all(np.isfinite(p)):
            return
        self._at(msg)
        self.rec.log(f"world/subjects/{name}", self.rr.Points3D([p], radii=0.3, colors=[SUBJECT_COLOUR],
                                                                 labels=[name]))

    def on_camera_reference(self, msg) -> None:
        self._count("/camera/reference")
        self._at(msg)
        angles = np.degrees(metrics.camera_angles(np.array([_quat(msg.orientation)])))[0]
        for k, axis in enumerate(("yaw", "pitch", "roll")):
            self._scalar(f"plots/camera/{axis}/reference", angles[k])
        self._scalar("plots/camera/zoom/reference", float(msg.zoom))
