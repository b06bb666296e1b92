"""The chaos flights' properties, measured from a recorded bag (see chaos_flights.py for the list).

A chaos bag may hold several plans and trajectories (the second client submits and activates others), so each
drone sample is judged against the plan and trajectory named by the reference flown at that instant (its
``plan_id`` and trajectory time). Times are the simulator's (header stamps, or log times under use_sim_time).
"""
from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from cinecopter_ros.mission.executor import APPROACH_DISTANCE
from cinecopter_ros.mission.summary import camera_motion
from cinecopter_ros.ros.stamps import stamp_nanoseconds
from cinecopter_ros.viz.flight_data import _read_plan
from cinecopter_ros.viz.metrics import angle_between, corridor_margins, legs_at, optical_axes

CORRIDOR_TOLERANCE_M = 0.5
MIN_ALTITUDE_M = 0.5
HOVER_WITHIN_S = 0.5
DIAGNOSTICS_PERIOD_S = 0.1  # the simulator's /diagnostics period (config/simulator.yaml): the hover measure's step
#                             in bags whose diagnostics do not carry the failsafe's own times
SIM_STEP_S = 0.011  # the autopilot's period (100 Hz) and rounding: the failsafe engages on the first step past 0.5 s

TOPICS = ("/drone/ground_truth", "/drone/odom", "/mission/flat_setpoint", "/flight_plan/active", "/trajectory/active",
          "/diagnostics", "/camera/reference", "/camera/pose", "/attitude/reference", "/trajectory/status")
GAP_S = 0.05  # a hole in the 100 Hz reference stream longer than this is a loss of references
CAMERA_RATE_LIMIT_DEG_S = 20.0  # the camera's rate bound (the profiles' camera_rate_deg_s), a resumption included
REJOIN_WINDOW_S = 3.0  # s after a restarted camera controller's first reference that its camera is judged


def read_bag(path: Path) -> dict:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = {t: [] for t in TOPICS}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, channel, message, msg in reader.iter_decoded_messages(topics=list(TOPICS), log_time_order=True):
            out[channel.topic].append((message.log_time * 1e-9, msg))
    return out


def _stamp(msg) -> float:
    return stamp_nanoseconds(msg.header.stamp) * 1e-9


def check_flight(path: Path, kill, restart_log: str = "") -> tuple[dict, list]:
    """(figures, violations) of one chaos flight; ``restart_log``: the restarted node's log since its restart."""
    bag = read_bag(path)
    figures: dict = {}
    violations: list = []
    truth = bag["/drone/ground_truth"] or bag["/drone/odom"]
    sp = bag["/mission/flat_setpoint"]
    if not truth or not sp:
        return figures, ["the bag has no drone state or no reference"]
    t_truth = np.array([_stamp(m) for _, m in truth])
    p_truth = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z] for _, m in truth])
    t_sp = np.array([_stamp(m) for _, m in sp])
    plans = {m.plan_id: m for _, m in bag["/flight_plan/active"]}
    trajs = {m.plan_id: m for _, m in bag["/trajectory/active"]}

    autopilot = [_autopilot_state(t, m) for t, m in bag["/diagnostics"]]
    fs = [(t, on) for t, on, _ in autopilot]
    # corridor of the leg flown: the plan and trajectory time of the latest reference at each drone sample; while
    # the autopilot hovers on its failsafe it follows no reference: the leg is the one it was on when it began
    mission = (t_truth >= t_sp[0]) & (t_truth <= t_sp[-1] + 5.0)
    idx = np.clip(np.searchsorted(t_sp, t_truth, side="right") - 1, 0, len(sp) - 1)
    t_fs = np.array([t for t, _ in fs]) if fs else np.zeros(0)
    on_fs = np.array([on for _, on in fs], dtype=bool) if fs else np.zeros(0, dtype=bool)
    if t_fs.size:
        k = np.clip(np.searchsorted(t_fs, t_truth, side="right") - 1, 0, t_fs.size - 1)
        hovering = on_fs[k] & (t_truth >= t_fs[0])
        began = None
        for j in range(len(t_truth)):
            if hovering[j]:
                began = idx[j] if began is None else began
                idx[j] = began
            else:
                began = None
    excess = np.full(len(t_truth), np.nan)
    for plan_id in {m.plan_id for _, m in sp}:
        if plan_id not in plans or plan_id not in trajs:
            continue
        waypoints, legs, _ = _read_plan(plans[plan_id])
        on = mission & np.array([sp[i][1].plan_id == plan_id for i in idx])
        if not on.any():
            continue
        traj_time = np.array([sp[i][1].trajectory_time for i in idx[on]])
        leg = legs_at(traj_time, trajs[plan_id])
        pos = p_truth[on]
        margin = corridor_margins(SimpleNamespace(legs=legs), pos, leg)
        for lg in legs:  # a hold leg: the drone stays on its point
            here = leg == lg.index
            if lg.is_hold and here.any():
                margin[here] = -np.linalg.norm(pos[here] - lg.start, axis=1)
        # an approach leg (a goal accepted away from waypoint 0, e.g. the second client's after the mission: the
        # reference moves at trajectory time 0) is in no corridor: there the drone is judged on its reference
        ref = np.array([[sp[i][1].position.x, sp[i][1].position.y, sp[i][1].position.z] for i in idx[on]])
        approach = (traj_time <= 0.0) & (np.linalg.norm(ref - np.asarray(waypoints[0].position, float), axis=1)
                                         > APPROACH_DISTANCE + 1e-6)
        margin[approach] = -np.linalg.norm(pos[approach] - ref[approach], axis=1)
        excess[on] = -margin
    judged = np.isfinite(excess)
    figures["corridor_samples"] = int(judged.sum())
    figures["corridor_excess_m"] = float(max(0.0, np.nanmax(excess))) if judged.any() else math.nan
    if judged.any() and figures["corridor_excess_m"] > CORRIDOR_TOLERANCE_M:
        k = int(np.nanargmax(excess))
        violations.append(f"left the corridor by {figures['corridor_excess_m']:.3f} m at t={t_truth[k]:.2f} s")
    figures["min_altitude_m"] = float(p_truth[mission, 2].min()) if mission.any() else math.nan
    if figures["min_altitude_m"] < MIN_ALTITUDE_M:
        violations.append(f"descended to {figures['min_altitude_m']:.3f} m")

    # hover failsafe after each hole in the reference stream that lasts longer than the failsafe's timeout
    hover_after, allowed = [], []
    gaps = np.nonzero(np.diff(t_sp) > GAP_S)[0]
    ends = [(t_sp[g], t_sp[g + 1]) for g in gaps] + [(t_sp[-1], math.inf)]
    t_end_bag = max(t for t, _ in fs) if fs else t_sp[-1]
    for last, resumed in ends:
        if min(resumed, t_end_bag) - last <= HOVER_WITHIN_S + DIAGNOSTICS_PERIOD_S:
            continue  # not long enough to see whether the failsafe engaged
        engaged = [(t, times) for t, on, times in autopilot if on and t > last]
        if engaged and engaged[0][0] <= resumed:
            t, (since, good) = engaged[0]
            # the simulator's own times when it reports them: exact, and blind to setpoints the recorder lost
            exact = since is not None and good is not None
            hover_after.append(since - max(good, last) if exact else t - last)
            allowed.append(HOVER_WITHIN_S + SIM_STEP_S if exact else HOVER_WITHIN_S + DIAGNOSTICS_PERIOD_S)
        elif resumed is math.inf:
            continue  # the end of the mission: the executor holds its last setpoint, the stream stops with fly
        else:
            violations.append(f"no hover failsafe after the references stopped at t={last:.2f} s")
    figures["reference_losses"] = len(hover_after)
    figures["hover_after_s"] = float(max(hover_after)) if hover_after else math.nan
    late = [h for h, limit in zip(hover_after, allowed) if h > limit + 1e-6]
    if late:
        violations.append(f"hover failsafe {max(late):.3f} s after the references stopped")

    figures.update(_rejoin(bag, kill, restart_log, violations))
    return figures, violations


def _autopilot_state(log_time: float, diagnostics) -> tuple[float, bool, tuple]:
    """One /diagnostics message of the simulator read once: (its stamp, else the log time; hovering on the
    failsafe; (sim time the failsafe engaged, stamp of the newest setpoint taken), Nones where not reported)."""
    values = {kv.key: kv.value for s in diagnostics.status for kv in s.values}
    stamp = diagnostics.header.stamp
    t = _stamp(diagnostics) if stamp.sec or stamp.nanosec else log_time
    try:
        times = (float(values["failsafe_since"]), float(values["last_setpoint_stamp"]))
    except (KeyError, ValueError):
        times = (None, None)
    on = any(kv.key == "failsafe" and kv.value == "true" for s in diagnostics.status for kv in s.values)
    return t, on, times


def _rejoin(bag: dict, kill, restart_log: str, violations: list) -> dict:
    """Did the restarted node come back? None when the flight ended before it could be seen (the graph was
    stopped while the node was still starting: its log ends in the stop during its construction)."""
    out: dict = {"rejoined": None}
    if not kill.restarted or not math.isfinite(kill.restarted_sim_s):
        return out
    if "Traceback" in restart_log:
        if "context is invalid" not in restart_log:
            violations.append(f"{kill.node} failed after its restart: {restart_log.strip().splitlines()[-1]}")
            out["rejoined"] = False
        return out
    after = kill.restarted_sim_s
    end = max((t for t, _ in bag["/diagnostics"]), default=after)
    if kill.node == "mission_executor":
        out["rejoined"] = kill.note == "rejoined"
    elif kill.node in ("trajectory_planner", "flight_plan_server"):
        topic = "/trajectory/active" if kill.node == "trajectory_planner" else "/flight_plan/active"
        again = [t for t, _ in bag[topic] if t > kill.killed_sim_s]
        out["rejoined"] = bool(again) or None
        if again:
            out["republished_after_s"] = float(again[0] - after)
    elif kill.node == "attitude_fusion":
        again = [t for t, _ in bag["/attitude/reference"] if t > after]
        out["rejoined"] = bool(again) or None
    elif kill.node == "camera_controller":
        refs = [(_stamp(m), m) for _, m in bag["/camera/reference"]]
        again = [(t, m) for t, m in refs if t > after]
        if again:
            out["rejoined"] = True
            t0, first = again[0]
            poses = [(_stamp(m), m) for _, m in bag["/camera/pose"]]
            pose = min(poses, key=lambda tm: abs(tm[0] - t0))[1] if poses else None
            if pose is not None:
                q_ref = np.array([[first.orientation.x, first.orientation.y, first.orientation.z, first.orientation.w]])
                o = pose.pose.orientation
                q_cam = np.array([[o.x, o.y, o.z, o.w]])
                out["camera_jump_deg"] = float(np.degrees(angle_between(optical_axes(q_ref), optical_axes(q_cam))[0]))
            # the camera that films from the kill to 3 s after the first reference heard: the jump a viewer sees,
            # also where the references the bag holds do not show it (its recorder matched the restarted node later
            # than the simulator did)
            flown = [(t, m) for t, m in poses if kill.killed_sim_s <= t <= t0 + REJOIN_WINDOW_S]
            if len(flown) > 2:
                q = np.array([[m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w]
                              for _, m in flown])
                _, rate, _, _ = camera_motion([t for t, _ in flown], q)
                out["camera_rate_at_rejoin_deg_s"] = float(np.degrees(rate.max())) if rate.size else 0.0
                if out["camera_rate_at_rejoin_deg_s"] > CAMERA_RATE_LIMIT_DEG_S:
                    violations.append(f"the flown camera turned at {out['camera_rate_at_rejoin_deg_s']:.1f} deg/s "
                                      f"around the camera controller's {kill.fault} (> {CAMERA_RATE_LIMIT_DEG_S})")
        elif end - after > 20.0:
            out["rejoined"] = False
    if out["rejoined"] is False:
        violations.append(f"{kill.node} did not rejoin after its restart")
    return out
