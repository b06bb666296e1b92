"""Figures of a recorded flight, free of rclpy and of any plotting: what the view draws and the report tabulates.

* leg flown at each reference sample, from the trajectory time and the pieces' spans (TrajectoryPiece.segment);
* speed reference ν_i of that leg (thesis (3.5)) against ‖ζ̇_ref‖ and ‖ζ̇‖; ‖ζ^(k)_ref‖ against a_max, j_max, s_max;
* camera yaw–pitch–roll (intrinsic Z–Y′–X″, FLU: pitch positive looks down) from the camera orientation;
* framing error: angle between the optical axis flown (/camera/pose) and its reference (/camera/reference), and on
  POI legs the angle between the optical axis and the direction of the point of interest (thesis (5.3)-(5.4));
* the flown camera's angular rate and acceleration (norms, /camera/pose: the rotation a viewer sees);
* constraint margins measured on the flown reference (positive = satisfied, SI units, like the planner's verifier);
* what the mission log flagged: /rosout warnings and errors, autopilot failsafe intervals, planning failures.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from cinecopter_ros.mission.summary import camera_motion, position_tracking_errors

START_GRACE_S = 0.2
WARN = 30  # rcl_interfaces/Log level: WARN 30, ERROR 40, FATAL 50


def norms(v: np.ndarray) -> np.ndarray:
    return np.linalg.norm(np.asarray(v, dtype=float).reshape(-1, 3), axis=1)


def piece_spans(traj_msg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t_start, t_end, segment) of each piece of a Trajectory message, in trajectory time."""
    starts = np.array([p.t_start for p in traj_msg.pieces], dtype=float)
    ends = starts + np.array([p.duration for p in traj_msg.pieces], dtype=float)
    return starts, ends, np.array([int(p.segment) for p in traj_msg.pieces], dtype=int)


def legs_at(traj_time: np.ndarray, traj_msg) -> np.ndarray:
    """1-based leg flown at each trajectory time (0 outside [0, duration]: before or after the trajectory)."""
    starts, ends, segments = piece_spans(traj_msg)
    tt = np.asarray(traj_time, dtype=float)
    idx = np.clip(np.searchsorted(starts, tt, side="right") - 1, 0, len(starts) - 1)
    inside = (tt >= starts[0] - 1e-9) & (tt <= ends[-1] + 1e-9)
    return np.where(inside, segments[idx], 0)


def speed_limits_at(legs: np.ndarray, traj_msg) -> np.ndarray:
    """ν_i of the leg flown (Trajectory.max_speed_per_segment; NaN outside the trajectory and on hold legs)."""
    nu = np.asarray(traj_msg.max_speed_per_segment, dtype=float)
    out = np.full(legs.shape, np.nan)
    ok = (legs >= 1) & (legs <= nu.size)
    out[ok] = nu[legs[ok] - 1]
    out[out <= 0] = np.nan  # 0 marks a hold leg: no speed reference there
    return out


def camera_angles(quat_xyzw: np.ndarray) -> np.ndarray:
    """(n, 3) yaw, pitch, roll (rad), intrinsic Z–Y′–X″ as the contract; yaw unwrapped so plots do not jump."""
    q = np.asarray(quat_xyzw, dtype=float).reshape(-1, 4)
    if q.shape[0] == 0:
        return np.zeros((0, 3))
    ypr = Rotation.from_quat(q).as_euler("ZYX")
    ypr[:, 0] = np.unwrap(ypr[:, 0])
    return ypr


def optical_axes(quat_xyzw: np.ndarray) -> np.ndarray:
    """Camera x axis (the optical axis, FLU camera body frame) in map."""
    q = np.asarray(quat_xyzw, dtype=float).reshape(-1, 4)
    if q.shape[0] == 0:
        return np.zeros((0, 3))
    return Rotation.from_quat(q).apply([1.0, 0.0, 0.0])


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad) between rows of a and b; atan2 form, accurate for small angles unlike arccos."""
    a, b = np.asarray(a, dtype=float).reshape(-1, 3), np.asarray(b, dtype=float).reshape(-1, 3)
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))


def match_times(t_a: np.ndarray, t_b: np.ndarray, tolerance: float = 0.0051) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) with |t_a[i] − t_b[j]| ≤ tolerance, j the nearest sample of b (both sorted)."""
    t_a, t_b = np.asarray(t_a, dtype=float), np.asarray(t_b, dtype=float)
    if t_a.size == 0 or t_b.size == 0:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    j = np.clip(np.searchsorted(t_b, t_a), 1, t_b.size - 1) if t_b.size > 1 else np.zeros(t_a.size, dtype=int)
    if t_b.size > 1:
        j = np.where(np.abs(t_b[j - 1] - t_a) <= np.abs(t_b[j] - t_a), j - 1, j)
    ok = np.abs(t_b[j] - t_a) <= tolerance
    return np.nonzero(ok)[0], j[ok]


def sample_and_hold(t_query: np.ndarray, t: np.ndarray, values: np.ndarray, max_age: float = 0.2) -> np.ndarray:
    """Value of the latest sample at or before each query time (NaN if none within max_age)."""
    values = np.asarray(values, dtype=float)
    out = np.full((len(t_query),) + values.shape[1:], np.nan)
    if len(t) == 0:
        return out
    i = np.searchsorted(t, t_query, side="right") - 1
    ok = (i >= 0) & (t_query - t[np.clip(i, 0, None)] <= max_age)
    out[ok] = values[i[ok]]
    return out


def _to_ns(t: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(t) * 1e9).astype(np.int64)


def tracking_errors(data, series=None) -> tuple[np.ndarray, np.ndarray]:
    """(t, ‖ζ − ζ_ref‖) of the true path (data.flown; or `series`, e.g. the estimate data.odom for the control
    error) with summary.py's matching (equal stamps inside the setpoints' span)."""
    sp, od = data.setpoints, data.flown if series is None else series
    stamps, errors = position_tracking_errors(_to_ns(sp.t), sp["pos"], _to_ns(od.t), od["pos"])
    return stamps * 1e-9, errors


def estimate_errors(data) -> tuple[np.ndarray, np.ndarray]:
    """(t, ‖ζ̂ − ζ‖): the autopilot's estimate (/drone/odom) against the ground truth at their common stamps inside
    the mission (empty for a bag without ground truth)."""
    od, gt = data.odom, data.ground_truth
    if not len(od) or not len(gt):
        return np.zeros(0), np.zeros(0)
    t0, t1 = mission_window(data)
    stamps, i, j = np.intersect1d(_to_ns(od.t), _to_ns(gt.t), return_indices=True)
    inside = (od.t[i] >= t0) & (od.t[i] <= t1)
    return od.t[i][inside], np.linalg.norm(od["pos"][i][inside] - gt["pos"][j][inside], axis=1)


def framing_errors(data) -> tuple[np.ndarray, np.ndarray]:
    """(t, angle between the flown optical axis and the reference one) at the camera poses that have a reference."""
    cp, cr = data.camera_pose, data.camera_reference
    i, j = match_times(cp.t, cr.t)
    return cp.t[i], angle_between(optical_axes(cp["quat"][i]), optical_axes(cr["quat"][j]))


def flown_camera_motion(data) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t, angular rate norm rad/s, t, angular acceleration norm rad/s^2) of the camera that films (/camera/pose),
    from its first message to its last (summary.camera_motion)."""
    cp = data.camera_pose
    return camera_motion(cp.t, cp["quat"]) if len(cp) else (np.zeros(0),) * 4


def legs_of_times(data, t: np.ndarray) -> np.ndarray:
    """Leg flown at bag times t: that of the latest reference sample (0 outside the mission)."""
    sp = data.setpoints
    if len(sp) == 0:
        return np.zeros(len(t), dtype=int)
    traj_time = sample_and_hold(t, sp.t, sp["traj_time"], max_age=0.1)
    legs = legs_at(np.nan_to_num(traj_time, nan=-1.0), data.trajectory)
    inside = (np.asarray(t) >= sp.t[0]) & (np.asarray(t) <= sp.t[-1])
    return np.where(inside & np.isfinite(traj_time), legs, 0)


def poi_framing_errors(data) -> tuple[np.ndarray, np.ndarray]:
    """(t, angle between the optical axis and the direction of the POI) on legs whose yaw and pitch both look at
    the same POI with zero offsets (thesis (5.3)-(5.4)); elsewhere the shot is not about centring a point."""
    cp = data.camera_pose
    if len(cp) == 0:
        return np.zeros(0), np.zeros(0)
    legs = legs_of_times(data, cp.t)
    targets = np.full((len(cp), 3), np.nan)
    for leg in data.legs:
        yaw, pitch = leg.camera["yaw"], leg.camera["pitch"]
        if (yaw["kind"] == pitch["kind"] == "poi" and np.allclose(yaw["point"], pitch["point"])
                and yaw["offset"] == 0 and pitch["offset"] == 0
                and not yaw.get("target") and not pitch.get("target")):  # a subject's point is only a fallback
            targets[legs == leg.index] = yaw["point"]
    ok = np.all(np.isfinite(targets), axis=1)
    if not ok.any():
        return np.zeros(0), np.zeros(0)
    return cp.t[ok], angle_between(optical_axes(cp["quat"][ok]), targets[ok] - cp["pos"][ok])


def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance of points to the segment [a, b] (the corridor's axis, clamped at its ends)."""
    d = b - a
    length2 = float(d @ d)
    s = np.zeros(len(points)) if length2 == 0 else np.clip((points - a) @ d / length2, 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * d), axis=1)


def corridor_margins(data, positions: np.ndarray, legs: np.ndarray) -> np.ndarray:
    """r_corr,i − distance to leg i's axis for each sample on a (non-hold) leg i; NaN elsewhere."""
    out = np.full(len(positions), np.nan)
    for leg in data.legs:
        on = legs == leg.index
        if leg.is_hold or leg.corridor_radius <= 0 or not on.any():
            continue
        out[on] = leg.corridor_radius - segment_distance(positions[on], leg.start, leg.end)
    return out


def sphere_margins(data, positions: np.ndarray) -> dict:
    """waypoint index -> r_w − min distance of the path to the sphere's centre (the path must enter the ball)."""
    out = {}
    for k, w in enumerate(data.waypoints):
        if w.prepared_type == "sphere" and len(positions):
            out[k] = float(w.prepared_radius - np.min(np.linalg.norm(positions - w.position, axis=1)))
    return out


def measured_margins(data) -> dict:
    """Worst margins measured on the flown reference (/mission/flat_setpoint) and, for the corridors and spheres,
    on the flown path (the ground truth, data.flown); name -> value (positive = satisfied)."""
    sp, od, lim = data.setpoints, data.flown, data.limits
    traj = data.trajectory
    bounds = {"acceleration": traj.max_acceleration or lim["max_acceleration"],
              "jerk": traj.max_jerk or lim["max_jerk"], "snap": traj.max_snap or lim["max_snap"]}
    legs = legs_at(sp["traj_time"], traj)
    out = {}
    nu = speed_limits_at(legs, traj)
    speed = norms(sp["vel"])
    if np.isfinite(nu).any():
        out["speed (reference)"] = float(np.nanmin(nu - speed))
    for name, key in (("acceleration", "acc"), ("jerk", "jerk"), ("snap", "snap")):
        if bounds[name] > 0:
            out[f"{name} (reference)"] = float(bounds[name] - norms(sp[key]).max())
    for label, pos, lg in (("reference", sp["pos"], legs), ("flown", od["pos"], legs_of_times(data, od.t))):
        c = corridor_margins(data, pos, lg)
        if np.isfinite(c).any():
            out[f"corridor ({label})"] = float(np.nanmin(c))
        for k, m in sphere_margins(data, pos[lg > 0] if (lg > 0).any() else pos).items():
            out[f"sphere w{k} ({label})"] = m
    return out


def planner_margins(traj_msg) -> dict:
    """The planner verifier's worst margin per constraint, as the Trajectory message carries them."""
    return {str(n): float(v) for n, v in zip(traj_msg.margin_names, traj_msg.margin_values)}


def error_stats(values: np.ndarray) -> dict:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"samples": 0, "max": float("nan"), "mean": float("nan"), "rms": float("nan"), "p95": float("nan")}
    return {"samples": int(v.size), "max": float(v.max()), "mean": float(v.mean()),
            "rms": float(np.sqrt(np.mean(v * v))), "p95": float(np.percentile(v, 95))}


def mission_window(data) -> tuple[float, float]:
    sp = data.setpoints
    return (float(sp.t[0]), float(sp.t[-1])) if len(sp) else (float("nan"), float("nan"))


def failsafe_intervals(data) -> list:
    """Intervals (start, end, message) in which the autopilot reported failsafe=true, with where they lie."""
    out, current = [], None
    t0, t1 = mission_window(data)
    for d in data.diagnostics:
        on = str(d["values"].get("failsafe", "false")).lower() == "true"
        if on and current is None:
            current = {"start": d["t"], "end": d["t"], "message": d["message"], "name": d["name"]}
        elif on:
            current["end"] = d["t"]
        elif current is not None:
            out.append(current)
            current = None
    if current is not None:
        out.append(current)
    for iv in out:
        # a hover failsafe that ends when the first reference arrives (within a lockstep pipeline) is the wait
        # for the mission, not a problem during it
        iv["when"] = ("before the mission" if iv["end"] < t0 + START_GRACE_S else "after the mission"
                      if iv["start"] > t1 else "during the mission")
    return out


def log_flags(data) -> list:
    """What the mission log flagged, as (t, source, text), in time order: /rosout WARN and above, failsafe
    intervals, planning failures, a fallback trajectory, dense excess between checkpoints."""
    flags = []
    names = {30: "WARN", 40: "ERROR", 50: "FATAL"}
    for e in data.log:
        if e["level"] >= WARN:
            flags.append((e["t"], f"/rosout {names.get(e['level'], e['level'])} [{e['name']}]", e["msg"]))
    for iv in failsafe_intervals(data):
        flags.append((iv["start"], f"/diagnostics failsafe [{iv['name']}]",
                      f"{iv['message']} from {iv['start']:.2f} s to {iv['end']:.2f} s ({iv['when']})"))
    for s in data.planning_status:
        if s["state"] == "failed":
            flags.append((s["t"], "/trajectory/status failed", f"{s['plan_id']}: {s['message']}"))
    traj = data.trajectory
    if traj.fallback:
        flags.append((data.trajectory_log_t, "/trajectory/active", "fallback trajectory flown (the solver failed)"))
    for name in ("speed", "acceleration", "jerk"):
        v = float(getattr(traj, f"dense_excess_{name}", 0.0))
        if v > 0:
            flags.append((data.trajectory_log_t, "/trajectory/active",
                          f"dense check: {name} exceeds its bound by {100 * v:.2f} % between checkpoints"))
    return sorted(flags, key=lambda f: f[0])
