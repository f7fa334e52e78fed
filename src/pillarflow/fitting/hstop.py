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

import dataclasses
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


def _unweighted(data: StoppingData) -> StoppingData:
    return StoppingData(data.chi_per_cm2, data.theta_deg, data.hstop_over_d, None)


def _solve_checked(make_fun, data: StoppingData, n_free: int, x0, lower, upper, scale,
                   what: str) -> tuple[core.LsqOutcome, StoppingData, str, list[str],
                                       float, float]:
    """Solve; if the σ are inconsistent with the scatter, refuse them (:mod:`.core`).

    ``make_fun(data)`` builds the residual function of a table. Returns the optimum, the
    table actually fitted, the weights state (``none``/``used``/``refused``), warnings and
    the weights' scale test (two-sided p, weighted reduced χ²; NaN without σ).
    """
    out = core.solve(make_fun(data), x0, lower, upper, scale, what=what)
    if data.hstop_std_over_d is None:
        return out, data, "none", [], float("nan"), float("nan")
    w, _ = _weights(data)
    state, reason, wp, wred = core.weights_decision(out.jac, out.residuals,
                                                    out.residuals / w + data.hstop_over_d)
    if state != "refused":
        return out, data, state, [], wp, wred
    plain = _unweighted(data)
    out = core.solve(make_fun(plain), out.x, lower, upper, scale, what=what)
    red = out.chi2 / (len(data) - n_free)
    return out, plain, "refused", [core.refused_weights_warning(what, "hstop_std_over_d",
                                                                reason, red)], wp, wred


def _assess(out: core.LsqOutcome, data: StoppingData, wstate: str, what: str,
            names, wp: float, wred: float) -> core.Assessment:
    """The covariance rule of :func:`core.assess` on a stopping fit (BP on fitted h_stop/d)."""
    w, _ = _weights(data)
    fitted = out.residuals / w + data.hstop_over_d
    return core.assess(out.jac, out.residuals, weights=wstate, what=what, fitted=fitted,
                       weights_p=wp, weights_redchi2=wred, names=names)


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

    def make_fun(sub: StoppingData):
        w, _ = _weights(sub)

        def fun(x: np.ndarray) -> np.ndarray:
            tan1 = np.tan(np.radians(x[2:]))[group]
            model = hstop_over_d_model(sub.theta_deg, tan1, x[0], x[1], params)
            return (np.minimum(model, cap) - sub.hstop_over_d) * w
        return fun

    out, data, wstate, wwarn, wp, wred = _solve_checked(make_fun, data, 2 + k, x0, lower,
                                                        upper, x_scale,
                                                        "fit_hstop_per_density")
    _, weighted = _weights(data)
    names = ["theta2_deg", "lambda"] + [theta1_name(c) for c in chis]
    unc = _assess(out, data, wstate, "fit_hstop_per_density", names, wp, wred)
    cov, redchi2 = unc.cov, unc.redchi2
    samples = None
    if n_boot and unc.method != "none":
        samples = core.bootstrap_assessed(make_fun(data), unc, out.x, lower, upper, x_scale,
                                          n_boot, seed)
    units = ["deg", ""] + ["deg"] * k
    ests, warns = estimates(names, out.x, cov, out.at_bound, samples, units)
    warns = wwarn + list(unc.warnings) + warns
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
                     extra={"chi_per_cm2": [float(c) for c in chis]}, covariance=cov,
                     weights=unc.weights, covariance_method=unc.method,
                     diagnostics=unc.diagnostics)


def _chi_dd(chi_per_cm2: np.ndarray, params: ModelParams) -> np.ndarray:
    """χ D d (dimensionless), the abscissa of the linear law."""
    return (np.asarray(chi_per_cm2, dtype=float) * PER_CM2 * params.drag.pillar_diameter_m
            * params.grains.diameter_m)


def _gls_line(x: np.ndarray, y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Generalised least-squares line(s) y = a + s x with weight matrix W = Σ⁻¹.

    ``y`` is (n,) or (m, n) (one line per row); returns (..., 2) = (a, s), closed form
    (XᵀWX)⁻¹XᵀW y.
    """
    design = np.column_stack([np.ones_like(x), x])
    a = design.T @ w @ design
    return np.linalg.solve(a, design.T @ w @ np.asarray(y).T).T


def fit_linear_law(chi_per_cm2: np.ndarray, theta1_deg: np.ndarray,
                   theta1_std_deg: np.ndarray | None = None, *,
                   params: ModelParams = PAPER,
                   theta1_samples_deg: np.ndarray | None = None,
                   theta1_cov_deg2: np.ndarray | None = None, n_boot: int = 1000,
                   seed: int | None = 0, theta1_cov_estimated: bool = False) -> FitResult:
    """Fit tan θ1(χ) = tan θ1(0) + α χ D d (paper Fig. 2 inset).

    Parameters
    ----------
    chi_per_cm2, theta1_deg : array_like
        Densities [cm⁻²] and their θ1 [deg] (at least two densities).
    theta1_std_deg : array_like, optional
        Standard errors of θ1 [deg] (used when ``theta1_cov_deg2`` is not given).
    params : ModelParams
        Gives D and d (and the base of ``result.params``).
    theta1_samples_deg : ndarray, optional
        Bootstrap samples of θ1, shape (n_boot, n_densities), e.g. from
        :func:`fit_hstop_per_density`; the line refitted to each gives the 95 % intervals.
    theta1_cov_deg2 : ndarray, optional
        Full covariance of the θ1 [deg²] (the per-density fit's θ1 share θ2 and λ, so
        they are correlated); the fit is then generalised least squares.
    n_boot, seed : int
        Residual bootstrap of the line when no samples are given or the weights are
        refused (closed form, vectorised).
    theta1_cov_estimated : bool
        The θ1 covariance was itself estimated from residuals (an HC3 sandwich, not stated
        σ): it is then not used as GLS weights (a feasible GLS with weights estimated from
        a few residuals is more variable than its formula says) but propagated through
        the ordinary least-squares line, C = A Σ Aᵀ with A = (XᵀX)⁻¹Xᵀ
        (``covariance_method`` ``propagated``); its χ² still tests the line.

    The fit is weighted by the θ1 covariance (tan θ1 errors through d tan θ/dθ = 1/cos²θ)
    when it is consistent with the scatter about the line (:mod:`.core`), else unweighted
    with the covariance scaled by the reduced χ² and a warning.

    Returns
    -------
    FitResult
        Estimates ``tan_theta1_0`` and ``alpha``.
    """
    n_boot = core.check_n_boot(n_boot)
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
    n = y.size
    warns: list[str] = []
    jac_t = np.radians(1.0) / np.cos(np.radians(th1)) ** 2   # d tan θ1 / dθ1 [1/deg]
    sigma_t = None
    if theta1_cov_deg2 is not None:
        c = np.asarray(theta1_cov_deg2, dtype=float)
        if c.shape == (n, n) and np.all(np.isfinite(c)):
            sigma_t = c * np.outer(jac_t, jac_t)
    elif theta1_std_deg is not None:
        sd = np.asarray(theta1_std_deg, dtype=float)
        if np.all(np.isfinite(sd) & (sd > 0)):
            sigma_t = np.diag((sd * jac_t) ** 2)
    if sigma_t is not None:
        try:
            chol = np.linalg.cholesky(sigma_t)
        except np.linalg.LinAlgError:
            chol = None
        if chol is None:
            sigma_t = None
    if sigma_t is None and (theta1_std_deg is not None or theta1_cov_deg2 is not None):
        warns.append("some theta1 standard errors are missing: the linear law is fitted "
                     "unweighted")
    whiten = np.eye(n) if sigma_t is None else np.linalg.inv(chol)
    weights = "none" if sigma_t is None else "used"

    def design_fit(w_mat: np.ndarray, yy: np.ndarray) -> np.ndarray:
        return _gls_line(x, yy, w_mat.T @ w_mat)

    p_hat = design_fit(whiten, y)
    design = np.column_stack([np.ones_like(x), x])
    resid = whiten @ (design @ p_hat - y)
    chi2 = float(resid @ resid)
    dof = n - 2
    wp = wred = float("nan")
    if weights == "used":
        weights, reason, wp, wred = core.weights_decision(whiten @ design, resid,
                                                          design @ p_hat)
        if weights == "refused":
            whiten = np.eye(n)
            weights = "refused"
            p_hat = design_fit(whiten, y)
            resid = design @ p_hat - y
            chi2 = float(resid @ resid)
            warns.append(core.refused_weights_warning(
                "fit_linear_law", "theta1 covariance", reason,
                chi2 / dof if dof > 0 else float("nan")))
    jac = whiten @ design
    unc = core.assess(jac, resid, weights=weights, what="fit_linear_law",
                      fitted=design @ p_hat, weights_p=wp, weights_redchi2=wred,
                      names=["tan_theta1_0", "alpha"])
    warns += list(unc.warnings)
    weights = unc.weights
    weighted = weights in ("used", "unverified", "rescaled")
    cov, redchi2 = unc.cov, unc.redchi2
    if theta1_cov_estimated and unc.method in ("weighted", "rescaled") and sigma_t is not None:
        design_x = design
        a_mat = np.linalg.solve(design_x.T @ design_x, design_x.T)
        p_hat = a_mat @ y
        cov = a_mat @ sigma_t @ a_mat.T * (1.0 if unc.method == "weighted" else wred)
        whiten = np.eye(n)
        resid = design @ p_hat - y
        unc = dataclasses.replace(unc, method="propagated", cov=cov, diagnostics={
            **unc.diagnostics, "covariance_method": "propagated"})
    samples = None
    if unc.method in ("weighted", "rescaled", "propagated") and theta1_samples_deg is not None:
        ts = np.tan(np.radians(np.asarray(theta1_samples_deg, dtype=float)))
        ts = ts[np.all(np.isfinite(ts), axis=1)]
        samples = design_fit(whiten, ts)
    elif n_boot and unc.method == "propagated":
        rng = np.random.default_rng(seed)
        ys = y[None, :] + rng.standard_normal((n_boot, n)) @ np.linalg.cholesky(sigma_t).T
        samples = design_fit(whiten, ys)
    elif n_boot and unc.method != "none":
        rng = np.random.default_rng(seed)
        e = unc.draws(n_boot, rng)
        # y* = model + Σ^{1/2} e*, refitted in closed form
        chol_w = np.linalg.inv(whiten)
        ys = (design @ p_hat)[None, :] - e @ chol_w.T
        samples = design_fit(whiten, ys)
    at_bound = np.zeros(2, dtype=bool)
    ests, more = estimates(["tan_theta1_0", "alpha"], p_hat, cov, at_bound, samples)
    warns += more
    if samples is None and unc.method != "none":
        tq = stats.t.ppf(0.975, dof) if dof > 0 else np.nan
        if unc.method in ("weighted", "propagated"):
            tq = 1.959963984540054
        ests = tuple(Estimate(e.name, e.value, e.std,
                              (e.value - tq * e.std, e.value + tq * e.std), True, e.at_bound)
                     for e in ests)
    if p_hat[1] < 0:
        warns.append(f"alpha = {p_hat[1]:.4g} < 0: the pillars lower theta1; "
                     "result.params keeps alpha = 0")
    theta1_0 = th1[chi == 0][0] if np.any(chi == 0) else math.degrees(math.atan(p_hat[0]))
    fitted = params.replace(theta1_deg=float(theta1_0), alpha=max(float(p_hat[1]), 0.0))
    extra = {"theta1_0_deg": math.degrees(math.atan(p_hat[0]))}
    return FitResult("linear_law", ests, fitted, n, chi2, redchi2, weighted,
                     resid, "absolute", warnings=tuple(warns),
                     correlation=core.correlation(cov), n_boot=0 if samples is None
                     else samples.shape[0], seed=seed, boot_samples=samples, extra=extra,
                     covariance=cov, weights=weights, covariance_method=unc.method,
                     diagnostics=unc.diagnostics)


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

    def make_fun(sub: StoppingData):
        w, _ = _weights(sub)
        chi_m2 = sub.chi_per_cm2 * PER_CM2

        def fun(x: np.ndarray) -> np.ndarray:
            tan1 = tan_theta1_of_chi(chi_m2, tan_theta1_0=math.tan(math.radians(x[0])),
                                     alpha=x[1], pillar_diameter_m=big_d, grain_diameter_m=d)
            model = hstop_over_d_model(sub.theta_deg, tan1, x[2], x[3], params)
            return (np.minimum(model, cap) - sub.hstop_over_d) * w
        return fun

    scale = [1.0, 1.0, 1.0, 0.1]
    out, data, wstate, wwarn, wp, wred = _solve_checked(make_fun, data, 4, x0, lower, upper,
                                                        scale, "fit_hstop_alpha")
    _, weighted = _weights(data)
    names = ["theta1_0_deg", "alpha", "theta2_deg", "lambda"]
    unc = _assess(out, data, wstate, "fit_hstop_alpha", names, wp, wred)
    cov, redchi2 = unc.cov, unc.redchi2
    samples = None
    if n_boot and unc.method != "none":
        samples = core.bootstrap_assessed(make_fun(data), unc, out.x, lower, upper, scale,
                                          n_boot, seed)
    ests, warns = estimates(names, out.x, cov, out.at_bound, samples, ["deg", "", "deg", ""])
    warns = wwarn + list(unc.warnings) + warns
    fitted = params.replace(theta1_deg=out.x[0], alpha=out.x[1], theta2_deg=out.x[2],
                            lambda_=out.x[3])
    return FitResult("hstop_alpha", ests, fitted, len(data), out.chi2, redchi2, weighted,
                     out.residuals, "absolute", warnings=tuple(warns),
                     correlation=core.correlation(cov), n_boot=n_boot, seed=seed,
                     boot_samples=samples,
                     extra={"tan_theta1_0": math.tan(math.radians(out.x[0]))},
                     covariance=cov, weights=unc.weights, covariance_method=unc.method,
                     diagnostics=unc.diagnostics)


def fit_hstop(data: StoppingData, *, params: ModelParams = PAPER, n_boot: int = 1000,
              seed: int | None = 0, global_alpha: bool = True) -> StoppingFitResult:
    """The paper's stopping fits in order: per-density θ1, the linear law, global α.

    The linear law is fitted by generalised least squares with the per-density fit's θ1
    covariance (the θ1 share θ2 and λ) and its 95 % intervals come from refitting the
    same line to every bootstrap resample of the per-density fit, so σ and interval carry
    the same errors. With a single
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
                             theta1_samples_deg=samples,
                             theta1_cov_deg2=per.covariance[2:, 2:], n_boot=n_boot,
                             seed=seed,
                             theta1_cov_estimated=per.covariance_method != "weighted")
        fitted = law.params
        if global_alpha and len(data) > 4:
            glob = fit_hstop_alpha(data, params=params, start=law.params, n_boot=n_boot,
                                   seed=seed)
    for r in (per, law, glob):
        if r is not None:
            warns += [f"{r.kind}: {w}" for w in r.warnings]
    return StoppingFitResult(per, law, glob, chis, fitted, tuple(warns))
