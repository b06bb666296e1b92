"""The graph's per-period chain in one process and without ROS: what the distributed graph is measured against.

Shaped as rotorpy's ``simulate.py``, a plain loop of pure objects. Per period of simulation time, in the graph's
order (docs/ros-interfaces.md, the 100 Hz chain): the mission executor's flat reference (mission/executor.py), the
camera controller's step for it (camera/controller.py, NMFC + MPC), the attitude fusion of both
(camera/attitude_adapter.py), then the simulator with its autopilot on them (sim/simulator.py), whose outputs
(estimate, true state, camera pose, transforms) are computed every output period as the simulator node does. Nothing
is serialised or recorded: the gap between this loop and the graph is the cost of the distribution itself.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from cinecopter_ros.camera.attitude_adapter import AttitudeFusion
from cinecopter_ros.camera.controller import CameraController, CameraControlConfig
from cinecopter_ros.mission.executor import FlightInputs, MissionExecutor
from cinecopter_ros.mission.heading import plan_heading
from cinecopter_ros.mission.preroll import on_start, preroll_seconds
from cinecopter_ros.quaternion import matrix_from_xyzw, yaw_from_xyzw
from cinecopter_ros.sim.controller import FlatSetpoint
from cinecopter_ros.sim.mismatch import Mismatch
from cinecopter_ros.sim.sensing import sensor_spec
from cinecopter_ros.sim.simulator import Simulator


@dataclass
class LoopRun:
    """One flight of the loop: simulation and process CPU time (s), periods stepped, and what it flew."""

    sim_time: float
    wall_time: float
    cpu_time: float
    periods: int
    max_position_error: float
    succeeded: bool
    per_period_s: dict  # mean wall time per period of each stage: executor, camera, fusion, simulator


    @property
    def real_time_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf


def fly_loop(accepted, trajectory, profile, camera_config: CameraControlConfig | None = None, period: float = 0.01,
             output_period: float = 0.02, mismatch=(0.03, 0.05, 0.05), seed: int = 0, after: float = 1.0) -> LoopRun:
    """Fly ``trajectory`` (planned for ``accepted``, a flightplan.accepted.AcceptedPlan) from a hover at waypoint 0 as ``cinecopter
    fly`` does (start camera, pre-roll, sensing and mismatch of config/simulator.yaml), until ``after`` s past the
    mission's end."""
    plan = accepted.plan
    sc = plan.effective_start_camera()
    home = [float(v) for v in plan.waypoints[0].position]
    sim = Simulator.from_dict(profile.physical, home=home, yaw=math.radians(sc.effective("yaw")),
                              zoom_range=(profile.zoom_min, profile.zoom_max), camera_rate=profile.camera_rate,
                              sensing=sensor_spec(profile.physical.get("sensing"), ""), mismatch=Mismatch(*mismatch),
                              seed=seed, period=period,
                              camera=[math.radians(sc.effective("pitch")), math.radians(sc.effective("roll"))],
                              zoom=float(sc.effective("zoom")))
    config = camera_config or CameraControlConfig()
    heading, _ = plan_heading(accepted, trajectory, config.rate_margin)
    mission = MissionExecutor(FlightInputs.whole(accepted.plan_id, trajectory, heading), accepted.prepared.limits)
    camera = CameraController(plan, trajectory, profile, config)
    fusion = AttitudeFusion.from_profile(profile)
    every = max(1, round(output_period / period))

    wall0, cpu0 = time.perf_counter(), time.process_time()
    _, q = sim.camera_pose()
    camera.start_from(matrix_from_xyzw(np.asarray(q)))
    preroll = preroll_seconds(q, getattr(heading, "camera_start", None), getattr(heading, "camera_rate", 0.0) or 1.0,
                              config.preroll_acceleration)
    mission.start(sim.time, sim.state.position, yaw_from_xyzw(*sim.state.quaternion_xyzw), preroll=preroll)
    worst, step, end = 0.0, 0, None
    spent = dict.fromkeys(("executor", "camera", "fusion", "simulator"), 0.0)
    clock = time.perf_counter
    while end is None or sim.time < end + after - 1e-9:
        now = sim.time
        t0 = clock()
        ref = mission.reference(now)
        t1 = clock()
        cmd = camera.step(ref.trajectory_time, 1, now=now)
        t2 = clock()
        fusion.update(ref.acceleration, ref.velocity, cmd.heading, cmd.orientation)
        t3 = clock()
        sim.autopilot.submit_flat_setpoint(FlatSetpoint(ref.position, ref.velocity, ref.acceleration, ref.jerk,
                                                        ref.snap), now)
        sim.autopilot.submit_setpoint_heading(ref.heading, ref.heading_rate, now)
        sim.autopilot.submit_camera_heading(cmd.heading, cmd.yaw_rate, cmd.yaw_acceleration, now)
        sim.set_camera_reference(cmd.orientation, cmd.zoom, now, cmd.angular_velocity)
        sim.step(period)
        step += 1
        if step % every == 0:
            sim.odometry(), sim.ground_truth(), sim.transforms(), sim.gimbal_joints()
            _, q = sim.camera_pose()
            if mission.phase in ("approach", "preroll"):  # the executor node's /camera/pose callback
                mission.preroll.aligned = on_start(q, getattr(heading, "camera_start", None))
        t4 = clock()
        for key, dt in zip(spent, (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
            spent[key] += dt
        worst = max(worst, float(np.linalg.norm(sim.state.position - ref.position)))
        if end is None and mission.finished:
            end = sim.time
    return LoopRun(sim.time, time.perf_counter() - wall0, time.process_time() - cpu0, step, worst, mission.succeeded,
                   {k: v / max(step, 1) for k, v in spent.items()})
