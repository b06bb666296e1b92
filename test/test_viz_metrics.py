"""The figures behind the view and the report, on hand-made inputs with known answers."""
from __future__ import annotations

from types import SimpleNamespace as NS

import numpy as np
from scipy.spatial.transform import Rotation

from cinecopter_ros.viz import metrics
from cinecopter_ros.viz.flight_data import Leg, TimeSeries, Waypoint

TRAJ = NS(pieces=[NS(t_start=0.0, duration=4.0, segment=1), NS(t_start=4.0, duration=10.0, segment=2),
                  NS(t_start=14.0, duration=3.0, segment=3)],
          max_speed_per_segment=[2.0, 0.0, 1.5])


def test_legs_and_speed_references_from_the_pieces():
    legs = metrics.legs_at(np.array([-0.1, 0.0, 3.99, 4.0, 13.0, 14.5, 17.0, 17.2]), TRAJ)
    assert legs.tolist() == [0, 1, 1, 2, 2, 3, 3, 0]
    nu = metrics.speed_limits_at(legs, TRAJ)
    assert np.isnan(nu[0]) and nu[1] == 2.0 and np.isnan(nu[3]) and nu[5] == 1.5  # leg 2 is a hold: no ν


def test_camera_angles_follow_the_contract_signs():
    # yaw 30 deg, pitch 10 deg (looking down), roll 5 deg, intrinsic Z-Y'-X''
    q = Rotation.from_euler("ZYX", [30, 10, 5], degrees=True).as_quat()
    ypr = np.degrees(metrics.camera_angles(q[None]))[0]
    np.testing.assert_allclose(ypr, [30, 10, 5], atol=1e-9)
    axis = metrics.optical_axes(q[None])[0]
    assert axis[2] < 0  # positive pitch looks down (FLU)
    # unwrapped yaw: a turn through 180 deg does not jump by 360
    qs = Rotation.from_euler("Z", [[170], [179], [189], [200]], degrees=True).as_quat()
    np.testing.assert_allclose(np.degrees(metrics.camera_angles(qs)[:, 0]), [170, 179, 189, 200], atol=1e-9)


def test_small_angles_and_time_matching():
    a = np.array([[1.0, 0.0, 0.0]])
    b = np.array([[1.0, 1e-8, 0.0]])
    assert abs(metrics.angle_between(a, b)[0] - 1e-8) < 1e-20  # arccos of the dot product would give 0
    i, j = metrics.match_times(np.array([0.0, 0.02, 0.04, 0.1]), np.array([0.0, 0.01, 0.021, 0.0401]))
    assert i.tolist() == [0, 1, 2] and j.tolist() == [0, 2, 3]
    held = metrics.sample_and_hold(np.array([-1.0, 0.05, 0.5]), np.array([0.0, 0.1]), np.array([1.0, 2.0]), 0.2)
    assert np.isnan(held[0]) and held[1] == 1.0 and np.isnan(held[2])


def _data():
    w = [Waypoint(np.array(p, float), t, t, r, r) for p, t, r in
         (([0, 0, 2], "stop", 0.0), ([10, 0, 2], "sphere", 0.5), ([10, 10, 2], "stop", 0.0))]
    cam = {a: {"kind": "none", "point": np.zeros(3), "offset": 0.0, "value": 0.0, "rate": 0.0}
           for a in ("yaw", "pitch", "roll", "zoom")}
    legs = [Leg(1, w[0].position, w[1].position, 2.0, 2.0, 1.0, False, cam),
            Leg(2, w[1].position, w[2].position, 2.0, 2.0, 0.8, False, cam)]
    return NS(waypoints=w, legs=legs)


def test_corridor_and_sphere_margins():
    data = _data()
    pos = np.array([[5.0, 0.3, 2.0], [5.0, 0.0, 2.9], [10.2, 5.0, 2.0], [-1.0, 0.0, 2.0]])
    legs = np.array([1, 1, 2, 1])
    m = metrics.corridor_margins(data, pos, legs)
    # 1 − 0.3; 1 − 0.9; 0.8 − 0.2; before w0 the distance is to the axis' end point: 1 − 1
    np.testing.assert_allclose(m, [0.7, 0.1, 0.6, 0.0], atol=1e-12)
    spheres = metrics.sphere_margins(data, np.array([[9.8, 0.1, 2.0], [0.0, 0.0, 2.0]]))
    assert list(spheres) == [1]
    assert abs(spheres[1] - (0.5 - np.hypot(0.2, 0.1))) < 1e-12


def test_failsafe_intervals_and_flags():
    diag = [{"t": t, "level": 1, "name": "sim", "message": msg, "values": {"failsafe": fs}}
            for t, fs, msg in ((1.0, "true", "hover"), (2.0, "true", "hover"), (3.0, "false", "ok"),
                               (6.0, "true", "stale"), (7.0, "false", "ok"))]
    data = NS(diagnostics=diag, setpoints=TimeSeries(np.array([3.0, 10.0]), {}),
              log=[{"t": 4.0, "level": 30, "name": "n", "msg": "careful"}, {"t": 4.5, "level": 20, "name": "n",
                                                                            "msg": "fine"}],
              planning_status=[{"t": 0.5, "plan_id": "p", "state": "failed", "message": "no"}],
              trajectory=NS(fallback=False, dense_excess_speed=0.0, dense_excess_acceleration=0.02,
                            dense_excess_jerk=0.0), trajectory_log_t=0.7)
    iv = metrics.failsafe_intervals(data)
    assert [(i["start"], i["end"], i["when"]) for i in iv] == [(1.0, 2.0, "before the mission"),
                                                               (6.0, 6.0, "during the mission")]
    flags = metrics.log_flags(data)
    assert [f[0] for f in flags] == [0.5, 0.7, 1.0, 4.0, 6.0]
    assert "2.00 %" in flags[1][2] and "careful" in flags[3][2]
    assert metrics.error_stats(np.array([3.0, 4.0, np.nan]))["rms"] == np.sqrt(12.5)
