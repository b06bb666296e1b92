"""What a flight achieved, computed from its bag alone (so any recorded flight can be judged the same way).

Tracking error: ‖ζ − ζ_ref‖ between the true state /drone/ground_truth and the /mission/flat_setpoint of the same
stamp (a bag without ground truth, recorded before the simulator had a sensor model, falls back on /drone/odom).
It splits into the estimate's own error ‖ζ̂ − ζ‖ (/drone/odom against the ground truth) and the control error
‖ζ̂ − ζ_ref‖ (what the autopilot, flying on its estimate, sees). Ground angle α: angle between the true body z axis
and the vertical (thesis (2.15)). Thrust-direction error: from the autopilot's /diagnostics. Times are the bag's
log times (simulation time in simulated flights).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap_ros2_support_fast import DecoderFactory

from cinecopter_ros.ros.stamps import stamp_nanoseconds

TOPICS = ("/mission/flat_setpoint", "/drone/odom", "/drone/ground_truth", "/diagnostics", "/trajectory/active")


def read_messages(path: str | Path, wanted) -> list[tuple[str, object]]:
    """(topic, decoded message) of the topics ``wanted(topic)`` accepts, in log-time order: one pass over the bag
    that :func:`read_flight` and :func:`flown_camera_summary` can share. The other topics are never decoded:
    /tf, /clock, /rosout and the rest are most of a flight's bag. A name test rather than a topic list, since the
    subjects' topics are known only by their shape. The decoder is mcap-ros2-support-fast's, which compiles a decoder
    per schema: the summary of a real-time flight of benchmark2 in 0.96 s against 1.65 s with mcap-ros2's, the same
    figures (the tests read the bags with mcap-ros2, an independent reader)."""
    factory, out = DecoderFactory(), []
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            if wanted(channel.topic):
                decoder = factory.decoder_for(channel.message_encoding, schema)
                if decoder is None:
                    raise ValueError(f"{channel.topic}: no decoder for {channel.message_encoding!r} messages")
                out.append((channel.topic, decoder(message.data)))
    return out


def read_flight(path: str | Path, messages: list | None = None) -> dict:
    """Arrays of the topics a summary needs: setpoints, odometry (estimate and ground truth: stamp ns, position,
    orientation x, y, z, w), autopilot diagnostics, trajectory duration. ``messages``: the bag's, already read
    (:func:`read_messages`), else read here."""
    setpoints, odom, truth, tde, durations, late = {}, [], [], [], [], []
    if messages is None:
        messages = read_messages(path, TOPICS.__contains__)
    for topic, msg in messages:
        if topic == "/mission/flat_setpoint":
            setpoints[stamp_nanoseconds(msg.header.stamp)] = (msg.position.x, msg.position.y, msg.position.z, msg.trajectory_time)
        elif topic in ("/drone/odom", "/drone/ground_truth"):
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            (odom if topic == "/drone/odom" else truth).append(
                (stamp_nanoseconds(msg.header.stamp), p.x, p.y, p.z, q.x, q.y, q.z, q.w))
        elif topic == "/diagnostics":
            for status in msg.status:
                for kv in status.values:
                    if kv.key == "thrust_direction_error":
                        tde.append(float(kv.value))
                    elif kv.key == "late_periods":
                        late.append((stamp_nanoseconds(msg.header.stamp), int(kv.value)))
        elif topic == "/trajectory/active":
            durations.append(msg.duration)
    return {"setpoints": setpoints, "odom": np.array(odom, dtype=float).reshape(-1, 8),
            "ground_truth": np.array(truth, dtype=float).reshape(-1, 8),
            "thrust_direction_error": np.array(tde), "trajectory_duration": durations[-1] if durations else 0.0,
            "late_periods": np.array(late, dtype=np.int64).reshape(-1, 2)}


def ground_angles(quaternions_xyzw: np.ndarray) -> np.ndarray:
    """α from unit quaternions (x, y, z, w): cos α = z-component of the body z axis = 1 − 2(x² + y²)."""
    x, y = quaternions_xyzw[:, 0], quaternions_xyzw[:, 1]
    return np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0))


def position_tracking_errors(setpoint_stamps_ns, setpoint_positions, odom_stamps_ns,
                             odom_positions) -> tuple[np.ndarray, np.ndarray]:
    """‖ζ − ζ_ref‖ for every odometry sample inside the setpoints' time span whose stamp equals a setpoint's.

    Returns (stamps ns, errors m). Exact stamps: the simulator and the executor share the 10 ms lockstep grid, so an
    interpolated reference would only blur what the controller was actually given.
    """
    sp_t = np.asarray(setpoint_stamps_ns, dtype=np.int64)
    sp_p = np.asarray(setpoint_positions, dtype=float).reshape(-1, 3)
    od_t = np.asarray(odom_stamps_ns, dtype=np.int64)
    od_p = np.asarray(odom_positions, dtype=float).reshape(-1, 3)
    if sp_t.size == 0 or od_t.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    order = np.argsort(sp_t, kind="stable")
    sp_t, sp_p = sp_t[order], sp_p[order]
    inside = (od_t >= sp_t[0]) & (od_t <= sp_t[-1])
    od_t, od_p = od_t[inside], od_p[inside]
    idx = np.clip(np.searchsorted(sp_t, od_t, side="right") - 1, 0, sp_t.size - 1)  # last setpoint of that stamp
    same = sp_t[idx] == od_t
    return od_t[same], np.linalg.norm(od_p[same] - sp_p[idx[same]], axis=1)


def estimate_errors(odom: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """‖ζ̂ − ζ‖ at the stamps /drone/odom and /drone/ground_truth share (rows: stamp ns, x, y, z, ...)."""
    if odom.size == 0 or truth.size == 0:
        return np.zeros(0)
    stamps, i, j = np.intersect1d(odom[:, 0].astype(np.int64), truth[:, 0].astype(np.int64), return_indices=True)
    return np.linalg.norm(odom[i, 1:4] - truth[j, 1:4], axis=1)


def _stats(errors: np.ndarray, name: str) -> dict:
    return {f"max_{name}_m": float(errors.max()) if errors.size else float("nan"),
            f"mean_{name}_m": float(errors.mean()) if errors.size else float("nan")}


def flight_summary(path: str | Path) -> dict:
    # one pass over the bag for both halves: decoding is most of a summary's time
    messages = read_messages(path, lambda topic: topic in TOPICS or _camera_summary_topic(topic))
    data = read_flight(path, messages)
    sp, odom, truth = data["setpoints"], data["odom"], data["ground_truth"]
    flown = truth if truth.size else odom  # what the drone really did (older bags: the odometry was the truth)
    if not sp or flown.size == 0:
        raise ValueError(f"{path}: no /mission/flat_setpoint or /drone/ground_truth (/drone/odom) messages: "
                         "nothing was flown")
    stamps = sorted(sp)
    t0, t1 = stamps[0], stamps[-1]
    max_ttime = max(v[3] for v in sp.values())
    inside = flown[(flown[:, 0] >= t0) & (flown[:, 0] <= t1)]
    positions = [sp[s][:3] for s in stamps]
    _, errors = position_tracking_errors(stamps, positions, flown[:, 0].astype(np.int64), flown[:, 1:4])
    _, control = position_tracking_errors(stamps, positions, odom[:, 0].astype(np.int64), odom[:, 1:4]) \
        if odom.size else (None, np.zeros(0))
    in_mission = lambda a: a[(a[:, 0] >= t0) & (a[:, 0] <= t1)] if a.size else a  # noqa: E731
    estimate = estimate_errors(in_mission(odom), in_mission(truth))
    alpha = ground_angles(inside[:, 4:8]) if inside.size else np.zeros(1)
    tde = data["thrust_direction_error"]
    flight_end = next(t for t in stamps if sp[t][3] >= max_ttime)
    late = data["late_periods"]
    late = late[late[:, 0] <= flight_end]  # not the teardown: streams stopped one by one after the flight
    return _with_flown_camera(path, messages, {
        "trajectory_duration_s": float(data["trajectory_duration"]),
        "mission_sim_time_s": (t1 - t0) * 1e-9,
        # first reference to the first one at the end of the trajectory: the flight itself, without the hold
        # references streamed after it until the recording stopped
        "flight_sim_time_s": (flight_end - t0) * 1e-9,
        "setpoints": len(stamps),
        "max_trajectory_time_s": float(max_ttime),
        "tracked": "ground_truth" if truth.size else "odom",
        "matched_samples": len(errors),
        # tracking error: the true position against the reference
        **_stats(errors, "position_error"),
        # its two parts: the estimate against the truth, the estimate against the reference
        **_stats(estimate, "estimate_error"),
        **_stats(control, "control_error"),
        "max_ground_angle_deg": float(np.degrees(alpha.max())),
        "max_thrust_direction_error_rad": float(tde.max()) if tde.size else float("nan"),
        # paced simulation (real time): steps the simulator took before a reference of the previous period came, until the flight's end
        "late_periods": int(late[:, 1].max()) if late.size else 0,
    })


def _with_flown_camera(path, messages: list, summary: dict) -> dict:
    """The summary plus the flown camera's figures (:func:`flown_camera_summary`)."""
    summary.update(flown_camera_summary(path, messages=messages))
    return summary


# ---------------------------------------------------------------------------------------- the flown camera
def camera_motion(t, quats_xyzw) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Angular velocity norms and angular acceleration norms of a sampled camera orientation (the rotation a viewer
    sees, contract §1): (t_rate, rate rad/s, t_acc, acceleration rad/s^2). Each rate is the geodesic step between
    consecutive samples over their interval (stamped at its middle); the acceleration is the change of the
    world-frame angular velocity vector between consecutive intervals."""
    from scipy.spatial.transform import Rotation

    t = np.asarray(t, dtype=float)
    q = np.asarray(quats_xyzw, dtype=float).reshape(-1, 4)
    keep = np.concatenate([[True], np.diff(t) > 0]) if t.size else np.zeros(0, bool)
    t, q = t[keep], q[keep]
    if t.size < 2:
        return np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0)
    R = Rotation.from_quat(q)
    dt = np.diff(t)
    step = (R[:-1].inv() * R[1:]).as_rotvec()  # body frame of the earlier sample
    w = R[:-1].apply(step) / dt[:, None]  # world frame
    tm = 0.5 * (t[:-1] + t[1:])
    rate = np.linalg.norm(w, axis=1)
    if tm.size < 2:
        return tm, rate, np.zeros(0), np.zeros(0)
    acc = np.linalg.norm(np.diff(w, axis=0), axis=1) / np.diff(tm)
    return tm, rate, 0.5 * (tm[:-1] + tm[1:]), acc


def framing_to_points(cam_pos, cam_quat_xyzw, points) -> np.ndarray:
    """Angle (rad) between the optical axis (camera x, FLU) and the direction from the camera to each point; NaN
    where the point is unknown (NaN)."""
    from scipy.spatial.transform import Rotation

    pos = np.asarray(cam_pos, float).reshape(-1, 3)
    if pos.shape[0] == 0:
        return np.zeros(0)
    axes = Rotation.from_quat(np.asarray(cam_quat_xyzw, float).reshape(-1, 4)).apply([1.0, 0.0, 0.0])
    d = np.asarray(points, float).reshape(-1, 3) - pos
    return np.arctan2(np.linalg.norm(np.cross(axes, d), axis=1), np.einsum("ij,ij->i", axes, d))


def poi_leg_targets(plan) -> dict:
    """leg index -> what its camera centres: a point (3,) or a subject name (str), for legs whose yaw and pitch both
    look at the same POI or subject with zero offsets (thesis (5.3)-(5.4)); other legs do not centre a point."""
    from cinecopter_ros.flightplan.model import Poi

    out = {}
    for i, w in enumerate(plan.waypoints[1:], start=1):
        cam = w.segment.camera if w.segment is not None else None
        y, p = (cam.yaw, cam.pitch) if cam is not None else (None, None)
        if not (isinstance(y, Poi) and isinstance(p, Poi)) or y.effective_offset or p.effective_offset:
            continue
        if y.target and y.target == p.target:
            out[i] = y.target
        elif not y.target and not p.target and tuple(y.point) == tuple(p.point):
            out[i] = np.asarray(y.point, float)
    return out


def _subject_positions(t, track) -> np.ndarray:
    """The subject's position at times t, linear between its recorded poses (NaN outside them)."""
    ts, ps = track
    out = np.full((len(t), 3), np.nan)
    if len(ts) < 1:
        return out
    inside = (t >= ts[0]) & (t <= ts[-1])
    for k in range(3):
        out[inside, k] = np.interp(t[inside], ts, ps[:, k])
    return out


def camera_framing_errors(cam_t, cam_pos, cam_quat, legs, leg_targets: dict, subjects: dict) -> np.ndarray:
    """Framing error (rad) at each camera sample on a POI leg (``legs``: leg flown at each sample, 0 outside the
    trajectory; ``leg_targets`` from :func:`poi_leg_targets`; ``subjects``: name -> (t, positions) of its TRUE
    positions); NaN elsewhere."""
    cam_t = np.asarray(cam_t, float)
    targets = np.full((cam_t.size, 3), np.nan)
    for leg, what in leg_targets.items():
        on = np.asarray(legs) == leg
        if not on.any():
            continue
        if isinstance(what, str):
            if what in subjects:
                targets[on] = _subject_positions(cam_t[on], subjects[what])
        else:
            targets[on] = what
    out = np.full(cam_t.size, np.nan)
    ok = np.all(np.isfinite(targets), axis=1)
    if ok.any():
        out[ok] = framing_to_points(np.asarray(cam_pos)[ok], np.asarray(cam_quat)[ok], targets[ok])
    return out


def legs_from_pieces(traj_time, starts, ends, segments) -> np.ndarray:
    """1-based leg at each trajectory time from the pieces' spans (0 outside the trajectory)."""
    tt = np.asarray(traj_time, dtype=float)
    starts, ends, segments = (np.asarray(a) for a in (starts, ends, segments))
    if starts.size == 0:
        return np.zeros(tt.shape, dtype=int)
    idx = np.clip(np.searchsorted(starts, tt, side="right") - 1, 0, len(starts) - 1)
    inside = (tt >= starts[0] - 1e-9) & (tt <= ends[-1] + 1e-9)
    return np.where(inside, segments[idx], 0)


def _camera_summary_topic(topic: str) -> bool:
    return topic in ("/camera/pose", "/mission/flat_setpoint", "/flight_plan/active", "/trajectory/active") or (
        topic.startswith("/targets/") and topic.endswith("/pose"))


def flown_camera_summary(path: str | Path, lock_on_s: float = 0.0, messages: list | None = None) -> dict:
    """The camera that films, from /camera/pose (first message to last): max angular rate (norm), max angular
    acceleration, and the framing error on POI legs (against the subject's poses on /targets/NAME/pose for a
    moving subject). ``lock_on_s``: seconds of each subject leg's start left out of the framing figures.
    ``messages``: the bag's, already read (:func:`read_messages`), else read here."""
    from cinecopter_ros.ros.flightplan_msgs import plan_from_msg

    cam, sp, subjects = [], {}, {}
    plan_msg = traj = None
    if messages is None:
        messages = read_messages(path, _camera_summary_topic)
    for topic, msg in messages:
        if topic == "/camera/pose":
            p, q = msg.pose.position, msg.pose.orientation
            cam.append((stamp_nanoseconds(msg.header.stamp), p.x, p.y, p.z, q.x, q.y, q.z, q.w))
        elif topic == "/mission/flat_setpoint":
            sp[stamp_nanoseconds(msg.header.stamp)] = msg.trajectory_time
        elif topic == "/flight_plan/active":
            plan_msg = msg
        elif topic == "/trajectory/active":
            traj = msg
        elif topic.startswith("/targets/") and topic.endswith("/pose"):
            p = msg.pose.position
            subjects.setdefault(topic[len("/targets/"):-len("/pose")], []).append(
                (stamp_nanoseconds(msg.header.stamp), p.x, p.y, p.z))
    c = np.array(cam, dtype=float).reshape(-1, 8)
    c = c[np.argsort(c[:, 0], kind="stable")]
    t = c[:, 0] * 1e-9
    _, rate, _, acc = camera_motion(t, c[:, 4:8])
    out = {"camera_pose_samples": int(len(c)),
           "max_camera_rate_deg_s": float(np.degrees(rate.max())) if rate.size else float("nan"),
           "max_camera_acceleration_deg_s2": float(np.degrees(acc.max())) if acc.size else float("nan")}
    framing = np.zeros(0)
    if plan_msg is not None and traj is not None and sp and len(c):
        try:
            result = plan_from_msg(plan_msg)
        except ValueError:  # a plan message that cannot describe a plan: no framing figures
            result = None
        if result is not None:
            st = np.array(sorted(sp), dtype=np.int64)
            tt = np.array([sp[s] for s in st])
            # trajectory time of each camera sample: that of the setpoint of the same instant (or just before)
            i = np.searchsorted(st, c[:, 0].astype(np.int64), side="right") - 1
            # framing counts from the trajectory's start: not during the pre-roll, while the camera turns there
            moving = np.flatnonzero(tt > 0)
            start = st[max(moving[0] - 1, 0)] if moving.size else st[-1]
            out["preroll_s"] = float((start - st[0]) * 1e-9)
            valid = (i >= 0) & (c[:, 0] <= st[-1]) & (c[:, 0] >= start)
            ttime = np.where(valid, tt[np.clip(i, 0, None)], -1.0)
            starts = np.array([p.t_start for p in traj.pieces], dtype=float)
            ends = starts + np.array([p.duration for p in traj.pieces], dtype=float)
            legs = legs_from_pieces(ttime, starts, ends, [int(p.segment) for p in traj.pieces])
            legs = np.where(valid, legs, 0)
            targets = poi_leg_targets(result.plan)
            tracks = {n: (np.array([r[0] for r in v]) * 1e-9, np.array([r[1:] for r in v], float))
                      for n, v in subjects.items()}
            e = camera_framing_errors(t, c[:, 1:4], c[:, 4:8], legs, targets, tracks)
            if lock_on_s > 0:
                for leg, what in targets.items():
                    on = np.flatnonzero(legs == leg)
                    if isinstance(what, str) and on.size:
                        e[on[t[on] < t[on[0]] + lock_on_s]] = np.nan
            framing = e[np.isfinite(e)]
    out["poi_framing_samples"] = int(framing.size)
    out["poi_framing_rms_deg"] = float(np.degrees(np.sqrt(np.mean(framing ** 2)))) if framing.size else float("nan")
    out["poi_framing_max_deg"] = float(np.degrees(framing.max())) if framing.size else float("nan")
    return out
