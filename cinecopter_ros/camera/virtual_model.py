"""Yaw virtual model of the NMFC (thesis §5.3.2, (5.13)-(5.15)) and its identification on the simulator model.

State x = (psi, r, v_r, v_r_dot), input u = v_r,ref (the decoupled yaw action reference, normalised by J_z so that it
is an angular acceleration, rad/s^2), output z = (psi, r, r_dot) (5.14):

    A = [[0, 1, 0, 0], [0, -c_r, 1, tau_r], [0, 0, 0, 1], [0, 0, -w^2, -2 xi w]],  B = (0, 0, 0, w^2)^T,
    C = [[1, 0, 0, 0], [0, 1, 0, 0], [0, -c_r, 1, tau_r]],  D = 0_{3x1} (the printed 0_{4x1} is a misprint).

c_r (1/s) is the rotational drag over J_z, tau_r (s) the yaw zero of the propeller inertia (2.98)-(2.99)
(r_dot = -c_r r + v_r + tau_r v_r_dot), and (w, xi) the second-order ESC model (2.92). ENU heading (a rotation
about +z up); the model is the same in NED with psi and r negated, so no frame conversion is needed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg


@dataclass(frozen=True)
class YawVirtualModel:
    """Parameters of (5.15): c_r (1/s), tau_r (s), varpi (rad/s), xi (-)."""

    c_r: float
    tau_r: float
    varpi: float
    xi: float

    def __post_init__(self):
        for name in ("c_r", "tau_r", "varpi", "xi"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0 or (name in ("varpi", "xi") and v <= 0):
                raise ValueError(f"yaw virtual model: {name} must be a finite number "
                                 f"{'> 0' if name in ('varpi', 'xi') else '>= 0'}, got {v!r}")

    @property
    def n(self) -> int:
        return 4

    def matrices(self):
        """(A, B, C, D) of (5.15)."""
        c, t, w, xi = self.c_r, self.tau_r, self.varpi, self.xi
        A = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, -c, 1.0, t], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -w * w, -2 * xi * w]])
        B = np.array([[0.0], [0.0], [0.0], [w * w]])
        C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, -c, 1.0, t]])
        D = np.zeros((3, 1))
        return A, B, C, D

    def discretize(self, Ts: float):
        """ZOH discretisation (5.23) at the control period: F = e^{A Ts}, G = int_0^Ts e^{A s} ds B.

        Computed with one matrix exponential of the augmented matrix [[A, B], [0, 0]] (Van Loan), exact.
        """
        if not Ts > 0:
            raise ValueError(f"control period must be > 0, got {Ts!r}")
        A, B, _, _ = self.matrices()
        n = A.shape[0]
        M = np.zeros((n + 1, n + 1))
        M[:n, :n], M[:n, n:] = A, B
        E = scipy.linalg.expm(M * Ts)
        return E[:n, :n], E[:n, n:]

    def to_dict(self) -> dict:
        return {"c_r": self.c_r, "tau_r": self.tau_r, "varpi": self.varpi, "xi": self.xi}


def identify_yaw_model(params) -> YawVirtualModel:
    """Yaw virtual model of a simulated airframe (``cinecopter_ros.sim.params.QuadrotorParams``).

    From the linear model at hover (§2.6, ``sim.linearization``): with the decoupled inputs of the mix matrix
    B_{v->w} (2.88), the yaw row reads J_z r_dot = -c_r r + v_r + tau_r v_r_dot, tau_r = (B_{wdot->u} B_{v->w})_{r,r}
    (2.98)/(2.104b); c_r is the rotational drag c_r/J_z; the ESC parameters are the motor model's (2.92).
    """
    from cinecopter_ros.sim.linearization import decoupled_actions

    _, M1 = decoupled_actions(params)
    Jz = float(np.asarray(params.inertia, dtype=float)[2])
    c_r = float(np.asarray(params.drag_rotational, dtype=float)[2]) / Jz
    tau_r = float(M1[5, 3])  # reaction torque per unit rate of yaw action: the zero (1 + tau_r s)
    return YawVirtualModel(c_r=c_r, tau_r=max(tau_r, 0.0), varpi=float(params.motor_natural_frequency),
                           xi=float(params.motor_damping))


def identify_from_profile(profile) -> YawVirtualModel:
    """:func:`identify_yaw_model` on the physics file of a drone profile (``DroneProfile.physical``)."""
    from cinecopter_ros.sim.params import QuadrotorParams

    if not profile.physical:
        raise ValueError(f"drone profile {profile.name!r}: no physics file to identify the yaw virtual model from")
    return identify_yaw_model(QuadrotorParams.from_dict(profile.physical))
