"""PSO tuning of the heading MPC (thesis §5.3.5, (5.28)-(5.29)) on a ramp scenario (Fig. 5.5).

Scenario: the heading reference rests, ramps at ``rate`` up to ``amplitude`` and rests again. The ideal response is
the reference through the non-causal low-pass filter of :mod:`smoothing`; the template is ideal +- ``template``;
psi_max / psi_min are the largest / smallest reference values (over- and undershoot bounds). Cost:

    J = sum_l (psi_ideal - psi)^2 + eps_1 + eps_2 + eps_3,
    eps_1 = mu_template sum_l max{psi - tmpl_max, tmpl_min - psi, 0},
    eps_2 = mu_overshoot sum_l max{psi - psi_max, 0},
    eps_3 = mu_undershoot sum_l max{psi_min - psi, 0}   (the printed min{psi - psi_min, 0} rewards undershoot).

The PSO (hand-written, 30 lines: scipy has no particle swarm and the thesis names this method) searches the four
weights (mu_psi = 1 fixes the scale) in log10 space for each (h_p, h_u) of a grid and keeps the lowest cost.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cinecopter_ros.camera.mpc import MpcWeights
from cinecopter_ros.camera.nmfc import HeadingNMFC
from cinecopter_ros.camera.smoothing import DEFAULT_SIGMA, noncausal_lowpass
from cinecopter_ros.camera.virtual_model import YawVirtualModel


@dataclass(frozen=True)
class RampScenario:
    """Rest ``start`` s, ramp at ``rate`` (rad/s) to ``amplitude`` (rad), rest until ``duration`` s."""

    amplitude: float = math.radians(45.0)
    rate: float = math.radians(18.0)
    start: float = 1.0
    duration: float = 8.0
    template: float = math.radians(1.5)  # half-width of the template around the ideal response (rad)
    sigma: float = DEFAULT_SIGMA
    mu_template: float = 100.0
    mu_overshoot: float = 10.0
    mu_undershoot: float = 1000.0

    def reference(self, t):
        t = np.asarray(t, dtype=float)
        return np.clip((t - self.start) * self.rate, 0.0, self.amplitude) * np.sign(self.amplitude)

    def ideal(self, Ts: float):
        t = Ts * np.arange(int(round(self.duration / Ts)))
        return t, noncausal_lowpass(self.reference(t), Ts, self.sigma)


def tuning_cost(psi, ideal, scenario: RampScenario, reference) -> dict:
    """(5.28)-(5.29) with the undershoot sign fixed; returns the terms and the total."""
    psi, ideal, reference = (np.asarray(a, float) for a in (psi, ideal, reference))
    lo, hi = ideal - scenario.template, ideal + scenario.template
    psi_max, psi_min = reference.max(), reference.min()
    e1 = scenario.mu_template * np.maximum.reduce([psi - hi, lo - psi, np.zeros_like(psi)]).sum()
    e2 = scenario.mu_overshoot * np.maximum(psi - psi_max, 0.0).sum()
    e3 = scenario.mu_undershoot * np.maximum(psi_min - psi, 0.0).sum()
    se = float(((ideal - psi) ** 2).sum())
    return {"squared_error": se, "template": float(e1), "overshoot": float(e2), "undershoot": float(e3),
            "total": se + float(e1 + e2 + e3)}


def simulate_scenario(model: YawVirtualModel, weights: MpcWeights, scenario: RampScenario, Ts: float = 0.01,
                      K: int = 10, hold: str = "foh", u_max: float = 3.0, rate_reference: str = "zero",
                      initial_offset: float = 0.0) -> dict:
    nmfc = HeadingNMFC(model, Ts, K, weights, u_max=u_max, hold=hold, solver="explicit",
                       initial_heading=initial_offset, rate_reference=rate_reference)
    t, ideal = scenario.ideal(Ts)
    out = nmfc.simulate(scenario.reference, 0.0, t.size)
    out["ideal"], out["reference"] = ideal, scenario.reference(t)
    out["cost"] = tuning_cost(out["heading"], ideal, scenario, out["reference"])
    return out


def pso(cost, lower, upper, particles: int = 24, iterations: int = 30, seed: int = 0, inertia: float = 0.7,
        c_personal: float = 1.5, c_social: float = 1.5):
    """Minimise ``cost(x)`` over the box [lower, upper] by a global-best particle swarm (Kennedy & Eberhart)."""
    rng = np.random.default_rng(seed)
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    x = rng.uniform(lower, upper, (particles, lower.size))
    v = rng.uniform(-(upper - lower), upper - lower, x.shape) * 0.1
    f = np.array([cost(p) for p in x])
    best_x, best_f = x.copy(), f.copy()
    g = int(np.argmin(f))
    for _ in range(iterations):
        r1, r2 = rng.random(x.shape), rng.random(x.shape)
        v = inertia * v + c_personal * r1 * (best_x - x) + c_social * r2 * (best_x[g] - x)
        x = np.clip(x + v, lower, upper)
        f = np.array([cost(p) for p in x])
        better = f < best_f
        best_x[better], best_f[better] = x[better], f[better]
        g = int(np.argmin(best_f))
    return best_x[g], float(best_f[g])


def tune(model: YawVirtualModel, scenario: RampScenario | None = None, horizons=((10, 3), (10, 5), (15, 4), (20, 5)),
         particles: int = 24, iterations: int = 30, seed: int = 0, Ts: float = 0.01, K: int = 10,
         log=lambda *a: None) -> tuple[MpcWeights, dict]:
    """Best weights over the (h_p, h_u) grid; returns them and {(hp, hu): (cost, weights)} for the report."""
    scenario = scenario or RampScenario()
    # The cost (5.17) is invariant to scaling all four weights, so mu_psi = 1 fixes the scale and the swarm searches
    # log10 of mu_r, mu_rdot, mu_du; the upper bound 10 keeps the heading error the leading term (without it the
    # swarm can trade the heading for the rate reference and then never corrects a heading offset).
    lower, upper = np.full(3, -5.0), np.full(3, 1.0)
    table, best = {}, (math.inf, None)
    for hp, hu in horizons:
        def cost(p, hp=hp, hu=hu):
            w = MpcWeights(hp, hu, 1.0, *(10.0 ** p))
            return simulate_scenario(model, w, scenario, Ts, K)["cost"]["total"]

        p, f = pso(cost, lower, upper, particles, iterations, seed)
        w = MpcWeights(hp, hu, 1.0, *(float(v) for v in 10.0 ** p))
        table[(hp, hu)] = (f, w)
        log(f"h_p={hp:2d} h_u={hu:2d}: J_tuning={f:.6g}  {w.to_dict()}")
        if f < best[0]:
            best = (f, w)
    return best[1], table
