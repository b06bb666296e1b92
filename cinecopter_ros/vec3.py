"""3-vector helpers for the per-step loops (simulator, autopilot, fusion).

Hand-written because ``np.cross`` on two 3-vectors costs ~40 µs (axis normalisation and moveaxis on every call),
which made it the largest single cost of a simulated 10 ms period; this is ~1.5 µs.
"""
from __future__ import annotations

import numpy as np


def cross3(a, b) -> np.ndarray:
    """a × b for two 3-vectors."""
    a0, a1, a2 = a[0], a[1], a[2]
    b0, b1, b2 = b[0], b[1], b[2]
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def all_finite(v) -> bool:
    """Every entry finite (the ndarray method: np.all's Python wrapper costs more than the test)."""
    return bool(np.isfinite(v).all())
