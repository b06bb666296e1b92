"""A recorded flight as a rerun recording (.rrd): the 3D scene and the time series, on the bag's time.

Timeline ``sim_time``: seconds since the bag's first message (simulation time in our simulated flights, whose clock
starts at 0). Entities (ENU, metres; angles in degrees in the plots):

* ``world/plan/corridors`` (cylinders r_corr,i around each leg), ``world/plan/spheres`` (validation spheres r_wi after
  preprocessing), ``world/plan/waypoints``, ``world/plan/poi`` (points of interest and vertigo targets);
* ``world/trajectory/planned`` (the planned path), ``world/trajectory/flown`` (/drone/ground_truth), ``world/reference``
  (the setpoint flown now), ``world/drone`` (pose over time, a box for the body), ``world/camera`` (camera pose over
  time) with ``world/camera/frustum`` (a pinhole whose focal length follows the zoom), ``world/subjects/NAME`` (a
  moving subject of /targets/NAME/pose over time, and its path);
* ``plots/speed/*`` (‖ζ̇_ref‖, ‖ζ̇‖ and the per-leg reference ν_i), ``plots/{acceleration,jerk,snap}/*`` (norms of
  the reference's derivatives and the bounds), ``plots/camera/{yaw,pitch,roll,zoom}/*`` (flown, reference and, for
  yaw, the executor's FlatSetpoint.heading), ``plots/errors/*`` (tracking, framing, POI framing);
* ``log`` (/rosout and the autopilot's failsafe transitions).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from cinecopter_ros.viz import lens, metrics
from cinecopter_ros.viz.scene import SUBJECT_COLOUR, ground_grid, poi_points
from cinecopter_ros.viz.flight_data import FlightData, load_flight

TIMELINE = "sim_time"
FRUSTUM_DEPTH_M = 1.5

# (path, colour RGB) of every time series, for the plot legends and for tests.
SERIES = {
    "plots/speed/reference": (31, 119, 180), "plots/speed/flown": (255, 127, 14), "plots/speed/limit": (214, 39, 40),
    "plots/acceleration/reference": (31, 119, 180), "plots/acceleration/bound": (214, 39, 40),
    "plots/jerk/reference": (31, 119, 180), "plots/jerk/bound": (214, 39, 40),
    "plots/snap/reference": (31, 119, 180), "plots/snap/bound": (214, 39, 40),
    "plots/camera/yaw/flown": (255, 127, 14), "plots/camera/yaw/reference": (31, 119, 180),
    "plots/camera/yaw/executor_heading": (150, 150, 150),
    "plots/camera/pitch/flown": (255, 127, 14), "plots/camera/pitch/reference": (31, 119, 180),
    "plots/camera/roll/flown": (255, 127, 14), "plots/camera/roll/reference": (31, 119, 180),
    "plots/camera/zoom/flown": (255, 127, 14), "plots/camera/zoom/reference": (31, 119, 180),
    "plots/errors/tracking_m": (44, 160, 44), "plots/errors/framing_deg": (148, 103, 189),
    "plots/errors/poi_framing_deg": (140, 86, 75),
}


def _time(rr, t: np.ndarray):
    return [rr.TimeColumn(TIMELINE, duration=np.asarray(t, dtype=float))]


def _scalars(rec, rr, path: str, t: np.ndarray, values: np.ndarray) -> None:
    t, values = np.asarray(t, dtype=float), np.asarray(values, dtype=float)
    ok = np.isfinite(values)
    if not ok.any():
        return
    name = path.rsplit("/", 1)[-1]
    rec.log(path, rr.SeriesLines(colors=[SERIES.get(path, (120, 120, 120))], names=[name], widths=[1.5]), static=True)
    rec.send_columns(path, indexes=_time(rr, t[ok]), columns=rr.Scalars.columns(scalars=values[ok]))


def _z_to(direction: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w) turning +z onto ``direction`` (rerun's cylinders stand on their local z axis)."""
    from scipy.spatial.transform import Rotation
    d = direction / np.linalg.norm(direction)
    axis = np.cross([0.0, 0.0, 1.0], d)
    angle = np.arctan2(np.linalg.norm(axis), d[2])
    if np.linalg.norm(axis) < 1e-12:
        axis = np.array([1.0, 0.0, 0.0])
    return Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_quat()


def _log_plan(rec, rr, data: FlightData) -> None:
    log_plan(rec, rr, data.waypoints, data.legs, data.planned_path)


def log_plan(rec, rr, waypoints: list, legs_all: list, planned_path: np.ndarray) -> None:
    """The plan (static): corridors, spheres, waypoints, POI, planned path and the ground grid around them."""
    legs = [leg for leg in legs_all if not leg.is_hold and leg.corridor_radius > 0
            and np.linalg.norm(leg.end - leg.start) > 0]
    if legs:
        rec.log("world/plan/corridors", rr.Cylinders3D(
            lengths=[float(np.linalg.norm(leg.end - leg.start)) for leg in legs],
            radii=[leg.corridor_radius for leg in legs],
            centers=[(leg.start + leg.end) / 2 for leg in legs],
            quaternions=[_z_to(leg.end - leg.start) for leg in legs],
            colors=[(100, 160, 255, 60)], fill_mode="MajorWireframe",
            labels=[f"leg {leg.index}: r_corr {leg.corridor_radius:g} m, ν {leg.prepared_speed:.2f} m/s"
                    for leg in legs]), static=True)
    spheres = [(k, w) for k, w in enumerate(waypoints) if w.prepared_type == "sphere" and w.prepared_radius > 0]
    if spheres:
        rec.log("world/plan/spheres", rr.Ellipsoids3D(
            centers=[w.position for _, w in spheres], half_sizes=[[w.prepared_radius] * 3 for _, w in spheres],
            colors=[(255, 200, 0, 80)], fill_mode="MajorWireframe",
            labels=[f"w{k}: r {w.prepared_radius:g} m" for k, w in spheres]), static=True)
    rec.log("world/plan/waypoints", rr.Points3D(
        [w.position for w in waypoints], radii=0.08, colors=[(230, 230, 230)],
        labels=[f"w{k} {w.prepared_type}" for k, w in enumerate(waypoints)]), static=True)
    targets = poi_points(legs_all)
    if targets:
        rec.log("world/plan/poi", rr.Points3D([list(p) for p in targets], radii=0.15, colors=[(255, 60, 60)],
                                              labels=["POI (" + ", ".join(v) + ")" for v in targets.values()]),
                static=True)
    if len(planned_path) > 1:
        rec.log("world/trajectory/planned", rr.LineStrips3D([planned_path], colors=[(31, 119, 180)],
                                                            radii=0.03), static=True)
    scene = np.vstack([[w.position for w in waypoints]] + ([planned_path] if len(planned_path) else []))
    rec.log("world/ground", rr.LineStrips3D(ground_grid(scene), colors=[(90, 90, 90)], radii=0.01), static=True)


def log_drone_body(rec, rr) -> None:
    rec.log("world/drone/body", rr.Boxes3D(half_sizes=[[0.17, 0.17, 0.04]], colors=[(200, 200, 200)],
                                           fill_mode="Solid"), static=True)
    rec.log("world/drone/heading", rr.Arrows3D(vectors=[[0.4, 0, 0]], colors=[(255, 0, 0)]), static=True)


def log_pinhole_static(rec, rr) -> None:
    """The pinhole's static parts: static data would hide the zoom-dependent image_from_camera logged over time."""
    rec.log("world/camera/frustum", rr.Pinhole.from_fields(
        resolution=list(lens.RESOLUTION), camera_xyz=rr.ViewCoordinates.FLU, image_plane_distance=FRUSTUM_DEPTH_M,
        color=(148, 103, 189)), static=True)


def _log_motion(rec, rr, data: FlightData, hfov_deg: float) -> None:
    od, sp, cp, cz = data.flown, data.setpoints, data.camera_pose, data.camera_zoom
    if len(od) > 1:
        rec.log("world/trajectory/flown", rr.LineStrips3D([od["pos"]], colors=[(255, 127, 14)], radii=0.02),
                static=True)
        log_drone_body(rec, rr)
        rec.send_columns("world/drone", indexes=_time(rr, od.t),
                         columns=rr.Transform3D.columns(translation=od["pos"], quaternion=od["quat"]))
    if len(sp):
        rec.log("world/reference", rr.Points3D.from_fields(radii=0.06, colors=[(31, 119, 180)]), static=True)
        rec.send_columns("world/reference", indexes=_time(rr, sp.t),
                         columns=rr.Points3D.columns(positions=sp["pos"]))
    for name, track in data.subjects.items():
        ok = np.all(np.isfinite(track["pos"].reshape(-1, 3)), axis=1)  # a tracker's NaN is no position
        if not ok.any():
            continue
        pos = track["pos"].reshape(-1, 3)[ok]
        rec.log(f"world/subjects/{name}", rr.Points3D.from_fields(radii=0.3, colors=[SUBJECT_COLOUR], labels=[name]),
                static=True)
        rec.send_columns(f"world/subjects/{name}", indexes=_time(rr, track.t[ok]),
                         columns=rr.Points3D.columns(positions=pos))
        rec.log(f"world/subjects/{name}/path", rr.LineStrips3D([pos], colors=[SUBJECT_COLOUR], radii=0.02),
                static=True)
    if len(cp):
        rec.send_columns("world/camera", indexes=_time(rr, cp.t),
                         columns=rr.Transform3D.columns(translation=cp["pos"], quaternion=cp["quat"]))
        log_pinhole_static(rec, rr)
        # zoom z narrows the field of view: focal length z·f0 (a digital crop). Logged at the zoom samples and at
        # the first camera pose, so the frustum is defined whenever the camera is (the first zoom value until then).
        t_zoom = np.concatenate([cp.t[:1], cz.t]) if len(cz) else cp.t[:1]
        zoom = np.concatenate([cz["zoom"][:1] if len(cz) else [1.0], cz["zoom"]]) if len(cz) else np.ones(1)
        order = np.argsort(t_zoom, kind="stable")
        t_zoom, zoom = t_zoom[order], zoom[order]
        k = lens.intrinsics(zoom, hfov_deg)
        rec.send_columns("world/camera/frustum", indexes=_time(rr, t_zoom),
                         columns=rr.Pinhole.columns(image_from_camera=k.transpose(0, 2, 1)))


def _log_series(rec, rr, data: FlightData) -> None:
    sp, od, traj = data.setpoints, data.flown, data.trajectory
    legs = metrics.legs_at(sp["traj_time"], traj)
    _scalars(rec, rr, "plots/speed/reference", sp.t, metrics.norms(sp["vel"]))
    _scalars(rec, rr, "plots/speed/flown", od.t, metrics.norms(od["vel"]))
    _scalars(rec, rr, "plots/speed/limit", sp.t, metrics.speed_limits_at(legs, traj))
    bounds = {"acceleration": traj.max_acceleration or data.limits["max_acceleration"],
              "jerk": traj.max_jerk or data.limits["max_jerk"], "snap": traj.max_snap or data.limits["max_snap"]}
    for name, key in (("acceleration", "acc"), ("jerk", "jerk"), ("snap", "snap")):
        _scalars(rec, rr, f"plots/{name}/reference", sp.t, metrics.norms(sp[key]))
        if len(sp) and bounds[name] > 0:
            _scalars(rec, rr, f"plots/{name}/bound", sp.t, np.full(len(sp), bounds[name]))
    cp, cr, cz = data.camera_pose, data.camera_reference, data.camera_zoom
    flown = np.degrees(metrics.camera_angles(cp["quat"]))
    ref = np.degrees(metrics.camera_angles(cr["quat"]))
    for k, axis in enumerate(("yaw", "pitch", "roll")):
        if len(cp):
            _scalars(rec, rr, f"plots/camera/{axis}/flown", cp.t, flown[:, k])
        if len(cr):
            _scalars(rec, rr, f"plots/camera/{axis}/reference", cr.t, ref[:, k])
    if len(sp):
        _scalars(rec, rr, "plots/camera/yaw/executor_heading", sp.t, np.degrees(np.unwrap(sp["heading"])))
    if len(cz):
        _scalars(rec, rr, "plots/camera/zoom/flown", cz.t, cz["zoom"])
    if len(cr):
        _scalars(rec, rr, "plots/camera/zoom/reference", cr.t, cr["zoom"])
    t, e = metrics.tracking_errors(data)
    _scalars(rec, rr, "plots/errors/tracking_m", t, e)
    t, e = metrics.framing_errors(data)
    _scalars(rec, rr, "plots/errors/framing_deg", t, np.degrees(e))
    t, e = metrics.poi_framing_errors(data)
    _scalars(rec, rr, "plots/errors/poi_framing_deg", t, np.degrees(e))


def _log_text(rec, rr, data: FlightData) -> None:
    levels = {10: "DEBUG", 20: "INFO", 30: "WARN", 40: "ERROR", 50: "CRITICAL"}
    for e in data.log:
        rec.set_time(TIMELINE, duration=e["t"])
        rec.log("log", rr.TextLog(f"[{e['name']}] {e['msg']}", level=levels.get(e["level"], "INFO")))
    for iv in metrics.failsafe_intervals(data):
        rec.set_time(TIMELINE, duration=iv["start"])
        rec.log("log", rr.TextLog(f"[{iv['name']}] failsafe: {iv['message']} ({iv['when']}, until {iv['end']:.2f} s)",
                                  level="WARN"))


def blueprint():
    import rerun.blueprint as rrb
    plot = lambda origin, name: rrb.TimeSeriesView(origin=origin, name=name)  # noqa: E731
    return rrb.Blueprint(rrb.Horizontal(
        rrb.Vertical(rrb.Spatial3DView(origin="world", name="scene"),
                     # what the shot frames: the 3D scene projected through the pinhole at /camera/pose
                     rrb.Spatial2DView(origin="world/camera/frustum", name="through the lens",
                                       contents=["/world/**"]),
                     rrb.TextLogView(origin="log", name="log"), row_shares=[3, 2, 1]),
        rrb.Vertical(plot("plots/speed", "speed (m/s)"), plot("plots/acceleration", "‖acceleration‖ (m/s²)"),
                     plot("plots/jerk", "‖jerk‖ (m/s³)"), plot("plots/snap", "‖snap‖ (m/s⁴)")),
        rrb.Vertical(plot("plots/camera/yaw", "camera yaw (deg)"), plot("plots/camera/pitch", "camera pitch (deg)"),
                     plot("plots/camera/roll", "camera roll (deg)"), plot("plots/camera/zoom", "zoom"),
                     plot("plots/errors", "errors (m, deg)")),
        column_shares=[3, 2, 2]), collapse_panels=False)


def write_rrd(bag: str | os.PathLike, out_rrd: str | os.PathLike, hfov_deg: float | None = None) -> Path:
    """Write the rerun recording of a recorded flight; returns its path. Raises FlightBagError for a bag that
    cannot be shown (named cause). The file appears complete or not at all (written aside, then renamed)."""
    import rerun as rr

    data = load_flight(bag)
    out = Path(out_rrd)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=out.name + ".", suffix=".tmp", dir=out.parent)
    os.close(fd)
    try:
        rec = rr.RecordingStream("cinecopter", recording_id=f"{data.plan_id or 'flight'}-{Path(bag).stem}")
        rec.save(tmp, default_blueprint=blueprint())
        rec.send_recording_name(f"{data.plan_name} ({data.plan_id}) from {Path(bag).name}")
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        _log_plan(rec, rr, data)
        _log_motion(rec, rr, data, hfov_deg or lens.horizontal_fov_deg(data.drone))
        _log_series(rec, rr, data)
        _log_text(rec, rr, data)
        rec.flush()
        rec.disconnect()
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return out
