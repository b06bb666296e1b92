"""Dryden turbulence at low altitude (MIL-F-8785C §3.7; MIL-HDBK-1797 keeps the same low-altitude model).

Below 1000 ft the specification gives, with h the altitude in feet and W20 the wind speed at 20 ft:
    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2                                 (scale lengths, ft)
    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4          (intensities)
with W20 = 15, 30 and 45 kt for light, moderate and severe turbulence, and the Dryden forming filters
    H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u / V) s)
    H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v / V) s) / (1 + (L_v / V) s)^2, H_w alike with L_w
for a frozen field carried past the vehicle at the airspeed V. u is along the mean wind, v across it (both
horizontal), w vertical (the low-altitude model's axes).

[inferred] A camera drone hovers or flies slowly in the air mass, so the field is taken as carried at the mean wind
speed, at least `min_airspeed`, over a fixed altitude (the flight's, clamped to the model's 10-1000 ft): the filters
are then time-invariant. They are discretized (scipy.signal, bilinear) on the physics substep grid, driven by seeded
unit white noise, and scaled so that each component's variance is exactly sigma^2 (the discrete filter's impulse
response energy): the discretization changes the spectrum's shape near the Nyquist frequency only, never the
intensity. The samples are generated in blocks as time advances (a stationary start: the filters are run over ten
correlation times first), and read by linear interpolation, so the turbulence is a function of time only, like the
gusts of `sim.wind`.
"""
from __future__ import annotations

import math

import numpy as np

FT = 0.3048  # m
KNOT = 0.514444  # m/s
#: W20 (wind speed at 20 ft, kt) of each level, MIL-F-8785C Fig. 11 / MIL-HDBK-1797.
LEVELS = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
#: Altitude range of the low-altitude model (ft).
MIN_ALTITUDE_FT, MAX_ALTITUDE_FT = 10.0, 1000.0


def low_altitude_parameters(altitude_m: float, level: str) -> dict:
    """Scale lengths L_u, L_v, L_w (m) and intensities sigma_u, sigma_v, sigma_w (m/s) at an altitude (m)."""
    if level not in LEVELS:
        raise ValueError(f"turbulence: level must be one of {', '.join(LEVELS)} (or none), got {level!r}")
    if not math.isfinite(altitude_m):
        raise ValueError(f"turbulence: altitude must be finite, got {altitude_m!r}")
    h = min(max(altitude_m / FT, MIN_ALTITUDE_FT), MAX_ALTITUDE_FT)
    k = 0.177 + 0.000823 * h
    sigma_w = 0.1 * LEVELS[level] * KNOT
    sigma_uv = sigma_w / k**0.4
    L_uv = h / k**1.2 * FT
    return {"L_u": L_uv, "L_v": L_uv, "L_w": h * FT, "sigma_u": sigma_uv, "sigma_v": sigma_uv, "sigma_w": sigma_w}


def forming_filters(params: dict, airspeed: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Continuous (num, den) of H_u, H_v, H_w (Dryden, MIL-F-8785C), at airspeed V (m/s)."""
    V = float(airspeed)
    out = []
    for axis in ("u", "v", "w"):
        L, s = params[f"L_{axis}"], params[f"sigma_{axis}"]
        tau = L / V
        if axis == "u":
            out.append((np.array([s * math.sqrt(2 * L / (math.pi * V))]), np.array([tau, 1.0])))
        else:
            g = s * math.sqrt(L / (math.pi * V))
            out.append((np.array([g * math.sqrt(3.0) * tau, g]), np.array([tau * tau, 2 * tau, 1.0])))
    return out


class DrydenTurbulence:
    """Turbulence velocity (ENU, m/s) as a function of simulation time.

    Args:
        level: light, moderate or severe.
        altitude: flight altitude (m) the intensities and scale lengths are taken at.
        mean_wind: the mean wind (ENU, m/s): its horizontal direction is the u axis (East if none), its speed V.
        seed: the white noise's seed.
        dt: sample period (s), the physics substep.
        min_airspeed: lower bound of V (m/s): below it the frozen field would hardly move.
    """

    BLOCK = 4096  # samples generated at a time

    def __init__(self, level: str, altitude: float, mean_wind=(0.0, 0.0, 0.0), seed: int = 0, dt: float = 0.005,
                 min_airspeed: float = 2.0):
        self.level = level
        self.params = low_altitude_parameters(altitude, level)
        mean = np.asarray(mean_wind, dtype=float)
        self.airspeed = max(float(np.linalg.norm(mean)), float(min_airspeed))
        horizontal = math.hypot(mean[0], mean[1])
        ux, uy = (mean[0] / horizontal, mean[1] / horizontal) if horizontal > 1e-6 else (1.0, 0.0)
        self.axes = np.array([[ux, uy, 0.0], [-uy, ux, 0.0], [0.0, 0.0, 1.0]])  # rows: u, v, w in ENU
        if not dt > 0:
            raise ValueError(f"turbulence: sample period must be > 0, got {dt!r}")
        self.dt = float(dt)
        self._rng = np.random.default_rng([int(seed), 8785])  # its own stream: the gusts keep theirs
        from scipy import signal  # here: its import takes 0.6 s, which only a turbulent flight needs to pay

        self._lfilter = signal.lfilter
        self._filters, self._state = [], []
        warmup = 10.0 * max(self.params["L_u"], self.params["L_w"]) / self.airspeed
        n_warm = int(math.ceil(warmup / self.dt))
        for axis, (num, den) in zip("uvw", forming_filters(self.params, self.airspeed)):
            b, a, _ = signal.cont2discrete((num, den), self.dt, method="bilinear")
            b = np.atleast_1d(np.squeeze(b))
            # exact variance: scale by the impulse response energy of the discrete filter
            impulse = signal.lfilter(b, a, np.r_[1.0, np.zeros(n_warm)])
            b = b * (self.params[f"sigma_{axis}"] / math.sqrt(float(impulse @ impulse)))
            _, zf = signal.lfilter(b, a, self._rng.standard_normal(n_warm), zi=np.zeros(max(len(a), len(b)) - 1))
            self._filters.append((b, a))
            self._state.append(zf)
        self._samples = np.zeros((0, 3))  # (n, 3) u, v, w at k * dt
        self._extend()

    @property
    def sigmas(self) -> np.ndarray:
        return np.array([self.params["sigma_u"], self.params["sigma_v"], self.params["sigma_w"]])

    def _extend(self) -> None:
        block = np.empty((self.BLOCK, 3))
        noise = self._rng.standard_normal((3, self.BLOCK))
        for i, (b, a) in enumerate(self._filters):
            block[:, i], self._state[i] = self._lfilter(b, a, noise[i], zi=self._state[i])
        self._samples = np.vstack((self._samples, block))

    def __call__(self, t: float) -> np.ndarray:
        """Turbulence velocity (ENU, m/s) at sim time t >= 0 (s)."""
        if not (t >= 0.0) or not math.isfinite(t):
            raise ValueError(f"turbulence: time must be finite and >= 0, got {t!r}")
        x = t / self.dt
        k = int(x)
        while k + 1 >= len(self._samples):
            self._extend()
        f = x - k
        uvw = self._samples[k] * (1.0 - f) + self._samples[k + 1] * f
        return uvw @ self.axes
