"""3-vector helpers for the per-step loops (simulator, autopilot, fusion).

Hand-written because ``np.cross`` on two 3-vectors costs ~40 µs (axis normalisation and moveaxis on every call),
which made it the largest single cost of a simulated 10 ms period; this is ~1.5 µs.
"""
from __future__ import annotations

import math

import numpy as np


def cross3(a, b) -> np.ndarray:
    """a × b for two 3-vectors."""
    a0, a1, a2 = a[0], a[1], a[2]
    b0, b1, b2 = b[0], b[1], b[2]
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def all_finite(v) -> bool:
    """Every entry finite. Small arrays (the per-step vectors and matrices) go through math.isfinite on a list:
    0.4 µs against 1.2 µs for the ufunc and its reduction, sixteen times per simulated period."""
    a = v if isinstance(v, np.ndarray) else np.asarray(v, dtype=float)
    if a.size > 32:
        return bool(np.isfinite(a).all())
    return all(map(math.isfinite, a.ravel().tolist()))
