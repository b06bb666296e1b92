"""Yaw virtual model, FOH lifted prediction model, condensed MPC (explicit vs OSQP), NMFC ramp tracking (§5.3)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from cinecopter_ros.camera.controller import CameraControlConfig
from cinecopter_ros.camera.mpc import HeadingMPC, MpcWeights, lift_foh, lift_zoh
from cinecopter_ros.camera.nmfc import HeadingNMFC
from cinecopter_ros.camera.tuning import RampScenario, pso, simulate_scenario, tuning_cost
from cinecopter_ros.camera.virtual_model import YawVirtualModel, identify_yaw_model
from cinecopter_ros.profiles import load_profile
from cinecopter_ros.sim.linearization import mix_matrix, numerical_jacobian
from cinecopter_ros.sim.params import QuadrotorParams
from cinecopter_ros.sim.quadrotor import Quadrotor

ROOT = Path(__file__).resolve().parents[1]
TUNED = CameraControlConfig.from_yaml(ROOT / "config" / "camera_mpc.yaml")


def model(drone="bebop2") -> YawVirtualModel:
    return identify_yaw_model(QuadrotorParams.from_dict(load_profile(drone).physical))


@pytest.mark.parametrize("drone", ["bebop2", "anafi"])
def test_virtual_model_matches_the_simulator_linearization(drone):
    """(5.15) identified on the sim: its v_r -> r response equals the nonlinear model's Jacobian at hover."""
    p = QuadrotorParams.from_dict(load_profile(drone).physical)
    A, B = numerical_jacobian(Quadrotor(p))
    Bv = B @ mix_matrix(p)[:, 3]  # decoupled yaw action v_r (N m) through the mix matrix (2.88)
    Av, Bm, Cv, Dv = model(drone).matrices()
    assert Dv.shape == (3, 1)  # D = 0_{3x1}
    for w in (0.3, 2.0, 10.0, 50.0):
        s = 1j * w
        g_sim = np.linalg.solve(s * np.eye(17) - A, Bv)[8]  # r (FRD) of the 17-state thesis model
        g_vm = (Cv[1] @ np.linalg.solve(s * np.eye(4) - Av, Bm))[0] / p.inertia[2]  # u = v_r / J_z
        assert abs(g_sim / g_vm - 1) < 1e-8


def _fine_simulation(F, G, C, x0, u_mpc, K, hold):
    """The oversampled model driven by the FOH (5.22) (or ZOH) at every Ts: states at kK and outputs."""
    x, xs, zs = x0.copy(), [], []
    u_prev = u_mpc[0]
    for k in range(1, len(u_mpc)):
        xs.append(x.copy())
        for i in range(K):
            u = (1 - i / K) * u_mpc[k - 1] + (i / K) * u_mpc[k] if hold == "foh" else u_mpc[k]
            zs.append(C @ x)
            x = F @ x + G[:, 0] * u
    xs.append(x.copy())
    return np.array(xs), u_prev


@pytest.mark.parametrize("hold", ["foh", "zoh"])
def test_lifted_model_equals_the_fine_grid_simulation(hold):
    m = model()
    Ts, K = 0.01, 10
    F, G = m.discretize(Ts)
    A, B, C, D = m.matrices()
    Am, Bm, Cm = (lift_foh if hold == "foh" else lift_zoh)(F, G, C, D, K)
    rng = np.random.default_rng(1)
    x0 = rng.normal(size=4)
    u = rng.normal(size=41)  # u_MPC[-1], u_MPC[0..39]
    fine, _ = _fine_simulation(F, G, C, x0, u, K, hold)
    xa = np.concatenate([x0, [u[0]]])  # x~[0] = (x_s[0], u_MPC[-1])
    for k in range(40):
        np.testing.assert_allclose(xa[:4], fine[k], rtol=0, atol=1e-9 * max(1.0, np.abs(fine[k]).max()))
        np.testing.assert_allclose(Cm @ xa, C @ fine[k], atol=1e-9 * max(1.0, np.abs(fine[k]).max()))
        xa = Am @ xa + Bm[:, 0] * u[k + 1]
    np.testing.assert_allclose(xa[:4], fine[40], atol=1e-9 * max(1.0, np.abs(fine[40]).max()))


def test_exact_discretization_against_scipy():
    from scipy.signal import cont2discrete

    m = model()
    A, B, C, D = m.matrices()
    F, G = m.discretize(0.01)
    Fd, Gd, *_ = cont2discrete((A, B, C, D), 0.01, method="zoh")
    np.testing.assert_allclose(F, Fd, atol=1e-13)
    np.testing.assert_allclose(G, Gd, atol=1e-13)


def _mpc(solver="auto", weights=None, u_max=3.0):
    m = model()
    F, G = m.discretize(0.01)
    A, B, C, D = m.matrices()
    Am, Bm, Cm = lift_foh(F, G, C, D, 10)
    return HeadingMPC(Am, Bm, Cm, weights or TUNED.weights, u_max, solver)


def test_osqp_and_explicit_law_agree_when_no_bound_is_active():
    explicit, qp = _mpc("explicit"), _mpc("osqp")
    rng = np.random.default_rng(2)
    hp = explicit.hp
    checked = 0
    for _ in range(40):
        x = np.concatenate([rng.normal(scale=[0.3, 0.1, 0.1, 0.1]), rng.normal(scale=[0.1])])
        z = np.column_stack([x[0] + np.cumsum(rng.normal(scale=0.02, size=hp)), np.zeros(hp), np.zeros(hp)])
        U = explicit.explicit(x, z)
        if np.abs(U).max() >= explicit.u_max:
            continue
        checked += 1
        np.testing.assert_allclose(qp.solve(x, z).sequence, U, atol=1e-6 * max(1.0, np.abs(U).max()))
    assert checked >= 30


def test_bounds_are_respected_with_osqp_when_active():
    auto = _mpc("auto", u_max=0.02)
    x = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    z = np.column_stack([np.full(auto.hp, 1.0), np.zeros(auto.hp), np.zeros(auto.hp)])
    unconstrained = auto.explicit(x, z)
    assert np.abs(unconstrained).max() > 0.02
    sol = auto.solve(x, z)
    assert sol.solver == "osqp" and sol.active
    assert np.abs(sol.sequence).max() <= 0.02 + 1e-7
    # the bounded optimum costs more than the unconstrained one and less than its clipped copy
    def cost(U):
        return 0.5 * U @ auto.H @ U + auto.linear_term(x, z) @ U
    assert cost(unconstrained) <= cost(sol.sequence) <= cost(np.clip(unconstrained, -0.02, 0.02)) + 1e-12


def test_tuned_ramp_response_stays_in_the_template_without_over_or_undershoot():
    sc = RampScenario()
    res = simulate_scenario(model(), TUNED.weights, sc)
    psi, ideal = res["heading"], res["ideal"]
    tol = math.radians(0.05)  # stated tolerance on over/undershoot
    assert psi.max() <= sc.amplitude + tol  # no overshoot
    assert psi.min() >= -tol  # no undershoot (the non-minimum-phase dip the fixed eps_3 penalises)
    assert np.all(psi <= ideal + sc.template) and np.all(psi >= ideal - sc.template)  # inside the template
    assert res["cost"]["template"] == 0.0 and res["cost"]["undershoot"] == 0.0
    assert np.degrees(np.abs(res["yaw_rate"]).max()) <= 20.0
    assert abs(psi[-1] - sc.amplitude) < math.radians(0.1)  # it gets there


def test_undershoot_penalty_sign_is_fixed():
    sc = RampScenario()
    ref = sc.reference(np.arange(0, 2, 0.01))
    dip = ref.copy()
    dip[50:60] -= 0.01  # below psi_min = 0
    c = tuning_cost(dip, ref, sc, ref)
    assert c["undershoot"] > 0  # penalised (the printed min{psi - psi_min, 0} would make it negative, a reward)
    assert tuning_cost(ref, ref, sc, ref)["total"] == 0.0


def test_foh_lowers_the_angular_jerk_against_zoh():
    sc = RampScenario()
    foh = simulate_scenario(model(), TUNED.weights, sc, hold="foh")
    zoh = simulate_scenario(model(), TUNED.weights, sc, hold="zoh")
    jf = np.abs(np.diff(foh["yaw_acceleration"]) / 0.01).max()
    jz = np.abs(np.diff(zoh["yaw_acceleration"]) / 0.01).max()
    print(f"ramp scenario: max angular jerk FOH {jf:.4g}, ZOH {jz:.4g} rad/s^3, ratio {jf / jz:.3f}")
    assert jf < 0.5 * jz


def test_pso_finds_the_minimum_of_a_shifted_bowl():
    x, f = pso(lambda p: float(((p - np.array([0.3, -1.2])) ** 2).sum()), [-2, -2], [2, 2], 16, 40, seed=3)
    np.testing.assert_allclose(x, [0.3, -1.2], atol=1e-3)


def test_nmfc_at_rest_stays_still_and_bad_settings_are_named():
    n = HeadingNMFC(model(), weights=TUNED.weights, initial_heading=1.0)
    out = n.simulate(lambda t: np.full(np.shape(t), 1.0), 0.0, 300)
    assert np.allclose(out["heading"], 1.0, atol=1e-12) and np.allclose(out["feedforward"], 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="mu_r"):
        MpcWeights(mu_r=0.0)
    with pytest.raises(ValueError, match="h_u"):
        MpcWeights(hp=3, hu=5)
    with pytest.raises(ValueError, match="hold"):
        HeadingNMFC(model(), hold="spline")
    with pytest.raises(ValueError, match="varpi"):
        YawVirtualModel(0.1, 0.1, -1.0, 0.7)
    with pytest.raises(ValueError, match="integer"):
        CameraControlConfig.from_dict({"T_mpc": 0.105}).K
