"""Nominal Model Following Control of the heading (thesis §5.3.1, Fig. 5.1 and 5.3): MPC + FOH + oversampled model.

Every control period Ts the oversampled virtual model (5.23) advances one step under u_s[l]; every K = T_MPC / Ts
periods the MPC computes u_MPC[k] from x~[k] = (x_s[kK], u_MPC[k-1]) (pure NMFC: the virtual model's own state,
never the real drone's) and the preview of the heading reference at t + i T_MPC, i = 1..h_p. The causal FOH (5.22)
ramps u_s from u_MPC[k-1] to u_MPC[k] over the period. The output (psi, r, r_dot) is the reference of the physical
attitude controller, u_s the feedforward.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from cinecopter_ros.camera.mpc import HeadingMPC, MpcWeights, lift_foh, lift_zoh
from cinecopter_ros.camera.virtual_model import YawVirtualModel


@dataclass
class HeadingOutput:
    heading: float  # psi (rad, ENU, unwrapped)
    yaw_rate: float  # r (rad/s)
    yaw_acceleration: float  # r_dot (rad/s^2)
    feedforward: float  # u_s[l], the virtual model's input
    mpc_step: bool  # an MPC solve happened in this period
    solve_time: float  # s, 0 when no solve


class HeadingNMFC:
    """Args: the virtual model, Ts (control period), K (T_MPC = K Ts), weights, u_max, hold ("foh" or "zoh"),
    solver ("auto", "explicit", "osqp"), initial heading (rad)."""

    def __init__(self, model: YawVirtualModel, Ts: float = 0.01, K: int = 10, weights: MpcWeights | None = None,
                 u_max: float = 3.0, hold: str = "foh", solver: str = "auto", initial_heading: float = 0.0,
                 rate_reference: str = "zero", rate_limit: float = math.inf):
        if hold not in ("foh", "zoh"):
            raise ValueError(f"NMFC hold: must be foh or zoh, got {hold!r}")
        if rate_reference not in ("derivative", "zero"):
            raise ValueError(f"NMFC rate_reference: must be derivative or zero, got {rate_reference!r}")
        if int(K) != K or K < 1:
            raise ValueError(f"NMFC K = T_MPC / Ts must be a positive integer, got {K!r}")
        self.model, self.Ts, self.K, self.hold = model, float(Ts), int(K), hold
        self.T_mpc = self.Ts * self.K
        self.rate_reference = rate_reference
        if not rate_limit > 0:
            raise ValueError(f"NMFC rate_limit: must be > 0 rad/s, got {rate_limit!r}")
        self.rate_limit = float(rate_limit)
        A, B, C, D = model.matrices()
        self.C = C
        self.F, self.G = model.discretize(self.Ts)
        lift = lift_foh if hold == "foh" else lift_zoh
        Am, Bm, Cm = lift(self.F, self.G, C, D, self.K)
        self.mpc = HeadingMPC(Am, Bm, Cm, weights or MpcWeights(), u_max, solver)
        self.reset(initial_heading)

    @property
    def weights(self) -> MpcWeights:
        return self.mpc.weights

    def reset(self, heading: float = 0.0, state=None) -> None:
        """Rest at ``heading`` (or the given 4-state), no pending input."""
        self.x = np.array([heading, 0.0, 0.0, 0.0]) if state is None else np.asarray(state, float).copy()
        self.u_prev = 0.0  # u_MPC[k-1]
        self.u_now = 0.0  # u_MPC[k]
        self.i = 0  # position in the MPC period
        self.last_solution = None

    def preview(self, reference: Callable[[np.ndarray], np.ndarray], t: float) -> np.ndarray:
        """Stacked z_ref[k+i], i = 1..h_p: (psi_ref, r_ref, rdot_ref) at t + i T_MPC. ``zero`` (default, the
        thesis' "minimise r and r_dot", notes §3.11): r_ref = rdot_ref = 0; ``derivative``: central differences of
        the previewed heading (tracks ramps with less weight on psi, but then a heading offset decays slowly)."""
        hp = self.mpc.hp
        T = self.T_mpc
        times = t + T * np.arange(0, hp + 2)
        psi = np.asarray(reference(times), float)
        if math.isfinite(self.rate_limit):
            # (5.21) on the preview, from the virtual model's own heading: a jump of the reference (a jump of the
            # trajectory time, a re-plan) becomes a turn at the rate limit instead of a fast swing
            step = self.rate_limit * T
            psi[0] = self.x[0]
            for i in range(1, psi.size):
                psi[i] = psi[i - 1] + min(step, max(-step, psi[i] - psi[i - 1]))
        z = np.zeros((hp, 3))
        z[:, 0] = psi[1:hp + 1]
        if self.rate_reference == "derivative":
            z[:, 1] = (psi[2:hp + 2] - psi[0:hp]) / (2 * T)
            z[:, 2] = (psi[2:hp + 2] - 2 * psi[1:hp + 1] + psi[0:hp]) / (T * T)
        return z

    def step(self, reference: Callable[[np.ndarray], np.ndarray], t: float) -> HeadingOutput:
        """One control period at time t (start of the period): output z_s[l] and feedforward u_s[l]; then advance."""
        solve_time, mpc_step = 0.0, False
        if self.i == 0:
            x_aug = np.concatenate([self.x, [self.u_now]])
            sol = self.mpc.solve(x_aug, self.preview(reference, t))
            self.u_prev, self.u_now = self.u_now, sol.u
            self.last_solution = sol
            solve_time, mpc_step = sol.solve_time, True
        if self.hold == "foh":
            u = (1.0 - self.i / self.K) * self.u_prev + (self.i / self.K) * self.u_now  # (5.22)
        else:
            u = self.u_now
        z = self.C @ self.x
        out = HeadingOutput(float(z[0]), float(z[1]), float(z[2]), float(u), mpc_step, solve_time)
        self.x = self.F @ self.x + self.G[:, 0] * u
        self.i = (self.i + 1) % self.K
        if not np.all(np.isfinite(self.x)):  # cannot happen with finite references; never swing: stop still
            self.reset(out.heading if math.isfinite(out.heading) else 0.0)
        return out

    def simulate(self, reference: Callable[[np.ndarray], np.ndarray], t0: float, steps: int) -> dict:
        """Run ``steps`` periods from t0; arrays of the outputs (for tests, tuning and benchmarks)."""
        keys = ("heading", "yaw_rate", "yaw_acceleration", "feedforward", "solve_time")
        out = {k: np.zeros(steps) for k in keys}
        out["mpc_step"] = np.zeros(steps, bool)
        for l in range(steps):
            o = self.step(reference, t0 + l * self.Ts)
            for k in keys:
                out[k][l] = getattr(o, k)
            out["mpc_step"][l] = o.mpc_step
        out["t"] = t0 + self.Ts * np.arange(steps)
        return out
