"""Smooth test trajectories with analytic derivatives up to snap (for the closed-loop tests and the benchmark).

Not thesis material: a circle flown at constant speed after a smooth spin-up, and hover. The spin-up uses the
septic smoothstep S(u) = 35u^4 - 84u^5 + 70u^6 - 20u^7 on the angular speed, so position is C^4 from rest.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import Polynomial

from cinecopter_ros.sim.controller import FlatSetpoint

_S = Polynomial([0, 0, 0, 0, 35, -84, 70, -20])  # smoothstep on [0, 1]


class Circle:
    """Circle of radius r (m) at speed v (m/s) around `center` (ENU) after a spin-up of `ramp` s, counter-clockwise.

    `at(t)` returns (FlatSetpoint, heading, heading_rate, heading_acceleration) with the heading tangent to the path.
    """

    def __init__(self, center=(0.0, 0.0, 5.0), radius=4.0, speed=2.0, ramp=4.0):
        if radius <= 0 or speed <= 0 or ramp <= 0:
            raise ValueError("Circle: radius, speed and ramp must be > 0")
        self.c = np.asarray(center, dtype=float)
        self.r, self.W, self.T = float(radius), float(speed) / float(radius), float(ramp)
        # phi(t) = W T I(t/T) on the ramp, I = integral of S
        self._I = _S.integ()
        self._phi_T = self.W * self.T * self._I(1.0)

    def _phi(self, t):
        """phi and its derivatives 1..4."""
        if t < self.T:
            u = t / self.T
            W, T = self.W, self.T
            return (W * T * self._I(u), W * _S(u), W * _S.deriv(1)(u) / T, W * _S.deriv(2)(u) / T**2,
                    W * _S.deriv(3)(u) / T**3)
        return self._phi_T + self.W * (t - self.T), self.W, 0.0, 0.0, 0.0

    def at(self, t: float):
        f0, f1, f2, f3, f4 = self._phi(max(0.0, t))
        z = self.r * complex(math.cos(f0), math.sin(f0))
        i = 1j
        d1 = i * f1 * z
        d2 = (i * f2 - f1**2) * z
        d3 = (i * f3 - 3 * f1 * f2 - i * f1**3) * z
        d4 = (i * f4 - 4 * f1 * f3 - 3 * f2**2 - 6 * i * f1**2 * f2 + f1**4) * z

        def v3(c, zc=0.0):
            return np.array([c.real, c.imag, zc])

        sp = FlatSetpoint(self.c + v3(z), v3(d1), v3(d2), v3(d3), v3(d4))
        return sp, f0 + math.pi / 2, f1, f2

    def start_position(self):
        return self.at(0.0)[0].position
