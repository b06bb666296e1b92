"""Filming a moving subject, core (no ROS): the pose gate and filter, the controller following a walker that turns and
pauses (framing against its TRUE position, with and without prediction), bad poses, a subject that never appears."""
from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cinecopter_ros.camera.controller import CameraController, CameraControlConfig
from cinecopter_ros.camera.follow import SecondOrderFollower, SubjectReferences, follow_offline
from cinecopter_ros.camera.subject import SubjectTracker
from cinecopter_ros.flightplan.api import parse_and_validate
from cinecopter_ros.planning.backends import plan_with
from cinecopter_ros.profiles import load_profile
from cinecopter_ros.sim.subject_path import SubjectPath, SubjectPathError, parse_targets

ROOT = Path(__file__).resolve().parents[1]
TUNED = CameraControlConfig.from_yaml(ROOT / "config" / "camera_mpc.yaml")
PLAN = (ROOT / "config" / "plans" / "follow_walker.yaml").read_text()
WALKER = SubjectPath.from_file(ROOT / "config" / "subjects" / "walker.yaml")
LOCK_ON = 1.0  # s after the trajectory's start


@lru_cache(maxsize=None)
def planned(text: str = PLAN):
    r = parse_and_validate(text)
    assert r.valid, r.errors
    return r, plan_with("bspline", r.prepared).trajectory


def controller(predict: bool = True, text: str = PLAN) -> CameraController:
    r, traj = planned(text)
    cfg = CameraControlConfig.from_yaml(ROOT / "config" / "camera_mpc.yaml")
    cfg.subject_prediction = predict
    return CameraController(r.plan, traj, load_profile(r.drone), cfg)


def geodesic_rates(orientations, dt=0.01):
    R = Rotation.from_matrix(np.asarray(orientations))
    return np.degrees((R[:-1].inv() * R[1:]).magnitude() / dt)


# ------------------------------------------------------------------------------------------------ the tracker
def test_walker_path_walks_at_1_4_m_s_with_turns_and_a_pause():
    t = np.arange(0.0, WALKER.duration, 0.01)
    v = np.linalg.norm(np.diff(WALKER.position(t), axis=0), axis=1) / 0.01
    moving = v > 0.1
    assert np.allclose(v[moving], 1.4, atol=0.01)
    assert (~moving[int(18.2 / 0.01):int(21.8 / 0.01)]).all()  # the pause
    d = np.diff(WALKER.position(np.array([5, 15, 25, 33.0])), axis=0)
    headings = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    assert np.abs(np.diff(headings)).min() > 40  # turns
    assert np.allclose(WALKER.position(100.0), WALKER.p[-1])  # held after the last point


def test_tracker_predicts_a_walk_through_its_latency():
    tr = SubjectTracker("w")
    for k in range(60):  # 2 s at 30 Hz, 50 ms late
        stamp = k / 30
        assert tr.update(stamp, [1.4 * stamp, 0.0, 1.0], stamp + 0.05) == ""
    now = 59 / 30 + 0.05
    assert np.linalg.norm(tr.predict(now) - [1.4 * now, 0, 1]) < 0.02
    assert np.linalg.norm(tr.predict(now + 0.5) - [1.4 * (now + 0.5), 0, 1]) < 0.05
    assert tr.latency == pytest.approx(0.05, abs=1e-6)
    assert tr.tracking(now) and not tr.tracking(now + 1.1)  # poses stopped for over 1 s: lost


@pytest.mark.parametrize("bad, why", [
    (dict(position=[float("nan"), 0, 1]), "not finite"),
    (dict(position=[0, float("inf"), 1]), "not finite"),
    (dict(stamp=5.0), "from the future"),
    (dict(position=[50.0, 0.0, 1.0]), "jump"),
    (dict(position=[0.3, 20.0, 8.0]), "at the drone"),
    (dict(stamp=0.5), "out of order"),
])
def test_tracker_rejects_bad_poses_with_their_reason(bad, why):
    tr = SubjectTracker("w")
    for k in range(31):
        tr.update(k / 30, [0.0, 0.0, 1.0], k / 30)
    before = tr.predict(1.0).copy()
    args = dict(stamp=1.02, position=[0.0, 0.0, 1.0])
    args.update(bad)
    assert tr.update(args["stamp"], args["position"], 1.02, camera_position=[0.0, 20.0, 8.0]) == why
    assert tr.rejected == {why: 1} and why in tr.last_rejection
    assert np.allclose(tr.predict(1.0), before)  # the filter did not move


def test_a_track_lost_for_over_a_second_restarts_where_the_subject_is():
    tr = SubjectTracker("w")
    for k in range(31):
        tr.update(k / 30, [0.0, 0.0, 1.0], k / 30)
    assert tr.update(1.5, [30.0, 0.0, 1.0], 1.5) == "jump"  # still tracking: an outlier
    assert tr.update(2.5, [30.0, 0.0, 1.0], 2.5) == ""  # lost (1.5 s without a pose): a new track
    assert tr.tracks == 2 and np.allclose(tr.predict(2.5), [30, 0, 1])


def test_second_order_follower_respects_its_rate_and_acceleration_and_tracks_a_ramp():
    f = SecondOrderFollower(0.0, math.radians(18), math.radians(45))
    xs, vs = [], []
    for k in range(600):
        x, v = f.step(math.radians(30.0) + math.radians(5.0) * k * 0.01, math.radians(5.0), 0.01)
        xs.append(x), vs.append(v)
    assert np.abs(np.degrees(vs)).max() <= 18.0 + 1e-9
    assert np.abs(np.diff(np.degrees(vs))).max() / 0.01 <= 45.0 + 1e-6
    assert abs(math.degrees(xs[-1]) - (30.0 + 5.0 * 5.99)) < 0.01  # on the ramp, no lag


# ------------------------------------------------------------------------------------------------ following
def _after_lock_on(res):
    return res["t"] >= LOCK_ON


def test_the_drones_planned_position_is_np_interp_per_axis_at_any_time():
    """SubjectReferences.drone bisects for a scalar time: the same values as np.interp on each axis."""
    r, _traj = planned()
    c = controller(True)
    follow = c.follow
    t = follow.t
    times = [t[0] - 1.0, t[0], t[1], 0.5 * (t[3] + t[4]), t[-1], t[-1] + 2.0, math.inf, -math.inf, math.nan,
             *np.random.default_rng(7).uniform(t[0] - 1, t[-1] + 1, 200)]
    for x in times:
        want = [np.interp(x, t, follow.positions[:, k]) for k in range(3)]
        np.testing.assert_allclose(follow.drone(x), want, rtol=0, atol=1e-12, equal_nan=True, err_msg=str(x))
    np.testing.assert_allclose(follow.drone(np.array(times)),
                               np.stack([np.interp(times, t, follow.positions[:, k]) for k in range(3)], axis=-1),
                               rtol=0, atol=1e-12)
    one = SubjectReferences(r.plan, c.track.leg_times, t[:1], follow.positions[:1])
    np.testing.assert_array_equal(one.drone(5.0), follow.positions[0])


def test_following_a_walker_frames_it_within_2_deg_rms_and_5_deg_max_and_prediction_helps():
    c = controller(True)
    res = follow_offline(c, WALKER.position, c.duration + 3.0)
    e = np.degrees(res["framing"][_after_lock_on(res)])
    rms, worst = float(np.sqrt(np.mean(e ** 2))), float(e.max())
    c0 = controller(False)
    res0 = follow_offline(c0, WALKER.position, c0.duration + 3.0)
    e0 = np.degrees(res0["framing"][_after_lock_on(res0)])
    rms0, worst0 = float(np.sqrt(np.mean(e0 ** 2))), float(e0.max())
    print(f"walker 1.4 m/s, turns and a pause, 30 Hz poses 50 ms late: framing rms {rms:.3f} deg, max {worst:.3f} "
          f"deg; without prediction rms {rms0:.3f} deg, max {worst0:.3f} deg ({rms0 / rms:.1f}x the rms)")
    assert rms < 2.0 and worst < 5.0
    assert rms0 > 2.0 * rms  # the prediction is what makes the framing good
    rate = geodesic_rates(res["orientation"])
    assert rate.max() <= 20.0 and np.degrees(res["rate"]).max() <= 20.0
    assert res["tracking"][res["t"] > 0.1].all()
    # filmed from 12-25 m
    dist = np.linalg.norm(WALKER.position(res["t"]) - c.follow.drone(np.minimum(res["t"], c.duration)), axis=1)
    assert 12.0 <= dist.min() and dist.max() <= 25.0


def _corrupt_every(n: int, kind: str):
    """Every n-th measurement replaced by a bad one of ``kind`` (the good ones go on around it)."""
    count = {"k": 0}

    def corrupt(stamp, p):
        count["k"] += 1
        if count["k"] % n:
            return [(stamp, p)]
        bad = {"nan": (stamp, np.array([np.nan, p[1], p[2]])),
               "future": (stamp + 3.0, p + np.array([5.0, 0, 0])),
               "jump": (stamp, p + np.array([50.0, 0.0, 0.0])),
               "drone": (stamp, None)}[kind]
        return [bad]

    return corrupt


@pytest.mark.parametrize("kind", ["nan", "future", "jump", "drone"])
def test_bad_poses_are_rejected_and_the_camera_does_not_swing(kind):
    c = controller(True)
    corrupt = _corrupt_every(7, kind)
    if kind == "drone":
        def corrupt(stamp, p, inner=_corrupt_every(7, "jump")):  # noqa: F811 - a pose at the camera itself
            out = inner(stamp, p)
            if out[0][1] is not None and np.linalg.norm(out[0][1] - p) > 1.0:
                return [(stamp, c.follow.drone(min(stamp, c.duration)) + np.array([0.1, 0.0, 0.0]))]
            return out
    res = follow_offline(c, WALKER.position, 20.0, corrupt=corrupt)
    tr = res["trackers"]["walker"]
    reason = {"nan": "not finite", "future": "from the future", "jump": "jump", "drone": "at the drone"}[kind]
    assert tr.rejected.get(reason, 0) > 50, tr.rejected
    e = np.degrees(res["framing"][_after_lock_on(res)])
    assert np.sqrt(np.mean(e ** 2)) < 2.0 and e.max() < 5.0
    assert geodesic_rates(res["orientation"]).max() <= 20.0


def test_a_subject_that_never_appears_leaves_the_camera_on_the_plans_point():
    c = controller(True)
    res = follow_offline(c, lambda t: np.array([np.nan, np.nan, np.nan]), 25.0)
    assert not res["tracking"].any()
    assert res["trackers"]["walker"].rejected["not finite"] > 100
    # the camera looks at `point`: the framing error against the point is that of a static POI shot
    t = res["t"]
    axes = np.asarray(res["orientation"])[:, :, 0]
    d = np.array([0.0, 0.0, 1.0]) - c.follow.drone(np.minimum(t, c.duration))
    err = np.degrees(np.arctan2(np.linalg.norm(np.cross(axes, d), axis=1), np.einsum("ij,ij->i", axes, d)))
    assert err[t > 1.0].max() < 0.5
    assert geodesic_rates(res["orientation"]).max() <= 20.0


def test_poses_that_stop_for_over_a_second_fall_back_to_point_smoothly_then_resume():
    c = controller(True)

    def gap(stamp, p):
        return [] if 8.0 <= stamp < 12.0 else [(stamp, p)]

    res = follow_offline(c, WALKER.position, 20.0, corrupt=gap)
    t = res["t"]
    assert res["tracking"][(t > 1) & (t < 8.9)].all() and not res["tracking"][(t > 9.1) & (t < 12)].any()
    assert res["tracking"][t > 12.2].all()
    assert geodesic_rates(res["orientation"]).max() <= 20.0
    e = np.degrees(res["framing"])
    assert e[(t > 16) & (t < 20)].max() < 5.0  # locked on again


def test_vertigo_on_a_subject_keeps_its_apparent_size():
    text = PLAN.replace("""        pitch: {poi: {target: walker, point: [0.0, 0.0, 1.0]}}
  - position: [16.0, -10.0, 8.0]
    type: stop
    segment:
      speed""", """        pitch: {poi: {target: walker, point: [0.0, 0.0, 1.0]}}
        zoom: {vertigo: {target: walker, point: [0.0, 0.0, 1.0]}}
  - position: [16.0, -10.0, 8.0]
    type: stop
    segment:
      speed""", 1)
    assert "vertigo" in text
    r, traj = planned(text)
    c = CameraController(r.plan, traj, load_profile(r.drone), TUNED)
    zooms = []
    orig_step = c.step

    def step(tt, periods=1, now=None):
        cmd = orig_step(tt, periods, now)
        zooms.append(cmd.zoom)
        return cmd

    c.step = step
    res = follow_offline(c, WALKER.position, 12.0)
    z = np.array(zooms)
    t = res["t"]
    d = np.linalg.norm(WALKER.position(t) - c.follow.drone(np.minimum(t, c.duration)), axis=1)
    assert z.min() >= load_profile(r.drone).zoom_min
    # zoom / distance is constant (apparent size kept) once the follower has caught up, within the zoom range
    ratio = (z / d)[(t > 3.0) & (z < load_profile(r.drone).zoom_max - 1e-6)]
    assert ratio.size > 100 and np.ptp(ratio) / ratio.mean() < 0.05


# ------------------------------------------------------------------------------------------------ path files
def test_subject_path_files_are_checked_with_their_place(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("frame: odom\npoints:\n  - {t: 0, position: [0, 0]}\n  - {t: -1, position: [0, 0, 0]}\n")
    with pytest.raises(SubjectPathError) as e:
        SubjectPath.from_file(bad)
    msg = str(e.value)
    assert "frame: must be map" in msg and "points[0].position" in msg and "points[1].t" in msg
    with pytest.raises(ValueError, match="NAME=PATH"):
        parse_targets(["walker"])
    with pytest.raises(ValueError, match="subject name"):
        parse_targets([f"9lives={ROOT / 'config/subjects/walker.yaml'}"])
    assert set(parse_targets([f"walker={ROOT / 'config/subjects/walker.yaml'}"])) == {"walker"}
