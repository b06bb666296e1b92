"""Linear model at hover (thesis §2.6) two ways: numerical Jacobian of the nonlinear model, and the analytic matrices.

Both are written in the thesis' coordinates so that they can be compared entry by entry: state
(X, dw, dw_dot) in R^17 with X = (u, v, w, phi, theta, psi, p, q, r) (body FRD velocities, ZYX Euler angles of the
NED attitude, FRD body rates), dw = rotor speed increments (2.80), dw_dot their derivatives; input dw_ref (2.92).
The analytic form is (2.85)-(2.87) + (2.92) in rotor coordinates (the reduced model (2.116)-(2.117) before the change
to decoupled inputs), with B_{w->u}, B_{wdot->u} from (2.85b).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.spatial.transform import Rotation

from cinecopter_ros.frames import R_FRD_FLU, R_NED_ENU
from cinecopter_ros.sim.params import G, QuadrotorParams
from cinecopter_ros.sim.quadrotor import STATE_SIZE, Quadrotor, matrix_to_quat

N_X = 17
N_U = 4


def _euler_rates(phi, theta, om):
    """(2.18): ZYX Euler-angle rates from FRD body rates."""
    sp, cp, tt, ct = np.sin(phi), np.cos(phi), np.tan(theta), np.cos(theta)
    E = np.array([[1, sp * tt, cp * tt], [0, cp, -sp], [0, sp / ct, cp / ct]])
    return E @ om


def numerical_jacobian(model: Quadrotor, h: float = 1e-6):
    """(A, B) of the nonlinear model at hover (psi = 0, NED) by central differences, thesis coordinates."""
    def f(xt, ut):
        return _thesis_f(model, xt, ut)

    x0, u0 = np.zeros(N_X), np.zeros(N_U)
    A = np.zeros((N_X, N_X))
    B = np.zeros((N_X, N_U))
    wh = model.params.hover_speed()
    for i in range(N_X):
        d = h * (wh if i >= 9 else 1.0)
        e = np.zeros(N_X)
        e[i] = d
        A[:, i] = (f(x0 + e, u0) - f(x0 - e, u0)) / (2 * d)
    for j in range(N_U):
        d = h * wh
        e = np.zeros(N_U)
        e[j] = d
        B[:, j] = (f(x0, u0 + e) - f(x0, u0 - e)) / (2 * d)
    return A, B


def _thesis_f(model: Quadrotor, xt, dw_ref):
    """Derivative of the nonlinear model expressed in the thesis' 17 coordinates (module docstring)."""
    p = model.params
    wh = p.hover_speed()
    u, ang, om_frd = xt[0:3], xt[3:6], xt[6:9]
    R_ned = Rotation.from_euler("ZYX", [ang[2], ang[1], ang[0]]).as_matrix()
    x = np.zeros(STATE_SIZE)
    x[3:6] = R_NED_ENU @ (R_ned @ u)
    x[6:10] = matrix_to_quat(R_NED_ENU @ R_ned @ R_FRD_FLU)
    x[10:13] = R_FRD_FLU @ om_frd
    x[13:17] = wh + xt[9:13]
    x[17:21] = xt[13:17]
    f = model.derivative(x, wh + dw_ref, np.zeros(3))
    acc_ned = R_NED_ENU @ f[3:6]
    out = np.empty(N_X)
    out[0:3] = R_ned.T @ acc_ned - np.cross(om_frd, u)
    out[3:6] = _euler_rates(ang[0], ang[1], om_frd)
    out[6:9] = R_FRD_FLU @ f[10:13]
    out[9:13] = f[13:17]
    out[13:17] = f[17:21]
    return out


def thesis_rotor_matrices(params: QuadrotorParams):
    """B_{w->u} and B_{wdot->u} of (2.85b) from the thesis poses (psi_i, theta_i, l_i) and slopes a_i, b_i (2.82b).

    a_i is signed so that every rotor lifts (2.96): a_i = +a when z_Pi points up (-z_D), -a otherwise.
    """
    wh = params.hover_speed()
    a = 2.0 * params.k_thrust * wh
    b = 2.0 * params.k_torque * wh
    psi, th = params.psi_i, params.theta_i
    pos = params.positions @ R_FRD_FLU.T  # back to FRD
    sgn = np.where(np.cos(th) < 0, 1.0, -1.0)
    Bw = np.zeros((6, 4))
    Bd = np.zeros((6, 4))
    for i in range(4):
        ai, bi = sgn[i] * a, b
        st, ct, sp, cp = np.sin(th[i]), np.cos(th[i]), np.sin(psi[i]), np.cos(psi[i])
        lx, ly, lz = pos[i]
        Bw[:, i] = [ai * st * cp, ai * st * sp, ai * ct,
                    -bi * st * cp + ai * (ly * ct - lz * st * sp),
                    -bi * st * sp + ai * (lz * st * cp - lx * ct),
                    -bi * ct + ai * st * (lx * sp - ly * cp)]
        Bd[:, i] = [0, 0, 0, -params.rotor_inertia * st * cp, -params.rotor_inertia * st * sp,
                    -params.rotor_inertia * ct]
    return Bw, Bd


def analytic_linear_model(params: QuadrotorParams):
    """(A, B) of (2.87) + (2.92) in rotor coordinates, thesis state order (module docstring)."""
    m = params.mass
    J = np.asarray(params.inertia, dtype=float)
    ct = np.asarray(params.drag_translational, dtype=float)
    cr = np.asarray(params.drag_rotational, dtype=float)
    Bw, Bd = thesis_rotor_matrices(params)
    wn, xi = params.motor_natural_frequency, params.motor_damping
    A = np.zeros((N_X, N_X))
    A[0:3, 0:3] = -np.diag(ct) / m  # C_trans (2.113)
    A[0, 4] = -G  # -g theta
    A[1, 3] = G  # +g phi
    A[3:6, 6:9] = np.eye(3)  # Euler rates ~ (p, q, r) near hover
    A[6:9, 6:9] = -np.diag(cr / J)  # C_rot
    A[0:3, 9:13] = Bw[0:3] / m
    A[0:3, 13:17] = Bd[0:3] / m
    A[6:9, 9:13] = Bw[3:6] / J[:, None]
    A[6:9, 13:17] = Bd[3:6] / J[:, None]
    A[9:13, 13:17] = np.eye(4)  # (2.107)
    A[13:17, 9:13] = -wn**2 * np.eye(4)
    A[13:17, 13:17] = -2 * xi * wn * np.eye(4)
    B = np.zeros((N_X, N_U))
    B[13:17] = wn**2 * np.eye(4)
    return A, B


def mix_matrix(params: QuadrotorParams) -> np.ndarray:
    """B_{v->w} = (B_{w->v})^{-1} (2.88)-(2.90): decoupled inputs (v_w, v_p, v_q, v_r) -> rotor increments."""
    Bw, _ = thesis_rotor_matrices(params)
    return np.linalg.inv(Bw[2:6])


def decoupled_actions(params: QuadrotorParams):
    """(M0, M1) = (B_{w->u} B_{v->w}, B_{wdot->u} B_{v->w}) of (2.91)/(2.98)/(2.104a)."""
    Bw, Bd = thesis_rotor_matrices(params)
    Bvw = np.linalg.inv(Bw[2:6])
    return Bw @ Bvw, Bd @ Bvw


def siso_zeros(A, B, C, D=0.0) -> np.ndarray:
    """Invariant zeros of a SISO state-space system: finite generalized eigenvalues of the Rosenbrock pencil.

    They include the input/output decoupling zeros (modes that do not reach the output), which near hover are
    all at s <= 0; a zero with a positive real part is a genuine non-minimum-phase zero.
    """
    n = A.shape[0]
    M = np.block([[A, B.reshape(n, 1)], [np.asarray(C, dtype=float).reshape(1, n), np.array([[float(D)]])]])
    N = np.zeros_like(M)
    N[:n, :n] = np.eye(n)
    ev = scipy.linalg.eigvals(M, N)
    return ev[np.isfinite(ev)]


def attitude_zeros(params: QuadrotorParams, axis: str, A=None, B=None) -> np.ndarray:
    """Zeros of the transfer from the decoupled torque input v_p ('roll') or v_q ('pitch') to phi / theta.

    Uses the linear model (A, B) (default: numerical Jacobian of the nonlinear model) with the rotor references
    driven through the mix matrix B_{v->w}.
    """
    if A is None or B is None:
        A, B = numerical_jacobian(Quadrotor(params))
    col = {"roll": 1, "pitch": 2}[axis]
    Bv = B @ mix_matrix(params)[:, col]
    C = np.zeros(N_X)
    C[3 if axis == "roll" else 4] = 1.0
    return siso_zeros(A, Bv, C)
