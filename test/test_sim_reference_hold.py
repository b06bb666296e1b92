"""The gimbal carries a late camera reference forward at its own rate: no hold-and-jump of the flown camera.

In lockstep a reference may reach the simulator one period late (the pipeline lets the previous period's messages
be in flight). Held as it is, the camera stands still for a period then jumps two: twice the reference's rate
between two camera poses (seen at 16.6 deg/s on a 11 deg/s reference in a recorded flight).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cinecopter_ros.profiles import load_profile
from cinecopter_ros.sim.controller import FlatSetpoint
from cinecopter_ros.sim.gimbal import zyx_matrix
from cinecopter_ros.sim.simulator import Simulator

DT = 0.01
RATE = math.radians(15.0)


def flown(orientations) -> tuple[np.ndarray, np.ndarray]:
    """The flown camera's rate between periods (deg/s) and its yaw (deg), from its 3x3 orientations."""
    r = Rotation.from_matrix(np.array(orientations))
    return np.degrees((r[:-1].inv() * r[1:]).magnitude() / DT), np.degrees(r.as_euler("ZYX")[:, 0])


def _fly(drone: str, with_rate: bool) -> np.ndarray:
    sim = Simulator.from_dict(load_profile(drone).physical, home=(0.0, 0.0, 3.0))
    cams = []
    for k in range(300):
        t = sim.time
        late = k % 5 == 3  # every fifth reference arrives a period late: the previous one is still the newest
        stamp = t - DT if late else t
        R = zyx_matrix(0.0, RATE * stamp, 0.0)  # tilting down at 15 deg/s (about the world's y axis)
        sim.autopilot.submit_flat_setpoint(FlatSetpoint.hover([0.0, 0.0, 3.0]), t)
        sim.set_camera_reference(R, None, stamp, (0.0, RATE, 0.0) if with_rate else None)
        sim.step(DT)
        cams.append(sim.camera_rotation.copy())
    r = Rotation.from_matrix(np.array(cams))
    return np.degrees((r[:-1].inv() * r[1:]).magnitude() / DT)[50:]


@pytest.mark.parametrize("drone", ["bebop2", "anafi"])
def test_a_late_reference_is_carried_forward_at_its_rate(drone):
    carried, held = _fly(drone, True), _fly(drone, False)
    print(f"{drone}: flown camera rate max {carried.max():.2f} deg/s carried forward, {held.max():.2f} deg/s held "
          f"(reference 15 deg/s)")
    assert carried.max() < 15.0 * 1.05
    assert held.max() > 15.0 * 1.8  # what the carry-forward removes


@pytest.mark.parametrize("drone", ["bebop2", "anafi"])
def test_without_camera_references_the_camera_turns_with_the_drone(drone):
    """The camera controller gone (a node killed mid-flight), the autopilot flies the setpoint's heading after its
    0.5 s wait: the camera turns with the drone instead of holding its world orientation until the electronic
    gimbal's 60 deg cone drags it in jumps (up to 400 deg/s in a chaos flight whose controller came back 8 s later)."""
    sim = Simulator.from_dict(load_profile(drone).physical, home=(0.0, 0.0, 3.0))
    yaw_rate = math.radians(10.0)
    cams, rel = [], []
    for k in range(1000):
        t = sim.time
        sim.autopilot.submit_flat_setpoint(FlatSetpoint.hover([0.0, 0.0, 3.0]), t)
        if t < 1.0:  # the camera controller is there: the camera looks 10 deg down along the start heading
            sim.set_camera_reference(zyx_matrix(0.0, math.radians(10.0), 0.0), None, t)
            sim.autopilot.submit_camera_heading(0.0, 0.0, 0.0, t)
            sim.autopilot.submit_setpoint_heading(0.0, 0.0, t)
        else:  # then only the executor's heading, turning at 10 deg/s (to 80 deg)
            h = min(yaw_rate * (t - 1.0), math.radians(80.0))
            sim.autopilot.submit_setpoint_heading(h, yaw_rate if h < math.radians(80.0) else 0.0, t)
        sim.step(DT)
        cams.append(sim.camera_rotation.copy())
        body = Rotation.from_matrix(sim.state.rotation).as_euler("ZYX")[0]
        rel.append(math.degrees(Rotation.from_matrix(sim.camera_rotation).as_euler("ZYX")[0] - body))
    rate, yaw = flown(cams)
    print(f"{drone}: camera yaw {yaw[-1]:.1f} deg at the end, max rate {rate[100:].max():.2f} deg/s, camera - body "
          f"yaw {min(rel[150:]):.2f} .. {max(rel[150:]):.2f} deg")
    assert yaw[-1] > 75.0  # it turned with the drone
    assert rate[100:].max() < 20.0
    # near the body's yaw, as when the references stopped (the body lags the heading it flies by about a degree),
    # far inside the electronic gimbal's 60 deg cone; held in the world instead, it would reach the cone
    assert max(abs(x) for x in rel[150:]) < 5.0


PAN_END = 4.0


def _interrupted(drone: str, gap: float) -> tuple[np.ndarray, np.ndarray, Simulator]:
    """References turning at 11 deg/s (yaw) and 6 deg/s (pitch) until 4 s, interrupted ``gap`` s from t = 1 s and resumed
    where their schedule is then (a stalled camera controller catches up on the setpoints' clock)."""
    sim = Simulator.from_dict(load_profile(drone).physical, home=(0.0, 0.0, 3.0))
    yaw_rate, pitch_rate = math.radians(11.0), math.radians(6.0)

    def pan(t):
        s = min(t, PAN_END)
        moving = t < PAN_END
        return zyx_matrix(yaw_rate * s, pitch_rate * s, 0.0), (yaw_rate * moving, pitch_rate * moving)

    cams, err = [], []
    for k in range(1000):
        t = sim.time
        sim.autopilot.submit_flat_setpoint(FlatSetpoint.hover([0.0, 0.0, 3.0]), t)
        sim.autopilot.submit_setpoint_heading(0.0, 0.0, t)
        R, w = pan(t)
        if not 1.0 <= t < 1.0 + gap:
            sim.set_camera_reference(R, None, t, R @ np.array([0.0, w[1], 0.0]) + [0.0, 0.0, w[0]])
            sim.autopilot.submit_camera_heading(yaw_rate * min(t, PAN_END), w[0], 0.0, t)
        sim.step(DT)
        cams.append(sim.camera_rotation.copy())
        Rn = pan(sim.time)[0]
        err.append(math.degrees(Rotation.from_matrix(Rn.T @ sim.camera_rotation).magnitude()))
    r = Rotation.from_matrix(np.array(cams))
    return np.degrees((r[:-1].inv() * r[1:]).magnitude() / DT), np.array(err), sim


@pytest.mark.parametrize("drone", ["bebop2", "anafi"])
def test_references_back_after_an_interruption_are_rejoined_at_the_bounded_rate(drone):
    """A camera controller stalled 1.5 s (SIGSTOP in a lockstep graph: the simulator stops waiting for it after 1 s
    of wall time) resumes far (> 20 deg) from what the gimbal held, turned with the heading flown; the gimbal turns
    to it at <= 15 deg/s instead of jumping (133 deg/s between two camera poses in such a flight) and then follows it
    exactly. The ANAFI's camera yaw is its body's within 5 deg: its body, rejoining the camera's heading at 18 deg/s
    and overshooting, drags it a little faster."""
    rate, err, sim = _interrupted(drone, 1.5)
    back = int(round(2.5 / DT))
    k = back + int(np.argmax(err[back:] < 0.05))
    print(f"{drone}: flown camera rate max {rate.max():.2f} deg/s; {err[back]:.1f} deg behind at the resumption, "
          f"caught up {(k - back) * DT:.2f} s later; rejoins {sim.camera_reference.rejoins}")
    assert err[back] > 20.0  # the references did resume far from what the gimbal held
    assert rate[back - 5:].max() <= (15.0 * (1 + 1e-9) if drone == "bebop2" else 20.0)
    assert err[-50:].max() < 0.05 and k - back < 400  # caught up, then follows
    assert sim.camera_reference.rejoins == 1 and sim.camera_reference.state == "following"


def test_gimbal_reference_states_and_what_counts_as_an_interruption():
    from cinecopter_ros.sim.gimbal_reference import GimbalReference
    g = GimbalReference(hold=0.1, timeout=0.5)
    start = zyx_matrix(0.3, 0.0, 0.0)
    assert np.allclose(g.update(0.0, DT, 0.0, start), start) and g.state == "start"
    first = zyx_matrix(1.0, 0.2, 0.0)  # the first reference of all is followed at once
    g.submit(first, 0.01)
    assert np.allclose(g.update(0.02, DT, 0.0, start), first) and g.state == "following"
    g.submit(first, 0.1)  # 0.08 s late: within the hold, no interruption
    assert np.allclose(g.update(0.11, DT, 0.0, start), first) and g.rejoins == 0
    assert np.allclose(g.update(0.3, DT, 0.0, start), first) and g.state == "held"
    g.update(0.7, DT, 0.0, start)
    turned = g.update(0.71, DT, 0.2, start)  # stale: turns with the heading flown from then on, at most 18 deg/s
    assert g.state == "turning with the heading"
    assert Rotation.from_matrix(first.T @ turned).magnitude() == pytest.approx(math.radians(18.0) * DT, abs=1e-9)
    for k in range(2, 200):
        turned = g.update(0.7 + k * DT, DT, 0.2, start)
    assert Rotation.from_matrix(first.T @ turned).magnitude() == pytest.approx(0.2, abs=1e-9)
    g.submit(first, 2.72)  # back: rejoined, not jumped to
    out = g.update(2.73, DT, 0.2, start)
    assert g.rejoins == 1 and g.state == "rejoining"
    assert Rotation.from_matrix(turned.T @ out).magnitude() <= math.radians(18.0) * DT + 1e-12
    for k in range(200):  # caught up: follows it again
        g.submit(first, 2.74 + k * DT)
        out = g.update(2.74 + k * DT, DT, 0.2, start)
    assert g.state == "following" and np.allclose(out, first) and g.rejoins == 1
    with pytest.raises(ValueError, match="hold <= timeout"):
        GimbalReference(hold=1.0, timeout=0.5)



def test_references_that_come_late_are_carried_to_now_without_jumps():
    """A graph behind (a paced flight on a loaded machine): each reference comes 0.05 to 0.35 s after its stamp,
    one per period. Carried forward only 0.1 s past its stamp, a late one lagged and the next timely one jumped
    (31-34 deg/s in a chaos flight, about 200 deg/s here); carried to now at its own rate, the camera turns at the
    references' 11 deg/s."""
    from cinecopter_ros.sim.gimbal_reference import GimbalReference
    g = GimbalReference(hold=0.1, timeout=0.5)
    w = math.radians(11.0)
    start = zyx_matrix(0.0, 0.0, 0.0)
    lags = np.random.default_rng(3).uniform(0.05, 0.35, 600)
    outs = []
    for k in range(600):
        t = k * DT
        stamp = max(t - lags[k], 0.0)
        g.submit(zyx_matrix(w * stamp, 0.0, 0.0), t, stamp, (0.0, 0.0, w))
        outs.append(g.update(t, DT, 0.0, start).copy())
    r = Rotation.from_matrix(np.array(outs))
    rate = np.degrees((r[:-1].inv() * r[1:]).magnitude() / DT)
    print(f"flown rate max {rate[50:].max():.2f} deg/s, rejoins {g.rejoins}")
    assert g.rejoins == 0 and g.state == "following"
    assert rate[50:].max() < 11.0 * 1.001


def _gimbal_on(deliver, w: float, pitch: float, steps: int):
    """A GimbalReference (15 deg/s rejoins) fed by ``deliver(g, k, t, ref)``, the references turning at ``w`` in
    yaw at ``pitch``: (the flown rate between periods in deg/s, the gimbal reference, its outputs)."""
    from cinecopter_ros.sim.gimbal_reference import GimbalReference
    g = GimbalReference(hold=0.1, timeout=0.5, max_rate=math.radians(15.0))
    ref = lambda t: zyx_matrix(w * t, pitch, 0.0)  # noqa: E731
    start = zyx_matrix(0.0, 0.0, 0.0)
    outs = []
    for k in range(steps):
        t = k * DT
        deliver(g, k, t, ref)
        outs.append(g.update(t, DT, 0.0, start).copy())
    return flown(outs)[0], g, outs


def test_a_rejoin_on_references_that_come_in_bursts_keeps_to_its_rate():
    """A graph behind delivers the references three at a time every third period, after an interruption: the
    rejoin keeps to its 15 deg/s (the references carry 11 deg/s), whatever the pattern they arrive in."""
    w = math.radians(11.0)

    def deliver(g, k, t, ref):
        if t < 1.0 or (t >= 2.0 and k % 3 == 0):
            for j in ((0,) if t < 1.0 else (2, 1, 0)):  # a burst: the last three periods' references at once
                g.submit(ref(t - j * DT), t, t - j * DT, (0.0, 0.0, w))
    rate, g, _ = _gimbal_on(deliver, w, 0.0, 800)
    print(f"rejoins {g.rejoins}, rate max after the return {rate[200:].max():.2f} deg/s")
    assert g.rejoins == 1
    assert rate[200:].max() <= 15.0 * (1 + 1e-9) + 11.0 * 0.1  # plus the carried-forward reference's own motion


def test_chaos_flight_579_a_stalled_controllers_backlog_then_its_newest_reference_is_rejoined_not_jumped_to():
    """Chaos flight 579 (panorama, the camera controller frozen 2.2 s at twice real time): back, the controller
    first worked through its queued setpoints, references 0.64 s behind their time, carried forward by the gimbal
    only up to its 0.5 s timeout; the rejoin caught up with them, then the controller's newest reference came
    within the 0.1 s hold, 0.14 s of motion ahead of them, and the gimbal followed it at once: 58 deg/s on the
    filmed camera (60 deg/s here before the fix). A reference that leaps away from what the gimbal holds is now
    rejoined at the bounded rate, however soon it comes."""
    w = math.radians(4.0)

    def deliver(g, k, t, ref):
        if t < 1.0:
            g.submit(ref(t), t, t, (0.0, 0.0, w))
        elif 1.64 <= t < 2.2:  # the backlog: each reference 0.64 s behind its time
            g.submit(ref(t - 0.64), t, t - 0.64, (0.0, 0.0, w))
        elif t >= 2.2:  # caught up: the newest ones
            g.submit(ref(t), t, t, (0.0, 0.0, w))
    rate, g, outs = _gimbal_on(deliver, w, 0.2, 300)
    print(f"rejoins {g.rejoins}, rate max after the freeze {rate[100:].max():.2f} deg/s")
    assert rate[100:].max() <= 15.0 * (1 + 1e-9) + 4.0 * 0.1
    assert g.state == "following" and np.allclose(outs[-1], zyx_matrix(w * 299 * DT, 0.2, 0.0), atol=1e-9)
    assert g.rejoins == 2  # the freeze, then the newest reference's leap


@pytest.mark.parametrize("drone", ["bebop2", "anafi"])
def test_chaos_flight_512_turning_with_the_heading_follows_the_drone_not_its_late_setpoints(drone):
    """Chaos flight 512 (example 1 at twice real time, the camera controller killed): while its references were
    gone the held camera turned with the heading the autopilot was commanded, which moved in steps as setpoints came
    late in pairs, and the filmed camera with it: 21.7 deg/s on an 11 deg/s turn (20 deg/s here before the fix).
    It turns with the drone's own yaw now, at most at the gimbal's 15 deg/s rejoin rate (the drone itself turns at
    22 deg/s for a moment, catching up with the heading it is handed over to)."""
    sim = Simulator.from_dict(load_profile(drone).physical, home=(0.0, 0.0, 3.0))
    yaw_rate = math.radians(10.0)
    heading = lambda t: min(yaw_rate * max(t - 1.0, 0.0), math.radians(60.0))  # noqa: E731
    cams = []
    for k in range(900):
        t = sim.time
        sim.autopilot.submit_flat_setpoint(FlatSetpoint.hover([0.0, 0.0, 3.0]), t)
        if t < 1.0:
            sim.set_camera_reference(zyx_matrix(0.0, math.radians(10.0), 0.0), None, t, (0.0, 0.0, 0.0))
            sim.autopilot.submit_camera_heading(0.0, 0.0, 0.0, t)
        if k % 2 == 0:  # late in pairs: none this period, the last one and this one together the next
            for s in (t - DT, t):
                sim.autopilot.submit_setpoint_heading(heading(s), yaw_rate if 1.0 < s < 7.0 else 0.0, s)
        sim.step(DT)
        cams.append(sim.camera_rotation.copy())
    rate, yaw = flown(cams)
    print(f"{drone}: camera yaw {yaw[-1]:.1f} deg at the end, max rate after the references {rate[160:].max():.2f} "
          f"deg/s on a 10 deg/s turn")
    assert yaw[-1] > 55.0  # it turned with the drone
    assert rate[160:].max() <= 15.0 * (1 + 1e-9)


def test_bad_subject_poses_flight_references_at_the_bound_that_come_late_in_turn_never_film_faster_than_it():
    """The flight of test_bad_subject_poses_in_the_graph (a subject lost, then found again, in a loaded lockstep
    graph): the camera controller's output turns at exactly the profile's 20 deg/s, accelerating, each reference
    0-30 ms late in turn. Carried forward from its stamp at its own rate, each step of the gimbal moved by the change
    of that rate times the change of lateness: 20.3 deg/s filmed in the flight, 20.65 here. What the gimbal holds
    keeps to the camera rate bound."""
    from cinecopter_ros.quaternion import geodesic_angle
    from cinecopter_ros.sim.gimbal_reference import GimbalReference
    bound = math.radians(20.0)
    g = GimbalReference(hold=0.1, timeout=0.5, max_rate=math.radians(15.0), camera_rate=bound)
    fine = np.arange(0.0, 6.0, 5e-4)
    yaw = np.concatenate([[0.0], np.cumsum(bound * np.cos(np.pi * fine[1:] / 0.8) * 5e-4)])  # to and fro at the bound
    lags = np.random.default_rng(1).choice([0.0, 0.01, 0.02, 0.03], 600)
    start = zyx_matrix(0.0, 0.0, 0.0)
    outs = []
    for k in range(600):
        t = k * DT
        s = max(t - lags[k], 0.0)
        g.submit(zyx_matrix(np.interp(s, fine, yaw), 0.3, 0.0), t, s, (0.0, 0.0, bound * math.cos(math.pi * s / 0.8)))
        outs.append(g.update(t, DT, 0.0, start).copy())
    rate = flown(outs)[0]
    ideal = [zyx_matrix(np.interp(k * DT, fine, yaw), 0.3, 0.0) for k in range(600)]
    lag = np.degrees([geodesic_angle(a, b) for a, b in zip(outs, ideal)])
    print(f"flown rate max {rate[5:].max():.3f} deg/s, limited on {g.limited} of 600 updates, "
          f"at most {lag[5:].max():.3f} deg from the references carried to now")
    assert rate[5:].max() <= 20.0 and g.limited > 0 and g.rejoins == 0
    assert lag[5:].max() < 0.2  # cut by a step, never left behind
    with pytest.raises(ValueError, match="camera rate >= the rejoin rate"):
        GimbalReference(max_rate=math.radians(15.0), camera_rate=math.radians(10.0))


def test_a_profile_whose_camera_is_slower_than_the_rejoin_rate_still_flies():
    """A drone profile with a camera bound of 10 deg/s (below the autopilot's 15 deg/s rejoin rate): the simulator
    starts, and its gimbal rejoins at the camera's own bound."""
    profile = load_profile("bebop2")
    sim = Simulator.from_dict(profile.physical, camera_rate=math.radians(10.0))
    link = sim.camera_reference
    assert link.max_rate == pytest.approx(math.radians(10.0)) and link.camera_rate == pytest.approx(math.radians(10.0))
    full = Simulator.from_dict(profile.physical, camera_rate=profile.camera_rate)
    assert full.camera_reference.max_rate == pytest.approx(math.radians(15.0))
