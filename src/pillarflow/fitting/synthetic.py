"""Synthetic campaigns drawn from the model, for tests, benchmarks and planning.

The points are computed with the physics functions (:func:`pillarflow.physics.hstop`,
:func:`pillarflow.physics.tan_theta_stop`, :func:`pillarflow.steady.solve_steady`) for
known parameters, then perturbed with seeded Gaussian noise: absolute on h_stop/d,
relative (multiplicative, log-normal) on Q̃. The layout imitates the paper's campaign:
four densities, stopping curves of ~10 points each, flow-rate scans in thickness at 29.5°
(its Fig. 3b) and in slope at h/d ≈ 10 (its Fig. 4).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..params import PAPER, PER_CM2, ModelParams
from ..physics import tan_theta1_of_chi, tan_theta_stop
from ..steady import solve_steady
from .io import FlowData, StoppingData

PAPER_DENSITIES = (0.0, 0.25, 0.51, 1.00)
"""Pillar densities of the paper [cm⁻²]."""


def _tan1(chi_per_cm2: np.ndarray, params: ModelParams) -> np.ndarray:
    return tan_theta1_of_chi(np.asarray(chi_per_cm2) * PER_CM2,
                             tan_theta1_0=params.friction.mu1, alpha=params.stopping.alpha,
                             pillar_diameter_m=params.drag.pillar_diameter_m,
                             grain_diameter_m=params.grains.diameter_m)


def synthetic_stopping(params: ModelParams = PAPER, *,
                       chi_per_cm2: Sequence[float] = PAPER_DENSITIES,
                       n_per_density: int = 10, hstop_range_over_d: tuple[float, float]
                       = (1.5, 14.0), noise_over_d: float = 0.7,
                       seed: int | None = 0, rel_noise: float = 0.0,
                       with_std: bool = True, std_factor: float = 1.0,
                       tan_theta1: Sequence[float] | None = None) -> StoppingData:
    """Stopping points h_stop/d(θ) with Gaussian noise; the slopes are those whose true
    h_stop/d spans ``hstop_range_over_d`` evenly.

    The noise of a point is σᵢ = √(``noise_over_d``² + (``rel_noise`` h_trueᵢ)²)
    (default: absolute 0.7, constant; ``noise_over_d=0, rel_noise=0.03``: 3 % relative).
    ``with_std`` writes the ``hstop_std_over_d`` column as ``std_factor`` σᵢ (a factor
    ≠ 1: misstated weights). ``tan_theta1`` gives tan θ1 per density instead of the
    linear law of ``params`` (e.g. a slightly curved θ1(χ)).
    """
    rng = np.random.default_rng(seed)
    d = params.grains.diameter_m
    chi = np.repeat(np.asarray(chi_per_cm2, dtype=float), n_per_density)
    h_true = np.tile(np.linspace(*hstop_range_over_d, n_per_density), len(chi_per_cm2))
    tan1 = (_tan1(chi, params) if tan_theta1 is None
            else np.repeat(np.asarray(tan_theta1, dtype=float), n_per_density))
    tan_t = tan_theta_stop(h_true * d, tan_theta1=tan1,
                           tan_theta2=params.friction.mu2, lambda_=params.stopping.lambda_,
                           grain_diameter_m=d)
    theta = np.degrees(np.arctan(tan_t))
    sigma = (np.full(h_true.size, noise_over_d) if rel_noise == 0.0
             else np.hypot(noise_over_d, rel_noise * h_true))
    h = h_true + sigma * rng.standard_normal(h_true.size)
    h = np.maximum(h, 0.05)
    cols = {"chi_per_cm2": chi, "theta_deg": np.round(theta, 6), "hstop_over_d": h}
    if with_std:
        cols["hstop_std_over_d"] = std_factor * sigma
    return StoppingData.from_columns(cols)


def synthetic_flow(params: ModelParams = PAPER, *,
                   chi_per_cm2: Sequence[float] = PAPER_DENSITIES,
                   h_scan_over_d: Sequence[float] = tuple(np.arange(5.0, 13.1, 1.0)),
                   h_scan_theta_deg: float = 29.5,
                   theta_scan_deg: Sequence[float] = tuple(np.arange(27.0, 33.6, 0.5)),
                   theta_scan_h_over_d: float = 10.0, rel_noise: float = 0.04,
                   with_std: bool = True, seed: int | None = 0, abs_noise: float = 0.0,
                   std_factor: float = 1.0) -> FlowData:
    """Steady flow rates Q̃ with log-normal relative noise ``rel_noise``.

    With ``abs_noise`` > 0 the noise is additive Gaussian instead, of standard deviation
    σᵢ = √((``rel_noise`` Q̃ᵢ)² + ``abs_noise``²) (heteroscedastic in ln Q̃: a floor that
    dominates the slow, near-arrest points; a draw ≤ 0 is set to 1 % of the true Q̃).
    ``with_std`` writes ``Q_tilde_std`` = ``std_factor`` σᵢ (σᵢ = ``rel_noise`` Q̃ for the
    log-normal noise); a factor ≠ 1 gives misstated weights.

    A thickness scan at ``h_scan_theta_deg`` and a slope scan at ``theta_scan_h_over_d``
    for every density; points the model predicts arrested or accelerating are dropped
    (as no steady run would be recorded there). About 100 points with the defaults.
    """
    rng = np.random.default_rng(seed)
    rows = []
    for c in chi_per_cm2:
        for h in h_scan_over_d:
            rows.append((c, h_scan_theta_deg, h))
        for t in theta_scan_deg:
            rows.append((c, t, theta_scan_h_over_d))
    chi, theta, hd = (np.array(v, dtype=float) for v in zip(*rows, strict=True))
    sol = solve_steady(np.radians(theta), hd * params.grains.diameter_m, chi * PER_CM2,
                       params=params)
    keep = (sol.state_code == 0) & (sol.Q_tilde > 0.05)
    q_true = sol.Q_tilde[keep]
    eps = rng.standard_normal(int(keep.sum()))
    if abs_noise > 0:
        sigma = np.hypot(rel_noise * q_true, abs_noise)
        q = q_true + sigma * eps
        q = np.where(q > 0, q, 0.01 * q_true)
    else:
        q = q_true * np.exp(rel_noise * eps)
        sigma = rel_noise * q
    cols = {"chi_per_cm2": chi[keep], "theta_deg": theta[keep], "h_over_d": hd[keep],
            "Q_tilde": q}
    if with_std:
        cols["Q_tilde_std"] = std_factor * sigma
    return FlowData.from_columns(cols)
