"""Initial TOF vectors of the upper-level SQP (thesis §3.7.2, Table 3.1)."""
from __future__ import annotations

import numpy as np


def arbitrary(lengths, speeds, a_max: float, value: float = 5.0) -> np.ndarray:
    """(3.53): Δt_i = cst."""
    return np.full(len(lengths), float(value))


def constant_speed(lengths, speeds, a_max: float) -> np.ndarray:
    """(3.54): Δt_i = ‖w_i − w_{i−1}‖ / ν_i (underestimates: no acceleration or braking)."""
    return np.asarray(lengths, dtype=float) / np.asarray(speeds, dtype=float)


def bang_off_bang(lengths, speeds, a_max: float) -> np.ndarray:
    """(3.55): rest-to-rest trapezoidal speed with acceleration ±a_max (overestimates: stops at every waypoint)."""
    d = np.asarray(lengths, dtype=float)
    nu = np.asarray(speeds, dtype=float)
    return np.where(nu ** 2 / a_max > d, 2.0 * np.sqrt(d / a_max), d / nu + nu / a_max)


INITIALIZERS = {"arbitrary": arbitrary, "constant_speed": constant_speed, "bob": bang_off_bang}


def initial_durations(method: str, lengths, speeds, a_max: float, arbitrary_value: float = 5.0) -> np.ndarray:
    if method not in INITIALIZERS:
        raise ValueError(f"initialization must be one of {sorted(INITIALIZERS)}, got {method!r}")
    if method == "arbitrary":
        return arbitrary(lengths, speeds, a_max, arbitrary_value)
    return INITIALIZERS[method](lengths, speeds, a_max)
