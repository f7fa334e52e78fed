"""Synthetic scale records with a known truth (for tests, examples and benchmarks).

The flow rate of the model record is

.. math::
    Q(t) = \\begin{cases} 0 & t < t_a \\\\
    Q_0 (t - t_a)/\\tau_r & t_a \\le t < t_a + \\tau_r \\\\
    Q_0 & t_a + \\tau_r \\le t < t_e \\\\
    Q_0 \\exp(-(t - t_e)/\\tau_e) & t \\ge t_e \\end{cases}

(front arrival t_a, linear start-up of duration τ_r, plateau until t_e, exponential emptying),
integrated exactly into M(t) = tare + ∫Q dt, then sampled (optionally irregularly) with white
and/or correlated (AR(1)) scale noise, relative flow-rate fluctuations and spikes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .records import ScaleRecord


@dataclass(frozen=True)
class SyntheticTruth:
    """What the synthetic record was made of."""

    q_kg_s: float
    t_start_s: float
    t_end_s: float
    tare_kg: float


def model_mass(time_s: np.ndarray, *, q_kg_s: float, t_arrival_s: float, ramp_s: float,
               plateau_s: float, empty_tau_s: float, tare_kg: float = 0.0) -> np.ndarray:
    """Exact M(t) of the piecewise flow rate of the module docstring [kg]."""
    t = np.asarray(time_s, dtype=float)
    t1 = t_arrival_s + ramp_s
    t2 = t1 + plateau_s
    s = np.clip(t - t_arrival_s, 0.0, ramp_s)
    mass = 0.5 * q_kg_s * s**2 / ramp_s if ramp_s > 0 else np.zeros_like(t)
    mass = mass + q_kg_s * np.clip(t - t1, 0.0, plateau_s)
    after = np.clip(t - t2, 0.0, None)
    mass = mass + q_kg_s * empty_tau_s * (1.0 - np.exp(-after / empty_tau_s))
    return tare_kg + mass


def synthetic_record(*, q_kg_s: float = 0.2, t_arrival_s: float = 3.0, ramp_s: float = 2.0,
                     plateau_s: float = 25.0, empty_tau_s: float = 1.5, tail_s: float = 8.0,
                     tare_kg: float = 0.35, rate_hz: float = 50.0, noise_kg: float = 5e-4,
                     ar_noise_kg: float = 0.0, ar_tau_s: float = 0.2,
                     flux_fluct: float = 0.0, flux_tau_s: float = 0.3,
                     jitter: float = 0.0, n_spikes: int = 0, spike_kg: float = 0.05,
                     seed: int | None = 0,
                     metadata: dict | None = None) -> tuple[ScaleRecord, SyntheticTruth]:
    """A scale record with known ⟨Q⟩ and steady window.

    Parameters
    ----------
    q_kg_s, t_arrival_s, ramp_s, plateau_s, empty_tau_s : float
        The flow-rate model (module docstring) [kg/s, s].
    tail_s : float
        Record length after the start of the emptying [s].
    tare_kg : float
        Scale reading before the front arrives [kg].
    rate_hz : float
        Mean sampling rate [Hz].
    noise_kg : float
        Standard deviation of white scale noise [kg].
    ar_noise_kg, ar_tau_s : float
        Standard deviation and correlation time of AR(1) scale noise [kg, s].
    flux_fluct, flux_tau_s : float
        Relative standard deviation and correlation time of flow-rate fluctuations during
        the plateau (they make M(t) a random walk about the line).
    jitter : float
        Sampling-time jitter as a fraction of the step (0 regular; < 0.5 keeps order).
    n_spikes, spike_kg : int, float
        Number and size of one-sample positive spikes.
    seed : int or None
        Seed of :func:`numpy.random.default_rng`.
    """
    rng = np.random.default_rng(seed)
    t_end_total = t_arrival_s + ramp_s + plateau_s + tail_s
    dt = 1.0 / rate_hz
    t = np.arange(0.0, t_end_total, dt)
    if jitter > 0:
        t = t + rng.uniform(-jitter, jitter, t.size) * dt
        t = np.sort(t)
    m = model_mass(t, q_kg_s=q_kg_s, t_arrival_s=t_arrival_s, ramp_s=ramp_s,
                   plateau_s=plateau_s, empty_tau_s=empty_tau_s, tare_kg=tare_kg)
    if flux_fluct > 0:
        t1 = t_arrival_s + ramp_s
        in_plateau = (t >= t1) & (t <= t1 + plateau_s)
        a = np.exp(-dt / flux_tau_s)
        xi = _ar1_series(rng, t.size, a) * flux_fluct
        dm = q_kg_s * xi * np.gradient(t) * in_plateau
        m = m + np.cumsum(dm)
    m = m + noise_kg * rng.standard_normal(t.size)
    if ar_noise_kg > 0:
        m = m + ar_noise_kg * _ar1_series(rng, t.size, np.exp(-dt / ar_tau_s))
    if n_spikes:
        idx = rng.choice(t.size, size=n_spikes, replace=False)
        m[idx] += spike_kg * rng.uniform(0.5, 1.5, n_spikes)
    t1 = t_arrival_s + ramp_s
    truth = SyntheticTruth(q_kg_s=q_kg_s, t_start_s=t1, t_end_s=t1 + plateau_s,
                           tare_kg=tare_kg)
    rec = ScaleRecord(time_s=t, mass_kg=m, metadata=dict(metadata or {}),
                      source="<synthetic>")
    return rec, truth


def _ar1_series(rng: np.random.Generator, n: int, a: float) -> np.ndarray:
    """Unit-variance stationary AR(1) series of coefficient ``a``."""
    from scipy.signal import lfilter

    eps = rng.standard_normal(n) * np.sqrt(1 - a * a)
    x0 = rng.standard_normal()
    out = lfilter([1.0], [1.0, -a], eps, zi=[a * x0])[0]
    return out
