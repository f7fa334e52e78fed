"""The instantaneous flow rate Q(t) = dM/dt of a scale record.

The record is resampled on a uniform grid (linear interpolation; a log's sampling is rarely
regular) and differentiated with a Savitzky–Golay filter (:func:`scipy.signal.savgol_filter`,
``deriv=1``): a local least-squares polynomial of order ``polyorder`` over a sliding window of
``smooth_s`` seconds, whose derivative at the centre is Q. Spikes (grains hitting the pan, a
reading of zero) are removed beforehand by :func:`despike`, a running-median test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter
from scipy.signal import savgol_coeffs, savgol_filter

from ..errors import ParameterError

#: robust standard deviation of a Gaussian sample from its median absolute deviation
MAD_TO_SIGMA = 1.482602218505602

#: finest mass difference a record is trusted to resolve, relative to max(max |M|, 1 kg)
#: (see :func:`mass_resolution_kg`)
MASS_RESOLUTION_REL = 1e-12


def mass_resolution_kg(mass_kg: np.ndarray) -> float:
    """The smallest mass difference of a record that is not round-off [kg].

    δM = 10⁻¹² × max(max |M|, 1 kg). Float64 arithmetic carries a relative error of
    about 1.1 × 10⁻¹⁶ per operation; a Savitzky–Golay window or a least-squares line
    through a few thousand samples accumulates at most ~10⁻¹³ of the largest mass, so
    differences below δM may be pure round-off (a constant record gives Q ≈ ±10⁻¹⁸ kg/s,
    not 0). δM is eight orders of magnitude below the resolution of a laboratory scale
    (≈ 0.1 g on a few kilograms), so it never hides a real signal. It is the floor of
    every noise level in :mod:`pillarflow.lab`: no decision compares a noise with zero.
    """
    m = np.asarray(mass_kg, dtype=float)
    finite = m[np.isfinite(m)]
    peak = float(np.max(np.abs(finite))) if finite.size else 0.0
    return MASS_RESOLUTION_REL * max(peak, 1.0)


def robust_sigma(x: np.ndarray) -> float:
    """Standard deviation estimated from the median absolute deviation (σ ≈ 1.4826 MAD)."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return float("nan")
    return float(MAD_TO_SIGMA * np.median(np.abs(x - np.median(x))))


def noise_sigma(time_s: np.ndarray, mass_kg: np.ndarray) -> float:
    """Robust standard deviation σ_M of white scale noise, from second differences.

    Each sample minus the linear interpolation of its two neighbours removes any locally
    linear trend; for white noise of variance σ² that difference has variance
    σ²(1 + w² + (1 − w)²) (w the interpolation weight, 1/2 for regular sampling).
    """
    t = np.asarray(time_s, dtype=float)
    m = np.asarray(mass_kg, dtype=float)
    if m.size < 3:
        return float("nan")
    w = (t[1:-1] - t[:-2]) / (t[2:] - t[:-2])
    d = m[1:-1] - (m[:-2] + w * (m[2:] - m[:-2]))
    factor = np.sqrt(1 + w**2 + (1 - w) ** 2)
    return robust_sigma(d / factor)


def median_step(time_s: np.ndarray) -> float:
    """Median sampling step [s] of increasing time stamps."""
    return float(np.median(np.diff(time_s)))


def _odd(n: float, minimum: int) -> int:
    k = max(int(round(n)), minimum)
    return k if k % 2 else k + 1


def despike(time_s: np.ndarray, mass_kg: np.ndarray, *, width_s: float = 0.3,
            threshold: float = 8.0) -> tuple[np.ndarray, float]:
    """Flag isolated outliers of M(t) against a running median.

    A sample is a spike when it departs from the running median (over about ``width_s``,
    at least 7 samples) by more than ``threshold`` robust standard deviations of the
    scale noise (:func:`noise_sigma`), and departs by as much from a straight line through
    its neighbours (the other candidates left out). A running median follows a straight line and a
    start-up ramp exactly, so only short excursions are flagged.

    Returns
    -------
    keep : ndarray of bool
        False for the spikes.
    sigma_kg : float
        The scale noise σ_M of :func:`noise_sigma`, at least :func:`mass_resolution_kg`.
    """
    m = np.asarray(mass_kg, dtype=float)
    k = _odd(width_s / median_step(time_s), 7)
    k = min(k, m.size if m.size % 2 else m.size - 1)
    if k < 3:
        return np.ones(m.size, dtype=bool), float("nan")
    resid = m - median_filter(m, size=k, mode="nearest")
    sigma = noise_sigma(time_s, m)
    # never below the round-off resolution: a constant record has sigma = 0 or a few
    # 1e-17 kg, and a threshold at that level would flag round-off as spikes
    sigma = max(sigma if np.isfinite(sigma) else 0.0, mass_resolution_kg(m))
    cand = np.flatnonzero(np.abs(resid - np.median(resid)) > threshold * sigma)
    keep = np.ones(m.size, dtype=bool)
    if cand.size == 0:
        return keep, sigma
    # a spike shifts the running median of its neighbours by one rank on a steep M(t):
    # confirm each candidate against a line through its window without the candidates
    t = np.asarray(time_s, dtype=float)
    clean = np.ones(m.size, dtype=bool)
    clean[cand] = False
    half = k // 2
    for i in cand:
        lo, hi = max(0, i - half), min(m.size, i + half + 1)
        idx = np.arange(lo, hi)
        idx = idx[clean[lo:hi]]
        if idx.size < 3:
            keep[i] = False
            continue
        coef = np.polyfit(t[idx] - t[i], m[idx], 1)
        keep[i] = abs(m[i] - coef[1]) <= threshold * sigma
    return keep, sigma


@dataclass(frozen=True, eq=False)
class FlowRateSeries:
    """Q(t) on a uniform grid.

    Attributes
    ----------
    time_s : ndarray
        Uniform time grid [s].
    mass_kg : ndarray
        M resampled on the grid and smoothed by the same filter [kg].
    q_kg_s : ndarray
        Q = dM/dt [kg/s].
    dt_s : float
        Grid step [s].
    window : int
        Savitzky–Golay window in samples.
    polyorder : int
        Savitzky–Golay polynomial order.
    """

    time_s: np.ndarray
    mass_kg: np.ndarray
    q_kg_s: np.ndarray
    dt_s: float
    window: int
    polyorder: int = 2

    def resolution_kg_s(self) -> float:
        """The smallest Q that is not round-off [kg/s].

        The mass resolution δM of :func:`mass_resolution_kg` through the derivative filter
        at its worst: δM Σ_k |h_k|, h the Savitzky–Golay derivative coefficients (for a
        linear filter of N samples of step Δt, Σ|h_k| ≈ 3/(N Δt)).
        """
        h = savgol_coeffs(self.window, self.polyorder, deriv=1, delta=self.dt_s)
        return mass_resolution_kg(self.mass_kg) * float(np.sum(np.abs(h)))


def flow_rate(time_s: np.ndarray, mass_kg: np.ndarray, *, smooth_s: float = 1.0,
              polyorder: int = 2, dt_s: float | None = None,
              max_points: int = 2_000_000) -> FlowRateSeries:
    """Q(t) = dM/dt by a Savitzky–Golay derivative of the resampled record.

    Parameters
    ----------
    time_s, mass_kg : ndarray
        Strictly increasing times [s] and masses [kg] (spikes already removed).
    smooth_s : float
        Length of the Savitzky–Golay window [s] (> 0). Longer windows give a smoother
        Q(t) and blur the transients over about ``smooth_s``.
    polyorder : int
        Order of the local polynomial (≥ 1, below the window length in samples).
    dt_s : float, optional
        Grid step [s]; default the median sampling step of the record.
    max_points : int
        Upper bound on the number of grid points (the step grows to respect it).
    """
    t = np.asarray(time_s, dtype=float)
    m = np.asarray(mass_kg, dtype=float)
    if not smooth_s > 0:
        raise ParameterError(f"smooth_s = {smooth_s!r} is out of range; valid range: 0 < smooth_s")
    if polyorder < 1:
        raise ParameterError(f"polyorder = {polyorder!r} is out of range; valid range: >= 1")
    span = float(t[-1] - t[0])
    step = median_step(t) if dt_s is None else float(dt_s)
    step = max(step, span / max_points)
    n = max(int(round(span / step)), 1) + 1
    step = span / (n - 1)  # the grid spans the record exactly
    grid = np.linspace(t[0], t[-1], n)
    m_u = np.interp(grid, t, m)
    window = _odd(smooth_s / step, polyorder + 2)
    if window > grid.size:
        window = grid.size if grid.size % 2 else grid.size - 1
    if window <= polyorder:
        raise ParameterError(
            f"record of {grid.size} samples is too short for a Savitzky-Golay window of "
            f"order {polyorder}"
        )
    q = savgol_filter(m_u, window, polyorder, deriv=1, delta=step, mode="interp")
    m_s = savgol_filter(m_u, window, polyorder, deriv=0, mode="interp")
    return FlowRateSeries(time_s=grid, mass_kg=m_s, q_kg_s=q, dt_s=step, window=window,
                          polyorder=int(polyorder))
