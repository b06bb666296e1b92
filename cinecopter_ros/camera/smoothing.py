"""Non-causal low-pass filter of the camera references, undersampled with a first-order hold (thesis §5.3.4).

Pitch, roll and zoom have no dynamics (virtual gimbal); their references are smoothed by a zero-phase low-pass
filter evaluated only on the T_MPC grid, then interpolated affinely (FOH) at the control period. The filter is a
normalised Gaussian kernel (scipy.ndimage.gaussian_filter1d, ends held): positive with unit DC gain, so it cannot
overshoot a monotone reference and it never raises the largest rate of its input. Its derivative (the kernel's
derivative) gives the smoothed rate on the same grid. The same filter is the "ideal response" of the MPC tuning
(5.28). The thesis gives no filter type or cut-off (notes §6.2 item 11): sigma = 0.3 s gives a ~0.8 s step response.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import gaussian_filter1d

DEFAULT_SIGMA = 0.3  # s


def noncausal_lowpass(values, period: float, sigma: float = DEFAULT_SIGMA, order: int = 0) -> np.ndarray:
    """Zero-phase Gaussian low-pass of a uniformly sampled signal (``order`` 1: its time derivative)."""
    x = np.asarray(values, dtype=float)
    if sigma <= 0 or x.size < 2:
        return x.copy() if order == 0 else np.gradient(x, period) if x.size > 1 else np.zeros_like(x)
    y = gaussian_filter1d(x, sigma / period, order=order, mode="nearest", truncate=4.0)
    return y / period**order


class UndersampledSmoother:
    """Smoothed reference on the coarse grid t0 + k T_MPC, read back at any time by FOH (linear interpolation)."""

    def __init__(self, times, values, T_mpc: float = 0.1, sigma: float = DEFAULT_SIGMA):
        times = np.asarray(times, dtype=float)
        values = np.asarray(values, dtype=float)
        if times.ndim != 1 or times.shape != values.shape or times.size == 0:
            raise ValueError("UndersampledSmoother: times and values must be 1-D arrays of the same length")
        if not np.all(np.isfinite(values)):
            raise ValueError("UndersampledSmoother: values must be finite (hold undefined references first)")
        self.T = float(T_mpc)
        pad = 4.0 * sigma  # the kernel reaches 4 sigma: hold the ends that far so the edges are at rest
        n = int(np.ceil((times[-1] - times[0] + 2 * pad) / self.T)) + 1
        self.grid = times[0] - pad + self.T * np.arange(n)
        coarse = np.interp(self.grid, times, values)  # reference evaluated on the T_MPC grid only
        self.values = noncausal_lowpass(coarse, self.T, sigma)
        self.rates = noncausal_lowpass(coarse, self.T, sigma, order=1)

    def __call__(self, t):
        return np.interp(t, self.grid, self.values)

    def rate(self, t):
        return np.interp(t, self.grid, self.rates)
