"""Linearization at hover vs the thesis' linear model (§2.6), and the non-minimum-phase zero of tilted rotors."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from cinecopter_ros.frames import R_FRD_FLU, R_NED_ENU
from cinecopter_ros.sim import linearization as L
from cinecopter_ros.sim.params import QuadrotorParams
from cinecopter_ros.sim.quadrotor import Quadrotor, hover_state_at

BEBOP = QuadrotorParams.from_yaml("config/drones/bebop2.physics.yaml")


def cfg(configuration, tilt_deg):
    return BEBOP.with_changes(configuration=configuration, tilt=math.radians(tilt_deg))


@pytest.mark.parametrize("configuration,tilt", [("X4", 0), ("V4", 10), ("V4", 20), ("W4", 5), ("W4", 20)])
def test_numerical_jacobian_matches_thesis_linear_model(configuration, tilt):
    p = cfg(configuration, tilt)
    A, B = L.numerical_jacobian(Quadrotor(p))
    Aa, Ba = L.analytic_linear_model(p)
    # same structure: zero pattern identical, and values within 1e-6 relative to the largest entry
    scale = np.max(np.abs(Aa))
    assert np.max(np.abs(A - Aa)) < 1e-6 * scale
    assert np.max(np.abs(B - Ba)) < 1e-6 * np.max(np.abs(Ba))
    assert np.array_equal(np.abs(A) > 1e-9 * scale, np.abs(Aa) > 1e-9 * scale)
    # the gravity coupling and drag entries of (2.87) are where the thesis puts them
    assert A[0, 4] == pytest.approx(-9.81, rel=1e-6) and A[1, 3] == pytest.approx(9.81, rel=1e-6)
    assert A[2, 2] == pytest.approx(-p.drag_translational[2] / p.mass, rel=1e-6)


def test_x4_rotor_matrix_is_the_reconstructed_2_97():
    p = cfg("X4", 0)
    Bw, Bd = L.thesis_rotor_matrices(p)
    wh = p.hover_speed()
    a, b = 2 * p.k_thrust * wh, 2 * p.k_torque * wh
    lx, ly, _ = p.arm
    expected = np.array([[0, 0, 0, 0], [0, 0, 0, 0], [-a, -a, -a, -a], [a * ly, -a * ly, -a * ly, a * ly],
                         [a * lx, a * lx, -a * lx, -a * lx], [b, -b, b, -b]])
    np.testing.assert_allclose(Bw, expected, atol=1e-12)
    Jp = p.rotor_inertia
    np.testing.assert_allclose(Bd[5], [Jp, -Jp, Jp, -Jp], atol=1e-15)
    M0, M1 = L.decoupled_actions(p)  # (2.98)
    np.testing.assert_allclose(M0, np.vstack([np.zeros((2, 4)), np.eye(4)]), atol=1e-9)
    expected_M1 = np.zeros((6, 4))
    expected_M1[5, 3] = Jp / b  # yaw LHP zero 1 + (J_p/b) s of (2.99)
    np.testing.assert_allclose(M1, expected_M1, atol=1e-9)


def test_v4_decoupled_actions_match_2_104():
    th = math.radians(20)
    p = cfg("V4", 20)
    M0, M1 = L.decoupled_actions(p)
    wh = p.hover_speed()
    a, b = 2 * p.k_thrust * wh, 2 * p.k_torque * wh
    lx, ly, lz = p.arm
    kpv = math.sin(th) / (ly * math.cos(th) - lz * math.sin(th))
    tau_q = p.rotor_inertia * math.sin(th) / (a * lx * math.cos(th) - b * math.sin(th))
    tau_r = p.rotor_inertia * math.cos(th) / (b * math.cos(th) + a * lx * math.sin(th))
    assert M0[1, 1] == pytest.approx(kpv, rel=1e-9)
    np.testing.assert_allclose(M0[2:], np.eye(4), atol=1e-9)
    assert M1[4, 2] == pytest.approx(-tau_q, rel=1e-9)
    assert M1[5, 3] == pytest.approx(tau_r, rel=1e-9)
    assert tau_q > 0  # a lx c > b s for realistic values: the zero 1/tau_q is in the right half plane


def _rhp(zeros):
    z = zeros[np.abs(zeros) < 1e5]
    return np.sort(z[z.real > 1e-3].real)


def test_tilted_rotors_have_a_right_half_plane_attitude_zero_and_x4_has_none():
    # V4 (2.101): NMP pitch at s = 1/tau_q, roll stays minimum-phase
    p = cfg("V4", 20)
    A, B = L.numerical_jacobian(Quadrotor(p))
    M1 = L.decoupled_actions(p)[1]
    zq = _rhp(L.attitude_zeros(p, "pitch", A, B))
    assert zq.size == 1 and zq[0] == pytest.approx(1 / -M1[4, 2], rel=1e-5)
    assert _rhp(L.attitude_zeros(p, "roll", A, B)).size == 0
    # W4 (Remark 8): NMP on both pitch and roll, zeros further right (weaker effect) than V4 at the same angle
    pw = cfg("W4", 20)
    Aw, Bw_ = L.numerical_jacobian(Quadrotor(pw))
    zr, zp = _rhp(L.attitude_zeros(pw, "roll", Aw, Bw_)), _rhp(L.attitude_zeros(pw, "pitch", Aw, Bw_))
    assert zr.size == 1 and zp.size == 1 and zp[0] > zq[0] and zr[0] > zq[0]
    # X4: no right-half-plane zero on either axis
    px = cfg("X4", 0)
    Ax, Bx = L.numerical_jacobian(Quadrotor(px))
    assert _rhp(L.attitude_zeros(px, "roll", Ax, Bx)).size == 0
    assert _rhp(L.attitude_zeros(px, "pitch", Ax, Bx)).size == 0


def _pitch_step(p, v_q=2e-4, duration=0.15, dt=0.0005):
    """Open-loop nonlinear response of the thesis pitch angle theta (NED, nose up) to a v_q step at hover."""
    model = Quadrotor(p, min_rate_hz=2000)
    x = hover_state_at([0, 0, 10], 0.0, p)
    dw = L.mix_matrix(p) @ np.array([0.0, 0.0, v_q, 0.0])
    cmd = p.hover_speed() + dw
    out = []
    for _ in range(int(duration / dt)):
        x = model.step(x, cmd, dt)
        R_ned = R_NED_ENU @ Rotation.from_quat(np.r_[x[7:10], x[6]]).as_matrix() @ R_FRD_FLU
        out.append(Rotation.from_matrix(R_ned).as_euler("ZYX")[1])
    return np.array(out)


def test_step_shows_initial_inverse_response_only_with_tilted_rotors():
    th_v4 = _pitch_step(cfg("V4", 40))
    th_x4 = _pitch_step(cfg("X4", 0))
    assert th_v4[-1] > 0 and th_x4[-1] > 0  # both pitch up in the end
    assert th_v4.min() < -1e-3 * th_v4[-1]  # V4: starts the wrong way (non-minimum phase)
    assert th_x4.min() > -1e-9  # X4: never goes the wrong way


def test_v_angle_effects_on_required_rotor_increments_match_section_2_6_3():
    """Thesis §2.6.3 (Bebop-like parameters): at 10 deg the yaw increments are (at least) halved, pitch and z
    increments < 5 % above X4; ~10 % above X4 at 20 deg. Steady-state increments = columns of B_{v->w}."""
    def increments(p):
        Bvw = L.mix_matrix(p)
        return np.abs(Bvw).max(axis=0)  # per decoupled input (v_w, v_p, v_q, v_r)

    x4 = increments(cfg("X4", 0))
    v10, v20 = increments(cfg("V4", 10)), increments(cfg("V4", 20))
    assert v10[3] / x4[3] <= 0.5
    assert 1.0 < v10[0] / x4[0] < 1.05 and 1.0 < v10[2] / x4[2] < 1.05
    assert 1.05 < v20[2] / x4[2] < 1.15
