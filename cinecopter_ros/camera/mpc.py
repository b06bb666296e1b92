"""Undersampled heading MPC of the NMFC (thesis §5.3.3-5.3.4): FOH lifted prediction model and the condensed QP.

Prediction model (5.24)-(5.27): the MPC runs at T_MPC = K Ts; its output u_MPC[k] is interpolated by the causal
first-order hold (5.22) u_s[kK+i] = (1 - i/K) u_MPC[k-1] + (i/K) u_MPC[k] and applied, held over each Ts, to the
oversampled model (F, G) (5.23). Lifting one MPC period gives the augmented state x~[k] = (x_s[kK], u_MPC[k-1]):

    A_MPC = [[F^K, sum_i (1 - i/K) F^{K-1-i} G], [0, 0]],  B_MPC = [[sum_i (i/K) F^{K-1-i} G], [I]],  C_MPC = [C, D].

The ZOH alternative the thesis rejected (u_s = u_MPC[k] over the period) is ``lift_zoh`` (for comparisons).

Cost (5.17)-(5.18), with the standard alignment z^ref[k+i] vs z^[k+i|k] (the printed index shift k+i-1 compares
z[k|k], which no decision variable changes; notes §6.2 item 5): J = sum_{i=1}^{h_p} ||z_ref[k+i] - z^[k+i|k]||^2_Q
+ sum_{i=0}^{h_u-1} mu_du (u[k+i] - u[k+i-1])^2, Q = diag(mu_psi, mu_r, mu_rdot), inputs blocked after h_u
(u[k+j] = u[k+h_u-1]), hard bound |u| <= u_max (5.19). Condensed: U* = argmin 1/2 U'HU + f'U with
f = F_x x~ + F_r Z_ref. Two solvers, same problem:
- the explicit condensed law U* = -H^{-1} f, exact whenever no bound is active (checked on the whole U*);
- OSQP (warm-started, H factorised once, only q and the bounds change between steps) otherwise.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse


def lift_foh(F, G, C, D, K: int):
    """(A_MPC, B_MPC, C_MPC) of (5.27) for the FOH (5.22) over K steps of the oversampled model (F, G)."""
    if int(K) != K or K < 1:
        raise ValueError(f"undersampling factor K must be a positive integer, got {K!r}")
    K = int(K)
    F, G = np.asarray(F, float), np.asarray(G, float).reshape(F.shape[0], -1)
    n, p = G.shape
    powers = [np.eye(n)]
    for _ in range(K):
        powers.append(F @ powers[-1])
    S_prev = sum((1.0 - i / K) * powers[K - 1 - i] @ G for i in range(K))
    S_next = sum((i / K) * powers[K - 1 - i] @ G for i in range(K))
    A = np.zeros((n + p, n + p))
    A[:n, :n], A[:n, n:] = powers[K], S_prev
    B = np.vstack([S_next, np.eye(p)])
    Cm = np.hstack([np.asarray(C, float), np.asarray(D, float).reshape(C.shape[0], p)])
    return A, B, Cm


def lift_zoh(F, G, C, D, K: int):
    """ZOH undersampling (rejected by the thesis, §5.3.4) in the same augmented form: u_s = u_MPC[k] on period k."""
    K = int(K)
    F, G = np.asarray(F, float), np.asarray(G, float).reshape(F.shape[0], -1)
    n, p = G.shape
    powers = [np.eye(n)]
    for _ in range(K):
        powers.append(F @ powers[-1])
    A = np.zeros((n + p, n + p))
    A[:n, :n] = powers[K]
    B = np.vstack([sum(powers[K - 1 - i] @ G for i in range(K)), np.eye(p)])
    Cm = np.hstack([np.asarray(C, float), np.asarray(D, float).reshape(C.shape[0], p)])
    return A, B, Cm


@dataclass(frozen=True)
class MpcWeights:
    """h_p, h_u and the strictly positive weights mu_psi, mu_r, mu_rdot, mu_du of (5.17)-(5.18)."""

    hp: int = 10
    hu: int = 4
    mu_psi: float = 1.0
    mu_r: float = 0.1
    mu_rdot: float = 0.01
    mu_du: float = 0.01

    def __post_init__(self):
        if int(self.hp) != self.hp or int(self.hu) != self.hu or not (1 <= self.hu <= self.hp):
            raise ValueError(f"MPC horizons: need integers 1 <= h_u <= h_p, got h_p={self.hp!r}, h_u={self.hu!r}")
        for name in ("mu_psi", "mu_r", "mu_rdot", "mu_du"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"MPC weight {name}: must be a finite number > 0 (thesis (5.18)), got {v!r}")

    @classmethod
    def from_dict(cls, d: dict) -> "MpcWeights":
        known = {"hp", "hu", "mu_psi", "mu_r", "mu_rdot", "mu_du"}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"MPC weights: unknown keys {sorted(unknown)} (known: {sorted(known)})")
        kw = {k: (int(v) if k in ("hp", "hu") else float(v)) for k, v in d.items()}
        return cls(**kw)

    def to_dict(self) -> dict:
        return {"hp": int(self.hp), "hu": int(self.hu), "mu_psi": float(self.mu_psi), "mu_r": float(self.mu_r),
                "mu_rdot": float(self.mu_rdot), "mu_du": float(self.mu_du)}


@dataclass
class MpcSolution:
    u: float  # u_MPC[k], applied (receding horizon)
    sequence: np.ndarray  # U* (h_u,)
    solver: str  # "explicit" or "osqp"
    active: bool  # a bound was active
    solve_time: float  # s (wall clock)


@dataclass
class HeadingMPC:
    """Condensed MPC on the augmented model (A, B, C) of :func:`lift_foh` (or :func:`lift_zoh`)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    weights: MpcWeights = field(default_factory=MpcWeights)
    u_max: float = 3.0
    solver: str = "auto"  # "auto" (explicit when no bound is active, else OSQP), "explicit", "osqp"

    def __post_init__(self):
        if self.solver not in ("auto", "explicit", "osqp"):
            raise ValueError(f"MPC solver: must be auto, explicit or osqp, got {self.solver!r}")
        if not (np.isfinite(self.u_max) and self.u_max > 0):
            raise ValueError(f"MPC u_max: must be a finite number > 0, got {self.u_max!r}")
        w = self.weights
        hp, hu = int(w.hp), int(w.hu)
        A, B, C = (np.asarray(m, float) for m in (self.A, self.B, self.C))
        nx, m = A.shape[0], C.shape[0]
        # prediction z^[k+i|k] = C A^i x~ + sum_j C A^{i-1-j} B u[k+min(j, hu-1)], i = 1..hp
        Phi = np.zeros((hp * m, nx))
        Gam = np.zeros((hp * m, hu))
        Ai = np.eye(nx)
        blocks = [C @ np.linalg.matrix_power(A, i) @ B for i in range(hp)]  # C A^i B
        for i in range(1, hp + 1):
            Ai = A @ Ai
            Phi[(i - 1) * m:i * m] = C @ Ai
            for j in range(i):
                Gam[(i - 1) * m:i * m, min(j, hu - 1)] += blocks[i - 1 - j][:, 0]
        Q = np.kron(np.eye(hp), np.diag([w.mu_psi, w.mu_r, w.mu_rdot]))
        Dd = np.eye(hu) - np.eye(hu, k=-1)  # Delta U = Dd U - e1 u[k-1]
        e1 = np.zeros(hu)
        e1[0] = 1.0
        H = Gam.T @ Q @ Gam + w.mu_du * Dd.T @ Dd
        self.H = 0.5 * (H + H.T)
        self.Fx = Gam.T @ Q @ Phi  # f = Fx x~ - Fr Z_ref - mu_du Dd' e1 u_prev
        self.Fr = Gam.T @ Q
        self.Fu = w.mu_du * Dd.T @ e1
        self.u_index = nx - 1  # u[k-1] is the last state of x~
        self.Fx = self.Fx.copy()
        self.Fx[:, self.u_index] -= self.Fu  # fold the Delta-u term into the state gain
        self.chol = scipy.linalg.cho_factor(self.H)
        Hinv = scipy.linalg.cho_solve(self.chol, np.eye(hu))
        #: explicit condensed law: U* = -Kx x~ + Kr Z_ref (Z_ref stacked (psi, r, rdot) for i = 1..hp)
        self.Kx = Hinv @ self.Fx
        self.Kr = Hinv @ self.Fr
        self.hp, self.hu, self.m = hp, hu, m
        self._osqp = None
        self._warm = None
        self.stats = {"explicit": 0, "osqp": 0}

    # ------------------------------------------------------------------------------------------------ solvers
    def linear_term(self, x_aug, z_ref) -> np.ndarray:
        return self.Fx @ np.asarray(x_aug, float) - self.Fr @ np.asarray(z_ref, float).reshape(-1)

    def explicit(self, x_aug, z_ref) -> np.ndarray:
        """Unconstrained minimiser -H^{-1} f (the condensed law; a gain product, no iteration)."""
        return self.Kr @ np.asarray(z_ref, float).reshape(-1) - self.Kx @ np.asarray(x_aug, float)

    def _setup_osqp(self):
        import osqp

        P = scipy.sparse.csc_matrix(np.triu(self.H))
        Acon = scipy.sparse.identity(self.hu, format="csc")
        lim = np.full(self.hu, self.u_max)
        solver = osqp.OSQP()
        solver.setup(P=P, q=np.zeros(self.hu), A=Acon, l=-lim, u=lim, verbose=False, warm_starting=True,
                     eps_abs=1e-10, eps_rel=1e-10, polishing=False, max_iter=10000)
        self._osqp = solver

    def solve_osqp(self, x_aug, z_ref) -> np.ndarray:
        """The bounded QP by OSQP, warm-started from the previous solution (shifted)."""
        if self._osqp is None:
            self._setup_osqp()
        q = self.linear_term(x_aug, z_ref)
        self._osqp.update(q=q)
        if self._warm is not None:
            self._osqp.warm_start(x=self._warm)
        res = self._osqp.solve(raise_error=False)
        x = res.x
        if x is None or not np.all(np.isfinite(x)):
            raise RuntimeError(f"OSQP failed on the heading QP ({res.info.status})")
        self._warm = np.concatenate([x[1:], x[-1:]])
        return np.asarray(x, float)

    def solve(self, x_aug, z_ref) -> MpcSolution:
        t0 = time.perf_counter()
        if self.solver == "osqp":
            U, name = self.solve_osqp(x_aug, z_ref), "osqp"
        else:
            U = self.explicit(x_aug, z_ref)
            name = "explicit"
            if self.solver == "auto" and np.any(np.abs(U) > self.u_max):
                U, name = self.solve_osqp(x_aug, z_ref), "osqp"
            elif self.solver == "explicit":
                U = np.clip(U, -self.u_max, self.u_max)
        active = bool(np.any(np.abs(U) >= self.u_max * (1 - 1e-9)))
        self.stats[name] += 1
        return MpcSolution(float(U[0]), U, name, active, time.perf_counter() - t0)
