"""Fits of the stopping curves h_stop(θ, χ) (arXiv:2303.01617, Sec. II and Fig. 2).

The model is the physics function :func:`pillarflow.physics.hstop` (paper Eq. 1),

.. math:: \\frac{h_{stop}}{d} = \\lambda\\,\\frac{\\tan\\theta_2-\\tan\\theta}
          {\\tan\\theta-\\tan\\theta_1(\\chi)},

with, as in the paper, θ2 and λ shared by all densities and

* :func:`fit_hstop_per_density` — one free θ1 per density (global least squares over all
  densities, residuals in h_stop/d, weighted by 1/σ when ``hstop_std_over_d`` is given);
* :func:`fit_linear_law` — the linear law tan θ1(χ) = tan θ1(0) + α χ D d
  (:func:`pillarflow.physics.tan_theta1_of_chi`) through the per-density θ1 (weighted when
  their standard errors are finite); the paper gives tan θ1 = 0.404 + 10.2 χDd;
* :func:`fit_hstop_alpha` — all curves at once with θ1(χ) from the linear law
  (θ1(0), α, θ2, λ free);
* :func:`fit_hstop` — the three in the paper's order, as a
  :class:`~pillarflow.fitting.results.StoppingFitResult`.

The bounds keep the model finite at the data: θ1 of a density below its smallest slope,
θ2 above the largest slope (h_stop > 0 there).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

from ..errors import DataFormatError
from ..params import PAPER, PER_CM2, ModelParams
from ..physics import hstop, tan_theta1_of_chi
from . import core
from ._build import estimates
from .io import StoppingData
from .results import Estimate, FitResult, StoppingFitResult, theta1_name

_EPS_DEG = 1e-6


def _weights(data: StoppingData) -> tuple[np.ndarray, bool]:
    if data.hstop_std_over_d is None:
        return np.ones(len(data)), False
    return 1.0 / data.hstop_std_over_d, True


def _cap(data: StoppingData) -> float:
    return 10.0 * float(np.max(data.hstop_over_d)) + 100.0


def hstop_over_d_model(theta_deg: np.ndarray, tan_theta1: np.ndarray, theta2_deg: float,
                       lambda_: float, params: ModelParams) -> np.ndarray:
    """h_stop/d from :func:`pillarflow.physics.hstop` (inf where θ ≤ θ1)."""
    d = params.grains.diameter_m
    return hstop(np.radians(theta_deg), tan_theta1=tan_theta1,
                 tan_theta2=math.tan(math.radians(theta2_deg)), lambda_=lambda_,
                 grain_diameter_m=d) / d


def _check_points(data: StoppingData, n_free: int, what: str) -> None:
    if len(data) <= n_free:
        raise DataFormatError(
            f"{what}: {len(data)} stopping points for {n_free} free parameters; "
            f"need at least {n_free + 1}")


def _theta1_start(chi_per_cm2: float, upper: float, params: ModelParams) -> float:
    t1 = float(tan_theta1_of_chi(chi_per_cm2 * PER_CM2, tan_theta1_0=params.friction.mu1,
                                 alpha=params.stopping.alpha,
                                 pillar_diameter_m=params.drag.pillar_diameter_m,
                                 grain_diameter_m=params.grains.diameter_m))
    return min(math.degrees(math.atan(t1)), upper - 0.5)


def fit_hstop_per_density(data: StoppingData, *, params: ModelParams = PAPER,
                          n_boot: int = 1000, seed: int | None = 0) -> FitResult:
    """θ2 and λ shared, one θ1 per density: global least squares on h_stop/d.

    Parameters
    ----------
    data : StoppingData
        Stopping points of one or more densities.
    params : ModelParams
        Start values and the grain diameter d (default :data:`~pillarflow.params.PAPER`).
    n_boot : int
        Stratified case-bootstrap resamples for the 95 % intervals (0: none).
    seed : int or None
        Seed of the bootstrap.

    Returns
    -------
    FitResult
        Estimates ``theta2_deg``, ``lambda`` and ``theta1_deg[chi=<χ>]`` per density;
        ``extra["chi_per_cm2"]`` lists the densities.
    """
    n_boot = core.check_n_boot(n_boot)
    chis = data.densities
    k = chis.size
    _check_points(data, 2 + k, "fit_hstop_per_density")
    group = np.searchsorted(chis, data.chi_per_cm2)
    t_min = np.array([data.theta_deg[group == i].min() for i in range(k)])
    lower = np.r_[data.theta_deg.max() + _EPS_DEG, 1e-6, np.full(k, 0.01)]
    upper = np.r_[89.99, 1e3, t_min - _EPS_DEG]
    x0 = np.r_[max(params.friction.theta2_deg, data.theta_deg.max() + 0.5),
               params.stopping.lambda_,
               [_theta1_start(c, t, params) for c, t in zip(chis, t_min, strict=True)]]
    x_scale = np.r_[1.0, 0.1, np.ones(k)]
    cap = _cap(data)

    def make_fun(rows: np.ndarray | None):
        sub = data if rows is None else data.take(rows)
        g = group if rows is None else group[rows]
        w, _ = _weights(sub)

        def fun(x: np.ndarray) -> np.ndarray:
            tan1 = np.tan(np.radians(x[2:]))[g]
            model = hstop_over_d_model(sub.theta_deg, tan1, x[0], x[1], params)
            return (np.minimum(model, cap) - sub.hstop_over_d) * w
        return fun

    out = core.solve(make_fun(None), x0, lower, upper, x_scale, what="fit_hstop_per_density")
    _, weighted = _weights(data)
    cov, redchi2, _ = core.covariance(out.jac, out.chi2, len(data), weighted)
    samples = None
    if n_boot:
        samples = core.bootstrap(make_fun, group, out.x, lower, upper, x_scale, n_boot, seed)
    names = ["theta2_deg", "lambda"] + [theta1_name(c) for c in chis]
    units = ["deg", ""] + ["deg"] * k
    ests, warns = estimates(names, out.x, cov, out.at_bound, samples, units)
    counts = np.bincount(group, minlength=k)
    for c, m in zip(chis, counts, strict=True):
        if m < 3:
            warns.append(f"density chi_per_cm2 = {c:g} has only {m} stopping point(s); "
                         "its theta1 is poorly constrained")
    theta1_0 = out.x[2] if chis[0] == 0 else params.friction.theta1_deg
    fitted = params.replace(theta1_deg=theta1_0, theta2_deg=out.x[0], lambda_=out.x[1])
    return FitResult("hstop_per_density", ests, fitted, len(data), out.chi2, redchi2,
                     weighted, out.residuals, "absolute", warnings=tuple(warns),
                     correlation=core.correlation(cov), n_boot=n_boot, seed=seed,
                     boot_samples=samples,
                     extra={"chi_per_cm2": [float(c) for c in chis]})


def _chi_dd(chi_per_cm2: np.ndarray, params: ModelParams) -> np.ndarray:
    """χ D d (dimensionless), the abscissa of the linear law."""
    return (np.asarray(chi_per_cm2, dtype=float) * PER_CM2 * params.drag.pillar_diameter_m
            * params.grains.diameter_m)


def _wls_line(x: np.ndarray, y: np.ndarray, w2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted least-squares line through the rows of y (closed form, vectorised)."""
    sw = w2.sum()
    xm = (w2 * x).sum() / sw
    ym = (y * w2).sum(axis=-1) / sw
    slope = ((y - ym[..., None]) * (w2 * (x - xm))).sum(axis=-1) / (w2 * (x - xm) ** 2).sum()
    return ym - slope * xm, slope


def fit_linear_law(chi_per_cm2: np.ndarray, theta1_deg: np.ndarray,
                   theta1_std_deg: np.ndarray | None = None, *,
                   params: ModelParams = PAPER,
                   theta1_samples_deg: np.ndarray | None = None) -> FitResult:
    """Fit tan θ1(χ) = tan θ1(0) + α χ D d (paper Fig. 2 inset).

    Parameters
    ----------
    chi_per_cm2, theta1_deg : array_like
        Densities [cm⁻²] and their θ1 [deg] (at least two densities).
    theta1_std_deg : array_like, optional
        Standard errors of θ1 [deg]; if all finite and > 0 the fit is weighted by
        1/σ(tan θ1) = cos²θ1/σ(θ1), else unweighted (errors from the scatter).
    params : ModelParams
        Gives D and d (and the base of ``result.params``).
    theta1_samples_deg : ndarray, optional
        Bootstrap samples of θ1, shape (n_boot, n_densities), e.g. from
        :func:`fit_hstop_per_density`; the line refitted to each gives the 95 % intervals.
        Without them the intervals are Student-t intervals of the linear fit.

    Returns
    -------
    FitResult
        Estimates ``tan_theta1_0`` and ``alpha``.
    """
    chi = np.asarray(chi_per_cm2, dtype=float)
    th1 = np.asarray(theta1_deg, dtype=float)
    if np.unique(chi).size < 2:
        raise DataFormatError(
            f"fit_linear_law: theta1 at {np.unique(chi).size} pillar density; the slope "
            "alpha needs theta1 at two or more densities")
    if not np.all(np.isfinite(th1)):
        raise DataFormatError(f"fit_linear_law: theta1_deg = {th1.tolist()} has non-finite "
                              "values")
    x = _chi_dd(chi, params)
    y = np.tan(np.radians(th1))
    warns: list[str] = []
    weighted = False
    w = np.ones_like(y)
    if theta1_std_deg is not None:
        s = np.asarray(theta1_std_deg, dtype=float)
        if np.all(np.isfinite(s) & (s > 0)):
            w = np.cos(np.radians(th1)) ** 2 / np.radians(s)
            weighted = True
        else:
            warns.append("some theta1 standard errors are missing: the linear law is fitted "
                         "unweighted")

    def fun(p: np.ndarray) -> np.ndarray:
        t1 = tan_theta1_of_chi(chi * PER_CM2, tan_theta1_0=p[0], alpha=p[1],
                               pillar_diameter_m=params.drag.pillar_diameter_m,
                               grain_diameter_m=params.grains.diameter_m)
        return (t1 - y) * w

    lower, upper, scale = [1e-6, -1e5], [10.0, 1e5], [0.01, 1.0]
    a0, s0 = _wls_line(x, y, w**2)
    out = core.solve(fun, [float(a0), float(s0)], lower, upper, scale, what="fit_linear_law")
    cov, redchi2, _ = core.covariance(out.jac, out.chi2, y.size, weighted)
    dof = y.size - 2
    if theta1_samples_deg is not None:
        ts = np.tan(np.radians(np.asarray(theta1_samples_deg, dtype=float)))
        a_b, s_b = _wls_line(x, ts, w**2)
        samples = np.column_stack([a_b, s_b])
    else:
        samples = None
    ests, more = estimates(["tan_theta1_0", "alpha"], out.x, cov, out.at_bound, samples)
    warns += more
    if samples is None:
        tq = stats.t.ppf(0.975, dof) if dof > 0 else np.nan
        if weighted:
            tq = 1.959963984540054
        ests = tuple(Estimate(e.name, e.value, e.std,
                              (e.value - tq * e.std, e.value + tq * e.std), True, e.at_bound)
                     for e in ests)
    if out.x[1] < 0:
        warns.append(f"alpha = {out.x[1]:.4g} < 0: the pillars lower theta1; "
                     "result.params keeps alpha = 0")
    theta1_0 = th1[chi == 0][0] if np.any(chi == 0) else math.degrees(math.atan(out.x[0]))
    fitted = params.replace(theta1_deg=float(theta1_0), alpha=max(float(out.x[1]), 0.0))
    extra = {"theta1_0_deg": math.degrees(math.atan(out.x[0]))}
    return FitResult("linear_law", ests, fitted, y.size, out.chi2, redchi2, weighted,
                     out.residuals, "absolute", warnings=tuple(warns),
                     correlation=core.correlation(cov), n_boot=0 if samples is None
                     else samples.shape[0], boot_samples=samples, extra=extra)


def fit_hstop_alpha(data: StoppingData, *, params: ModelParams = PAPER,
                    start: ModelParams | None = None, n_boot: int = 1000,
                    seed: int | None = 0) -> FitResult:
    """All stopping curves at once with θ1(χ) from the linear law.

    Free parameters ``theta1_0_deg`` (θ1 of the bare incline), ``alpha``, ``theta2_deg``
    and ``lambda``; needs two or more densities. ``start`` (e.g. the ``.params`` of
    :func:`fit_linear_law`) gives start values, else ``params``.
    """
    n_boot = core.check_n_boot(n_boot)
    chis = data.densities
    if chis.size < 2:
        raise DataFormatError(
            f"fit_hstop_alpha: stopping data at {chis.size} pillar density; alpha needs "
            "two or more densities")
    _check_points(data, 4, "fit_hstop_alpha")
    s = params if start is None else start
    big_d, d = params.drag.pillar_diameter_m, params.grains.diameter_m
    t_min0 = data.theta_deg[data.chi_per_cm2 == chis[0]].min()
    lower = [0.01, 0.0, data.theta_deg.max() + _EPS_DEG, 1e-6]
    upper = [t_min0 - _EPS_DEG, 1e5, 89.99, 1e3]
    x0 = [min(s.friction.theta1_deg, t_min0 - 0.5), s.stopping.alpha,
          max(s.friction.theta2_deg, data.theta_deg.max() + 0.5), s.stopping.lambda_]
    cap = _cap(data)
    group = np.searchsorted(chis, data.chi_per_cm2)

    def make_fun(rows: np.ndarray | None):
        sub = data if rows is None else data.take(rows)
        w, _ = _weights(sub)
        chi_m2 = sub.chi_per_cm2 * PER_CM2

        def fun(x: np.ndarray) -> np.ndarray:
            tan1 = tan_theta1_of_chi(chi_m2, tan_theta1_0=math.tan(math.radians(x[0])),
                                     alpha=x[1], pillar_diameter_m=big_d, grain_diameter_m=d)
            model = hstop_over_d_model(sub.theta_deg, tan1, x[2], x[3], params)
            return (np.minimum(model, cap) - sub.hstop_over_d) * w
        return fun

    scale = [1.0, 1.0, 1.0, 0.1]
    out = core.solve(make_fun(None), x0, lower, upper, scale, what="fit_hstop_alpha")
    _, weighted = _weights(data)
    cov, redchi2, _ = core.covariance(out.jac, out.chi2, len(data), weighted)
    samples = None
    if n_boot:
        samples = core.bootstrap(make_fun, group, out.x, lower, upper, scale, n_boot, seed)
    ests, warns = estimates(["theta1_0_deg", "alpha", "theta2_deg", "lambda"], out.x, cov,
                            out.at_bound, samples, ["deg", "", "deg", ""])
    fitted = params.replace(theta1_deg=out.x[0], alpha=out.x[1], theta2_deg=out.x[2],
                            lambda_=out.x[3])
    return FitResult("hstop_alpha", ests, fitted, len(data), out.chi2, redchi2, weighted,
                     out.residuals, "absolute", warnings=tuple(warns),
                     correlation=core.correlation(cov), n_boot=n_boot, seed=seed,
                     boot_samples=samples,
                     extra={"tan_theta1_0": math.tan(math.radians(out.x[0]))})


def fit_hstop(data: StoppingData, *, params: ModelParams = PAPER, n_boot: int = 1000,
              seed: int | None = 0, global_alpha: bool = True) -> StoppingFitResult:
    """The paper's stopping fits in order: per-density θ1, the linear law, global α.

    The linear law is weighted by the per-density θ1 standard errors and its 95 %
    intervals come from refitting the line to every bootstrap resample of the
    per-density fit, so they carry the scatter of the stopping data. With a single
    density there is no α: the result says so in ``warnings`` (``linear_law`` and
    ``global_alpha`` are None).
    """
    per = fit_hstop_per_density(data, params=params, n_boot=n_boot, seed=seed)
    chis = tuple(float(c) for c in data.densities)
    warns: list[str] = []
    law = glob = None
    fitted = per.params
    if len(chis) < 2:
        warns.append(f"stopping data at one pillar density only (chi_per_cm2 = {chis[0]:g}): "
                     "alpha and tan_theta1_0 cannot be fitted")
    else:
        th1 = np.array([per.value(theta1_name(c)) for c in chis])
        sd = np.array([per[theta1_name(c)].std for c in chis])
        samples = None if per.boot_samples is None else per.boot_samples[:, 2:]
        if samples is not None:
            samples = samples[np.all(np.isfinite(samples), axis=1)]
        law = fit_linear_law(np.array(chis), th1, sd, params=per.params,
                             theta1_samples_deg=samples)
        fitted = law.params
        if global_alpha and len(data) > 4:
            glob = fit_hstop_alpha(data, params=params, start=law.params, n_boot=n_boot,
                                   seed=seed)
    for r in (per, law, glob):
        if r is not None:
            warns += [f"{r.kind}: {w}" for w in r.warnings]
    return StoppingFitResult(per, law, glob, chis, fitted, tuple(warns))
