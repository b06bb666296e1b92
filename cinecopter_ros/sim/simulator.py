"""The simulated drone as one object: sensors, autopilot (estimator, failsafes, flight controller), quadrotor model,
wind, gimbal, zoom.

This is what the ROS simulator node wraps (no rclpy here). Each `step(period)` (10 ms in the graph) runs the
autopilot once on its estimate of the state and the references, integrates the true model with RK4 substeps of at
most 5 ms (>= 200 Hz) under the held rotor command, moves the gimbal and the zoom, then samples the sensors at the
new instant and feeds the estimator. The autopilot's model is the airframe's with the calibration errors of a
`Mismatch`; with the `perfect` sensor option and no mismatch it flies on the true state of the true model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cinecopter_ros.attitude_fusion import zyx_angles
from cinecopter_ros.frames import BASE_LINK, CAMERA_LINK, CAMERA_OPTICAL, MAP, OPTICAL_IN_CAMERA_XYZW
from cinecopter_ros.sim.controller import ControlOutput, FlatSetpoint, FlightController
from cinecopter_ros.sim.estimator import LatencyKalman
from cinecopter_ros.sim.failsafe import HOVER_NO_FIX, HeadingSelector, SetpointGuard
from cinecopter_ros.sim.mismatch import Mismatch
from cinecopter_ros.sim.sensing import SensorSpec, Sensors
from cinecopter_ros.sim.gimbal import JOINT_NAMES, Zoom, make_gimbal, zyx_matrix
from cinecopter_ros.sim.gimbal_reference import GimbalReference
from cinecopter_ros.sim.integrator import substeps_for
from cinecopter_ros.sim.params import G, QuadrotorParams
from cinecopter_ros.sim.quadrotor import (I_POS, I_QUAT, I_RATE, I_VEL, QuadState, Quadrotor, SimulationDiverged,
                                          hover_state_at, matrix_to_quat)
from cinecopter_ros.sim.wind import WindModel
from cinecopter_ros.vec3 import all_finite
from cinecopter_ros.quaternion import matrix_from_xyzw, xyzw_from_matrix

__all__ = ["Autopilot", "AutopilotOutput", "STATIC_TRANSFORMS", "Simulator", "SimulationDiverged", "hover_state_at"]

#: /tf_static: (parent, child, translation m, rotation x, y, z, w). The optical frame shares the camera's origin.
STATIC_TRANSFORMS = ((CAMERA_LINK, CAMERA_OPTICAL, np.zeros(3), np.asarray(OPTICAL_IN_CAMERA_XYZW, dtype=float)),)


@dataclass
class AutopilotOutput:
    control: ControlOutput
    status: str  # SetpointGuard status (ok / holding_last_safe_setpoint:* / hover_failsafe:*)
    failsafe: bool
    heading_source: str  # camera / setpoint / hold
    setpoint: FlatSetpoint  # what was flown
    fix_age: float = 0.0  # s since the estimate's newest position fix


class Autopilot:
    """Failsafes + heading selection + FlightController, fed by time-stamped references (sim time, s), flying on
    the state it is given (its estimate). Without a position fix for `fix_timeout` it brakes and holds hover on its
    last (dead-reckoned) estimate, reported as HOVER_NO_FIX, until the fixes are back and a setpoint resumes from
    where it holds."""

    def __init__(self, params: QuadrotorParams, config: dict | None = None, stale_timeout: float = 0.5,
                 heading_slew_rate: float = math.radians(18.0), fix_timeout: float = math.inf):
        self.controller = FlightController(params, config)
        self.guard = SetpointGuard(stale_timeout=stale_timeout)
        self.heading = HeadingSelector(camera_timeout=stale_timeout, max_rate=heading_slew_rate)
        self.fix_timeout = float(fix_timeout)
        self.fix_lost = False

    def submit_flat_setpoint(self, setpoint: FlatSetpoint, stamp: float) -> str:
        return self.guard.submit(setpoint, stamp)

    def submit_setpoint_heading(self, heading: float, rate: float, stamp: float) -> bool:
        return self.heading.submit_setpoint(heading, rate, stamp)

    def submit_camera_heading(self, heading: float, rate: float, acceleration: float, stamp: float) -> bool:
        return self.heading.submit_camera(heading, rate, acceleration, stamp)

    def update(self, x: np.ndarray, now: float, dt: float, fix_age: float = 0.0) -> AutopilotOutput:
        lost = fix_age > self.fix_timeout
        if lost:
            self.guard.hold(HOVER_NO_FIX, now, x[0:3], x[3:6])
        elif self.fix_lost:
            self.guard.release()
        self.fix_lost = lost
        g = self.guard.current(now, x[0:3], x[3:6])
        self.controller.hold_integral = g.failsafe
        yaw_now = zyx_angles(QuadState(x).rotation)[0]
        psi, rate, acc, src = self.heading.update(now, dt, yaw_now)
        out = self.controller.update(x, g.setpoint, psi, rate, dt, acc)
        return AutopilotOutput(out, g.status, g.failsafe, src, g.setpoint, fix_age)


class Simulator:
    """Holds the state and sim time; `step(period)` advances both.

    Args:
        params: physical parameters (`QuadrotorParams.from_dict(profile.physical)`).
        home: ENU start position (m), hovering; yaw: ENU heading (rad).
        camera: (pitch, roll) of the camera at the start (rad, FLU: the plan's ``start_camera``), held in the world
            by the gimbal from the first instant; zoom: the start magnification.
        wind: a WindModel (default: no wind).
        zoom_range: (zoom_min, zoom_max) of the profile.
        camera_rate: the profile's camera rate bound (rad/s), which what the gimbal holds never exceeds.
        autopilot_config: dict overriding `params.extra['autopilot']`.
        autopilot_params: the autopilot's nominal model if it should differ from the true one (robustness tests);
            otherwise `mismatch` makes it from the true one.
        sensing: the sensor option (`sim.sensing.sensor_spec`); default: the true state (perfect).
        mismatch: calibration errors of the autopilot's model (default none); its signs and the sensor noise are
            drawn from `seed`.
        dropouts: intervals (start s, duration s) without position fixes.
        period: the autopilot's period (s), the one `step` advances by.
    """

    MAX_REFERENCE_HOLD = 0.1  # s without a newer camera reference before the gimbal holds the last one still
    # below the heading's 18 deg/s: the ANAFI's camera yaw is its body's within 5 deg, and its body overshoots the
    # heading's slew (21.2 deg/s flown after an interruption at 18 deg/s for both, 19.3 with this)
    CAMERA_REJOIN_RATE = math.radians(15.0)

    def __init__(self, params: QuadrotorParams, home=(0.0, 0.0, 0.0), yaw: float = 0.0, wind: WindModel | None = None,
                 zoom_range=(1.0, 3.0), autopilot_config: dict | None = None, physics_rate_hz: float = 200.0,
                 autopilot_params: QuadrotorParams | None = None, sensing: SensorSpec | None = None,
                 mismatch: Mismatch | None = None, seed: int = 0, dropouts=(), period: float = 0.01,
                 camera=(0.0, 0.0), zoom: float = 1.0, camera_rate: float = math.inf):
        self.params = params
        self.model = Quadrotor(params, min_rate_hz=physics_rate_hz)
        self.x = hover_state_at(home, yaw, params)
        self.time = 0.0
        self.period = float(period)
        self.wind = wind or WindModel()
        self.mismatch = mismatch or Mismatch()
        self.sensing = sensing or SensorSpec.perfect()
        self.sensors = Sensors(self.sensing, self.period, seed, dropouts)
        self.estimator = None if self.sensing.is_perfect and not dropouts else LatencyKalman(
            self.sensing, self.period, self.x[I_POS], self.x[I_VEL])
        self.imu = None  # the newest ImuSample (attitude estimate and gyro rates)
        self.autopilot = Autopilot(autopilot_params or self.mismatch.nominal(params, seed), autopilot_config,
                                   fix_timeout=self.sensing.fix_timeout if self.estimator else math.inf)
        self._settle_hover_integral()
        self.autopilot.submit_flat_setpoint(FlatSetpoint.hover(home), 0.0)
        self.autopilot.submit_setpoint_heading(yaw, 0.0, 0.0)
        self.gimbal = make_gimbal(params.extra.get("gimbal"))
        zs = params.extra.get("zoom", {}) or {}
        self.zoom = Zoom(zoom_range[0], zoom_range[1], float(zs.get("rate_max", 1.0)), initial=zoom)
        self.camera_offset = np.asarray((params.extra.get("camera", {}) or {}).get("offset", [0.0, 0.0, 0.0]), float)
        hs = self.autopilot.heading  # the camera link fails over when the heading's does
        # a profile whose camera is slower than the rejoin rate rejoins at its own bound
        self.camera_reference = GimbalReference(self.MAX_REFERENCE_HOLD, hs.camera_timeout,
                                                min(self.CAMERA_REJOIN_RATE, camera_rate), hs.max_acc, camera_rate)
        self._zoom_ref = self.zoom.value
        # until the first camera reference the camera keeps the start pitch and roll and follows the heading
        self.camera_start = tuple(float(a) for a in camera)
        # a mechanical gimbal starts settled there (its joints have no history yet)
        self.camera_rotation = self.gimbal.update(self.state.rotation, zyx_matrix(yaw, *self.camera_start), 60.0)
        self.last: AutopilotOutput | None = None

    def _settle_hover_integral(self) -> None:
        """The drone starts hovering as after a take-off: its position loop's integral holds the steady state of
        hover, the collective its model lacks (m_true k_model / (m_model k_true) - 1) g, not zero, which would make
        a mismatched autopilot sag at the start of every flight while the integral winds up."""
        c = self.autopilot.controller
        lift = float(np.sum(self.params.thrust_axes[:, 2]))
        w2 = self.params.mass * G / (self.params.k_thrust * lift)  # true hover speed squared
        t_z = c.params.k_thrust * lift * w2 / c.m  # the collective the model then sees (per unit mass)
        if c.gains.ki[2] > 0:
            c.integral[2] = (t_z - G) / c.gains.ki[2]

    @classmethod
    def from_dict(cls, physical: dict, **kw) -> "Simulator":
        return cls(QuadrotorParams.from_dict(physical), **kw)

    # ------------------------------------------------------------------ references
    def set_camera_reference(self, orientation, zoom: float | None = None, stamp: float | None = None,
                             angular_velocity=None) -> None:
        """Camera orientation reference in the world: a 3x3 matrix or a quaternion (x, y, z, w); optional zoom.
        With its stamp and angular velocity (in map) the gimbal carries it forward at that rate; what it holds
        without newer references and how it rejoins them: `GimbalReference`."""
        o = np.asarray(orientation, dtype=float)
        if o.shape == (4,):
            if not all_finite(o) or np.linalg.norm(o) < 1e-9:
                raise ValueError(f"camera reference: bad quaternion {orientation!r}")
            o = matrix_from_xyzw(o)
        elif o.shape != (3, 3) or not all_finite(o):
            raise ValueError("camera reference: must be a quaternion (x, y, z, w) or a 3x3 rotation")
        self.camera_reference.submit(o, self.time, stamp, angular_velocity)
        if zoom is not None and math.isfinite(zoom):
            self._zoom_ref = float(zoom)

    # ------------------------------------------------------------------ time
    def estimate(self) -> np.ndarray:
        """The state vector the autopilot flies on: estimated position and velocity, attitude estimate and gyro
        rates (true rotor speeds: the ESCs report them); the true state itself with perfect sensing."""
        if self.estimator is None:
            return self.x
        x = self.x.copy()
        x[I_POS], x[I_VEL] = self.estimator.position, self.estimator.velocity
        if self.imu is not None:
            x[I_QUAT] = matrix_to_quat(self.imu.rotation)
            x[I_RATE] = self.imu.body_rates
        return x

    def step(self, period: float | None = None) -> AutopilotOutput:
        period = self.period if period is None else period
        if self.estimator is not None and abs(period - self.period) > 1e-12:
            raise ValueError(f"Simulator.step: the sensors run at the period {self.period} s, got {period}")
        fix_age = self.estimator.fix_age(self.time) if self.estimator is not None else 0.0
        out = self.autopilot.update(self.estimate(), self.time, period, fix_age)
        n = substeps_for(period, self.model.min_rate_hz)  # the substeps Quadrotor.step integrates (one wind each)
        h = period / n
        # wind sampled per substep, so gusts are resolved at the physics rate
        winds = np.array([self.wind(self.time + k * h) for k in range(n)])
        v_before = self.x[I_VEL].copy()
        self.x = self.model.step(self.x, out.control.rotor_speeds, period, winds)
        self.time += period
        if self.estimator is not None:
            s = self.state
            self.imu = self.sensors.sample(self.time, s.position, s.velocity, s.rotation, s.body_rates,
                                           s.velocity - v_before)
            self.estimator.predict(self.imu.delta_velocity)
            self.estimator.correct(self.sensors.arrived(self.time))
        R = self.state.rotation
        yaw = zyx_angles(R)[0]
        # stale references turn with the drone's own yaw, not the heading it is commanded: that one moves in steps
        # when setpoints come late in pairs, and the held camera with it (chaos flight 512)
        ref = self.camera_reference.update(self.time, period, yaw, zyx_matrix(yaw, *self.camera_start))
        self.camera_rotation = self.gimbal.update(R, ref, period)
        self.zoom.update(self._zoom_ref, period)
        self.last = out
        return out

    # ------------------------------------------------------------------ outputs (what the node publishes)
    @property
    def state(self) -> QuadState:
        return QuadState(self.x)

    def ground_truth(self) -> dict:
        """/drone/ground_truth content, the true state: pose in map (ENU), twist in base_link (FLU)."""
        s = self.state
        return {"position": s.position.copy(), "orientation_xyzw": s.quaternion_xyzw,
                "linear_velocity_body": s.velocity_body, "angular_velocity_body": s.body_rates.copy(),
                "velocity_world": s.velocity.copy(), "pose_covariance": np.zeros(36),
                "twist_covariance": np.zeros(36)}

    def odometry(self) -> dict:
        """/drone/odom content, the autopilot's estimate, with the covariances (row-major 6x6, ROS order: x, y, z,
        then rotations about x, y, z): the filter's own for position and velocity, the sensor model's for the
        attitude and the rates."""
        if self.estimator is None:
            return self.ground_truth()
        x = self.estimate()
        s = QuadState(x)
        R = s.rotation
        e, spec = self.estimator, self.sensing
        pose = np.zeros((6, 6))
        pose[:3, :3] = np.diag(e.position_variance)
        pose[3:, 3:] = np.diag(spec.attitude_noise**2)
        twist = np.zeros((6, 6))
        twist[:3, :3] = R.T @ np.diag(e.velocity_variance) @ R  # the velocity is given in base_link
        twist[3:, 3:] = np.eye(3) * spec.gyro_noise**2
        return {"position": s.position.copy(), "orientation_xyzw": s.quaternion_xyzw,
                "linear_velocity_body": R.T @ s.velocity, "angular_velocity_body": s.body_rates.copy(),
                "velocity_world": s.velocity.copy(), "pose_covariance": pose.ravel(),
                "twist_covariance": twist.ravel()}

    def camera_pose(self):
        """(position ENU, quaternion x, y, z, w) of the camera frame (FLU, x = optical axis) in map."""
        s = self.state
        pos = s.position + s.rotation @ self.camera_offset
        q = xyzw_from_matrix(self.camera_rotation)
        return pos, q

    def transforms(self) -> tuple:
        """/tf: map -> base_link (the true pose) and base_link -> camera_link (camera mount and gimbal), as
        (parent, child, translation m, rotation x, y, z, w); composed they give :meth:`camera_pose`."""
        s = self.state
        return ((MAP, BASE_LINK, s.position.copy(), s.quaternion_xyzw),
                (BASE_LINK, CAMERA_LINK, self.camera_offset.copy(), xyzw_from_matrix(self.gimbal.relative)))

    def gimbal_joints(self) -> dict:
        return dict(zip(JOINT_NAMES, self.gimbal.joints()))
