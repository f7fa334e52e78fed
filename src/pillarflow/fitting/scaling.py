"""Slope b of Pouliquen's flow rule Q̃ = b (h/d)^{3/2} h/h_stop(θ, χ) (paper Fig. 5).

The abscissa X = (h/d)^{3/2} h/h_stop comes from the physics functions
:func:`pillarflow.physics.hstop` and :func:`pillarflow.physics.tan_theta1_of_chi` with the
h_stop law of ``params`` (θ1(0), θ2, λ, α; e.g. a stopping fit's ``.params``). The model is
linear in b, so the least-squares optimum is closed-form and the bootstrap is vectorised:

* ``log`` residuals (default): ln b = Σ wᵢ ln(Q̃ᵢ/Xᵢ) / Σ wᵢ, wᵢ = (Q̃ᵢ/σᵢ)² or 1;
* ``absolute``/``relative``: b = Σ wᵢ Xᵢ Q̃ᵢ / Σ wᵢ Xᵢ², wᵢ = 1/σᵢ² (σ = Q̃ for relative
  without std, 1 for absolute without std).

Pouliquen (1999) found b ≈ 0.14 for glass beads without pillars; the paper finds that the
data with pillars fall below it. Points with h ≤ h_stop or θ ≤ θ1(χ) (X = 0) are excluded
with a warning.

Uncertainty follows :mod:`.core`: ``Q_tilde_std`` weights are refused (with a warning)
when the weighted χ² is inconsistent with them; the covariance is scaled by the reduced χ²
when unweighted; the 95 % interval is a residual bootstrap (closed form, vectorised). The
h_stop law's own uncertainty is not propagated into b (neither into σ nor into the
interval).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..errors import DataFormatError
from ..params import PAPER, PER_CM2, ModelParams
from ..physics import hstop, tan_theta1_of_chi
from . import core
from .flow import Residuals
from .io import FlowData
from .results import Estimate, FitResult


def pouliquen_abscissa(data: FlowData, params: ModelParams = PAPER) -> np.ndarray:
    """X = (h/d)^{3/2} h/h_stop(θ, χ) for every row (0 where h_stop is infinite)."""
    d = params.grains.diameter_m
    tan1 = tan_theta1_of_chi(data.chi_per_cm2 * PER_CM2, tan_theta1_0=params.friction.mu1,
                             alpha=params.stopping.alpha,
                             pillar_diameter_m=params.drag.pillar_diameter_m,
                             grain_diameter_m=d)
    hs = hstop(np.radians(data.theta_deg), tan_theta1=tan1, tan_theta2=params.friction.mu2,
               lambda_=params.stopping.lambda_, grain_diameter_m=d) / d
    with np.errstate(divide="ignore"):
        return np.where(np.isfinite(hs), data.h_over_d**1.5 * data.h_over_d / hs, 0.0)


def _estimate(x: np.ndarray, q: np.ndarray, s: np.ndarray | None, kind: Residuals,
              idx: np.ndarray) -> np.ndarray:
    """b for each row of the index array ``idx`` (shape (..., n)), closed form."""
    xs, qs = x[idx], q[idx]
    if kind is Residuals.LOG:
        w = np.ones_like(qs) if s is None else (qs / s[idx]) ** 2
        return np.exp((w * np.log(qs / xs)).sum(-1) / w.sum(-1))
    if s is not None:
        w = 1.0 / s[idx] ** 2
    else:
        w = 1.0 / qs**2 if kind is Residuals.RELATIVE else np.ones_like(qs)
    return (w * xs * qs).sum(-1) / (w * xs**2).sum(-1)


def _residuals(b: float, x: np.ndarray, q: np.ndarray, s: np.ndarray | None,
               kind: Residuals) -> np.ndarray:
    m = b * x
    if kind is Residuals.LOG:
        r = np.log(m / q)
        return r if s is None else r * q / s
    scale = s if s is not None else (q if kind is Residuals.RELATIVE else 1.0)
    return (m - q) / scale


def fit_scaling(data: FlowData, *, params: ModelParams = PAPER,
                densities: Sequence[float] | None = None,
                residuals: Residuals | str = Residuals.LOG, n_boot: int = 1000,
                seed: int | None = 0) -> FitResult:
    """Fit the slope ``b`` of Q̃ = b (h/d)^{3/2} h/h_stop on the rows of ``densities``.

    Parameters
    ----------
    data : FlowData
        Flow points.
    params : ModelParams
        The h_stop law (θ1(0), θ2, λ, α, d, D).
    densities : sequence of float, optional
        Pillar densities [cm⁻²] to use (default: all rows).
    residuals : Residuals or str
        ``log`` (default), ``relative`` or ``absolute``.
    n_boot, seed : int
        Stratified case bootstrap (vectorised) for the 95 % interval (0: none).

    Returns
    -------
    FitResult
        One estimate ``b``; ``params`` is ``params`` unchanged (b is not a model parameter).
    """
    n_boot = core.check_n_boot(n_boot)
    kind = Residuals.parse(residuals)
    rows = np.arange(len(data))
    if densities is not None:
        dens = np.asarray(densities, dtype=float)
        near = np.isclose(data.chi_per_cm2[:, None], dens[None, :], rtol=1e-6, atol=1e-9)
        rows = rows[np.any(near, axis=1)]
    x_all = pouliquen_abscissa(data, params)
    warns: list[str] = []
    bad = rows[x_all[rows] <= 0]
    if bad.size:
        warns.append(f"excluded {bad.size} point(s) with h <= h_stop or theta <= theta1 "
                     f"(rows {bad.tolist()})")
    rows = rows[x_all[rows] > 0]
    if rows.size < 2:
        raise DataFormatError(f"fit_scaling: {rows.size} usable flow point(s); need at least 2")
    x, q = x_all[rows], data.Q_tilde[rows]
    s = None if data.Q_tilde_std is None else data.Q_tilde_std[rows]
    b, r, jac, chi2 = _solve(x, q, s, kind)
    weights = "none" if s is None else "used"
    if s is not None:
        reason = core.weights_inconsistency(chi2, rows.size - 1)
        if reason is not None:
            s = None
            weights = "refused"
            b, r, jac, chi2 = _solve(x, q, s, kind)
            warns.append(core.refused_weights_warning("fit_scaling", "Q_tilde_std", reason,
                                                      chi2 / (rows.size - 1)))
    cov, redchi2, _ = core.covariance(jac[:, None], chi2, rows.size, s is not None)
    ci = None
    samples = None
    if n_boot:
        rng = np.random.default_rng(seed)
        e = core.residual_draws(r, 1, n_boot, rng, s is not None)
        q_star = _resampled(b, x, q, s, kind, e)
        samples = _estimate_rows(x, q_star, s, kind)[:, None]
        lo, hi = np.percentile(samples[:, 0], [2.5, 97.5])
        ci = (float(lo), float(hi))
    est = Estimate("b", b, float(np.sqrt(cov[0, 0])), ci)
    extra = {"densities": sorted({float(c) for c in data.chi_per_cm2[rows]}),
             "rows": rows.tolist()}
    return FitResult("scaling", (est,), params, rows.size, chi2, redchi2, s is not None, r,
                     kind.value, tuple(int(i) for i in bad), tuple(warns),
                     np.ones((1, 1)), n_boot, seed, samples, extra, cov, weights)


def _solve(x: np.ndarray, q: np.ndarray, s: np.ndarray | None, kind: Residuals
           ) -> tuple[float, np.ndarray, np.ndarray, float]:
    """Closed-form b, residuals, the Jacobian dr/db and χ²."""
    b = float(_estimate(x, q, s, kind, np.arange(x.size)))
    r = _residuals(b, x, q, s, kind)
    # Jacobian of the residuals with respect to b (analytic: the model is b·X)
    jac = (np.full(x.size, 1.0 / b) if kind is Residuals.LOG else x)
    if s is not None:
        jac = jac * (q / s if kind is Residuals.LOG else 1.0 / s)
    elif kind is Residuals.RELATIVE:
        jac = jac / q
    return b, r, jac, float(r @ r)


def _resampled(b: float, x: np.ndarray, q: np.ndarray, s: np.ndarray | None,
               kind: Residuals, e: np.ndarray) -> np.ndarray:
    """Q̃* (n_boot, n) with residuals e* about the fit (the inverse of :func:`_residuals`)."""
    m = b * x
    if kind is Residuals.LOG:
        scale = 1.0 if s is None else s / q
        return m * np.exp(-e * scale)
    scale = s if s is not None else (q if kind is Residuals.RELATIVE else 1.0)
    return m - e * scale


def _estimate_rows(x: np.ndarray, q_star: np.ndarray, s: np.ndarray | None,
                   kind: Residuals) -> np.ndarray:
    """b of every row of Q̃* (n_boot, n), the estimator of :func:`_estimate` broadcast."""
    if kind is Residuals.LOG:
        w = np.ones_like(q_star) if s is None else (q_star / s) ** 2
        return np.exp((w * np.log(q_star / x)).sum(-1) / w.sum(-1))
    if s is not None:
        w = np.broadcast_to(1.0 / s**2, q_star.shape)
    else:
        w = 1.0 / q_star**2 if kind is Residuals.RELATIVE else np.ones_like(q_star)
    return (w * x * q_star).sum(-1) / (w * x**2).sum(-1)
