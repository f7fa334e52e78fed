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

Uncertainty follows :mod:`.core`: ``Q_tilde_std`` weights are used, rescaled or refused
(with a warning) after the scale and constant-variance tests; without trusted weights the
covariance is the HC3 sandwich and the 95 % interval a wild bootstrap (closed form,
vectorised), with trusted ones the weighted covariance and a residual bootstrap.

The h_stop law is uncertain too (X ∝ 1/h_stop(θ) at the flow's slopes; the stopping data
pin that combination of θ1, θ2, λ better than λ alone): on the ``reproduce --quick`` tables
σ(b) = 0.0059 with it against 0.0034 from the flow scatter alone. With ``stopping`` (a
stopping fit) the uncertainty of (θ1(0), θ2, λ) is propagated through both routes, as the
flow fits do for θ1, θ2: the covariance adds
g Σ gᵀ (g = ∂b/∂(θ1(0), θ2, λ) by central differences of the closed-form refit), and every
bootstrap resample recomputes X with its own law (a row of the stopping fit's bootstrap,
else a Gaussian draw) before refitting b. α (the θ1(χ) slope) is not propagated: exact
for χ = 0 rows, a warning otherwise. Without ``stopping`` the law is held fixed, with a
warning.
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
from .results import Estimate, FitResult, StoppingFitResult, theta1_name

#: the h_stop law's parameters propagated into b: (ModelParams.replace key, stopping-fit name)
_LAW = (("theta1_deg", theta1_name(0.0)), ("theta2_deg", "theta2_deg"), ("lambda_", "lambda"))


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
                seed: int | None = 0,
                stopping: StoppingFitResult | FitResult | None = None) -> FitResult:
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
        Residual bootstrap (vectorised) for the 95 % interval (0: none).
    stopping : StoppingFitResult or FitResult, optional
        The stopping fit behind ``params`` (``fit_hstop`` or ``fit_hstop_per_density`` with a
        χ = 0 density): the uncertainty of θ1(0), θ2, λ is propagated into σ and the
        interval (module docstring). Its values replace those of ``params``.

    Returns
    -------
    FitResult
        One estimate ``b``; ``params`` is ``params`` unchanged (b is not a model parameter).
    """
    n_boot = core.check_n_boot(n_boot)
    kind = Residuals.parse(residuals)
    law = _law_of(stopping)
    if law is not None:
        params = params.replace(**dict(zip([k for k, _ in _LAW], law[0], strict=True)))
    rows = np.arange(len(data))
    if densities is not None:
        dens = np.asarray(densities, dtype=float)
        near = np.isclose(data.chi_per_cm2[:, None], dens[None, :], rtol=1e-6, atol=1e-9)
        rows = rows[np.any(near, axis=1)]
    x_all = pouliquen_abscissa(data, params)
    warns: list[str] = []
    usable = np.isfinite(x_all) & (x_all > 0)  # h_stop = 0 (theta at theta2) gives X = inf
    bad = rows[~usable[rows]]
    if bad.size:
        warns.append(f"excluded {bad.size} point(s) with h <= h_stop, theta <= theta1 or "
                     f"theta >= theta2 (rows {bad.tolist()})")
    rows = rows[usable[rows]]
    if rows.size < 2:
        raise DataFormatError(f"fit_scaling: {rows.size} usable flow point(s); need at least 2")
    x, q = x_all[rows], data.Q_tilde[rows]
    s = None if data.Q_tilde_std is None else data.Q_tilde_std[rows]
    b, r, jac, chi2 = _solve(x, q, s, kind)
    weights = "none" if s is None else "used"
    wp = wred = float("nan")
    if s is not None:
        weights, reason, wp, wred = core.weights_decision(jac[:, None], r, np.log(b * x))
        if weights == "refused":
            s = None
            weights = "refused"
            b, r, jac, chi2 = _solve(x, q, s, kind)
            warns.append(core.refused_weights_warning("fit_scaling", "Q_tilde_std", reason,
                                                      chi2 / (rows.size - 1)))
    unc = core.assess(jac[:, None], r, weights=weights, what="fit_scaling",
                      fitted=np.log(b * x), rows=rows, weights_p=wp, weights_redchi2=wred,
                      names=["b"])
    warns += list(unc.warnings)
    cov, redchi2 = unc.cov, unc.redchi2
    if law is not None:
        grad = _law_gradient(data, rows, q, s, kind, params)
        cov = cov + grad @ law[1] @ grad[:, None]
        if np.any(data.chi_per_cm2[rows] > 0):
            warns.append("the uncertainty of alpha (theta1's slope in chi) is not propagated "
                         "into b for the chi > 0 rows")
    else:
        warns.append("the h_stop law (theta1, theta2, lambda) held fixed without an "
                     "uncertainty: the errors of b leave it out (pass stopping=... / "
                     "--stopping to propagate it)")
    ci = None
    samples = None
    if n_boot and unc.method != "none":
        rng = np.random.default_rng(seed)
        e = unc.draws(n_boot, rng)
        q_star = _resampled(b, x, q, s, kind, e)
        if law is None:
            samples = _estimate_rows(x, q_star, s, kind)[:, None]
        else:
            samples = _law_bootstrap(data, rows, q_star, s, kind, params, law, rng)
        lo, hi = core.percentile_ci(samples)[0]
        ci = (float(lo), float(hi))
    est = Estimate("b", b, float(np.sqrt(cov[0, 0])), ci)
    extra = {"densities": sorted({float(c) for c in data.chi_per_cm2[rows]}),
             "rows": rows.tolist()}
    return FitResult("scaling", (est,), params, rows.size, chi2, redchi2, s is not None, r,
                     kind.value, tuple(int(i) for i in bad), tuple(warns),
                     np.ones((1, 1)), n_boot, seed, samples, extra, cov, unc.weights,
                     unc.method, unc.diagnostics)


def _law_of(stopping: StoppingFitResult | FitResult | None
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
    """(values, covariance, bootstrap rows) of (θ1(0), θ2, λ) of a stopping fit, or None."""
    if stopping is None:
        return None
    per = stopping.per_density if isinstance(stopping, StoppingFitResult) else stopping
    names = list(per.free_names)
    if not all(n in names for _, n in _LAW):
        raise DataFormatError("stopping: the stopping fit has no chi = 0 density (theta1 of "
                              "the bare plane, theta2 and lambda are needed)")
    idx = [names.index(n) for _, n in _LAW]
    values = np.array([per.value(n) for _, n in _LAW])
    cov = np.asarray(per.covariance, dtype=float)[np.ix_(idx, idx)]
    cov = np.where(np.isfinite(cov), cov, 0.0)
    rows = None if per.boot_samples is None else np.asarray(per.boot_samples)[:, idx]
    if rows is not None:
        rows = rows[np.all(np.isfinite(rows), axis=1)]
        rows = rows if rows.shape[0] >= 2 else None
    return values, cov, rows


def _law_params(params: ModelParams, u: np.ndarray) -> ModelParams:
    return params.replace(**{k: float(v) for (k, _), v in zip(_LAW, u, strict=True)})


def _law_gradient(data: FlowData, rows: np.ndarray, q: np.ndarray, s: np.ndarray | None,
                  kind: Residuals, params: ModelParams) -> np.ndarray:
    """∂b/∂(θ1(0), θ2, λ) by central differences of the closed-form estimate."""
    u0 = np.array([params.friction.theta1_deg, params.friction.theta2_deg,
                   params.stopping.lambda_])
    grad = np.zeros(3)
    idx = np.arange(rows.size)
    for j in range(3):
        h = 1e-5 * max(abs(u0[j]), 1.0)
        bs = []
        for sign in (1.0, -1.0):
            u = u0.copy()
            u[j] += sign * h
            x = pouliquen_abscissa(data, _law_params(params, u))[rows]
            bs.append(float(_estimate(x, q, s, kind, idx)))
        grad[j] = (bs[0] - bs[1]) / (2 * h)
    return grad


def _law_bootstrap(data: FlowData, rows: np.ndarray, q_star: np.ndarray,
                   s: np.ndarray | None, kind: Residuals, params: ModelParams,
                   law: tuple[np.ndarray, np.ndarray, np.ndarray | None],
                   rng: np.random.Generator) -> np.ndarray:
    """b of every resample, each with its own h_stop law (NaN where a row loses X > 0)."""
    values, cov, boot = law
    n_boot = q_star.shape[0]
    if boot is not None:
        u = boot[rng.integers(0, boot.shape[0], size=n_boot)]
    else:
        u = rng.multivariate_normal(values, cov, size=n_boot, method="eigh")
    out = np.full((n_boot, 1), np.nan)
    for i in range(n_boot):
        try:
            x = pouliquen_abscissa(data, _law_params(params, u[i]))[rows]
        except ValueError:  # a draw outside the parameters' physical range
            continue
        if np.all(np.isfinite(x) & (x > 0)):
            out[i, 0] = _estimate_rows(x, q_star[i:i + 1], s, kind)[0]
    return out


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
