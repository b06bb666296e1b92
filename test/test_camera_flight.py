"""Thesis example 1 (Table 1.1) flown in the simulator with the camera controller: rate, framing, FOH vs ZOH."""
from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest

from scipy.spatial.transform import Rotation

from conftest import plan_once

from cinecopter_ros.camera.controller import CameraController, CameraControlConfig
from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.flightplan.model import Poi
from cinecopter_ros.profiles import load_profile
from cinecopter_ros.sim.controller import FlatSetpoint
from cinecopter_ros.sim.params import QuadrotorParams
from cinecopter_ros.sim.simulator import Simulator

ROOT = Path(__file__).resolve().parents[1]
TUNED = CameraControlConfig.from_yaml(ROOT / "config" / "camera_mpc.yaml")
DT = 0.01


@lru_cache(maxsize=None)
def example1():
    r = parse_and_validate((ROOT / "config" / "plans" / "example1.yaml").read_text())
    return r, plan_once("bspline", r.prepared).trajectory


@lru_cache(maxsize=None)
def fly(hold: str = "foh", extra: float = 2.0):
    r, traj = example1()
    profile = load_profile(r.drone)
    cfg = CameraControlConfig(**{**TUNED.__dict__, "hold": hold})
    cam = CameraController(r.plan, traj, profile, cfg)
    sim = Simulator(QuadrotorParams.from_dict(profile.physical), home=traj.evaluate(0.0), yaw=0.0,
                    zoom_range=(profile.zoom_min, profile.zoom_max))
    n = int(round((traj.duration + extra) / DT))
    log = {k: [] for k in ("t", "cam_R", "cam_pos", "ref_R", "ref_w", "leg")}
    for k in range(n):
        t = k * DT
        tt = min(t, traj.duration)
        derivs = [traj.evaluate(tt, q) for q in range(5)]
        if t > traj.duration:
            derivs = [derivs[0]] + [np.zeros(3)] * 4
        sim.autopilot.submit_flat_setpoint(FlatSetpoint(*derivs), sim.time)
        c = cam.step(tt)
        sim.autopilot.submit_camera_heading(c.heading, c.yaw_rate, c.yaw_acceleration, sim.time)
        sim.set_camera_reference(c.orientation, c.zoom)
        sim.step(DT)
        pos, q = sim.camera_pose()
        log["t"].append(t + DT)
        log["cam_R"].append(Rotation.from_quat(q).as_matrix())
        log["cam_pos"].append(pos)
        log["ref_R"].append(c.orientation)
        log["ref_w"].append(c.angular_velocity)
        log["leg"].append(traj.segment_at(tt))
    return {k: np.array(v) for k, v in log.items()}, r, traj


def _rates(R, dt=DT):
    rot = Rotation.from_matrix(R)
    return (rot[:-1].inv() * rot[1:]).magnitude() / dt


@pytest.mark.slow
def test_camera_rotation_rate_norm_stays_under_20_deg_s():
    log, _, _ = fly()
    ref_rate = np.degrees(np.linalg.norm(log["ref_w"], axis=1))
    actual = np.degrees(_rates(log["cam_R"]))
    print(f"example 1: max camera rate reference {ref_rate.max():.2f} deg/s, flown {actual.max():.2f} deg/s")
    assert ref_rate.max() <= 20.0
    assert actual.max() <= 20.0


def test_framing_error_on_the_poi_legs():
    log, r, traj = fly()
    poi_legs = [i for i, w in enumerate(r.plan.waypoints) if i > 0 and isinstance(w.segment.camera.yaw, Poi)]
    assert poi_legs == [2, 3]
    poi = np.array(r.plan.waypoints[2].segment.camera.yaw.point, float)
    on = np.isin(log["leg"], poi_legs) & (log["t"] <= traj.duration)
    to_poi = poi - log["cam_pos"][on]
    to_poi /= np.linalg.norm(to_poi, axis=1)[:, None]
    axis = log["cam_R"][on][:, :, 0]
    err = np.degrees(np.arccos(np.clip(np.sum(axis * to_poi, axis=1), -1, 1)))
    rms = math.sqrt(float((err ** 2).mean()))
    print(f"example 1 POI legs: framing error RMS {rms:.3f} deg, max {err.max():.3f} deg over {on.sum()} samples")
    assert rms < 1.0
    assert err.max() < 3.0


def _angular_jerk(w, dt=DT):
    return np.linalg.norm(np.diff(w, n=2, axis=0), axis=1) / dt**2


@pytest.mark.slow
def test_foh_gives_a_lower_camera_angular_jerk_than_zoh():
    foh, _, _ = fly("foh")
    zoh, _, _ = fly("zoh")
    # the yaw channel (the NMFC, where FOH and ZOH differ) and the whole camera (pitch/roll smoothing is the same)
    yf, yz = (np.abs(np.diff(f["ref_w"][:, 2], n=2)) / DT**2 for f in (foh, zoh))
    jf, jz = _angular_jerk(foh["ref_w"]), _angular_jerk(zoh["ref_w"])
    y_max, y_rms = yf.max() / yz.max(), math.sqrt((yf ** 2).mean() / (yz ** 2).mean())
    ratio_rms = math.sqrt((jf ** 2).mean() / (jz ** 2).mean())
    print(f"camera angular jerk FOH/ZOH: yaw channel max {yf.max():.4g}/{yz.max():.4g} = {y_max:.3f}, RMS ratio "
          f"{y_rms:.3f}; whole camera RMS ratio {ratio_rms:.3f} (max {jf.max():.4g}/{jz.max():.4g})")
    assert y_max < 0.5 and y_rms < 0.5
    assert ratio_rms < 1.0
