r"""Bounded least squares, covariance, the weights test and the bootstrap of every fit.

A fit is a residual function r(x) of the free parameters x (already divided by the data's
standard deviations when they are given), with box bounds. The optimum comes from
:func:`scipy.optimize.least_squares` (trust-region reflective, ``x_scale`` for parameters
of different magnitudes). One treatment of uncertainty serves every fit (``docs/fitting.md``):

* **Weights** (:func:`weights_decision`). Given standard deviations σᵢ are ``used`` when
  the weighted χ² is consistent with χ²(n − p) (central 1 − :data:`WEIGHTS_P_VALUE`);
  when it is not but the weighted residuals pass the constant-variance test they are
  ``rescaled`` (relative weights, covariance × χ²/(n − p)); otherwise ``refused`` (the fit
  is redone unweighted). Each case is said in a warning.
* **Covariance** (:func:`assess`, docs/fitting.md "The rule"). Trusted weights: the
  Gauss–Newton (JᵀJ)⁻¹ (pseudo-inverse through the SVD of J: an unidentifiable direction
  gives NaN errors and a warning). Otherwise the HC3 sandwich (:func:`hc3_covariance`,
  MacKinnon & White 1985; Long & Ervin 2000). 0 dof: no σ.
* **Diagnosis.** Koenker's studentized Breusch–Pagan test on the fitted values
  (:func:`breusch_pagan`), the weights' scale test, Cook's distance, leverages and the
  leave-one-out change of every parameter, in ``FitResult.diagnostics``.
* **Bootstrap.** Trusted weights: residual bootstrap (:func:`residual_draws`; i.i.d.
  errors). Otherwise the wild bootstrap (:meth:`Assessment.draws`: Rademacher signs on
  rᵢ/(1 − hᵢ), every point keeps its own error size). Every resample is refitted from
  the optimum; the 2.5 and 97.5 percentiles give the 95 % interval. Inputs held fixed with
  a known uncertainty (θ1, θ2 in the flow fits) are drawn afresh for every resample.

Sources: Davison & Hinkley, *Bootstrap Methods and their Application* (1997), Sec. 6.2.3
(residual resampling, the √(n/(n − p)) rescaling); White (1980), *Econometrica* 48, 817;
MacKinnon & White (1985), *J. Econometrics* 29, 305; Long & Ervin (2000), *Am. Stat.* 54,
217 (HC3); Koenker (1981), *J. Econometrics* 17, 107 (studentized Breusch–Pagan); Wu
(1986), *Ann. Stat.* 14, 1261 and Davidson & Flachaire (2008), *J. Econometrics* 146, 162
(wild bootstrap); Cook (1977), *Technometrics* 19, 15.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats
from scipy.optimize import least_squares

from .._validate import check_seed
from ..errors import ConvergenceError, ParameterError, RequestTooLargeError

#: most bootstrap resamples one fit may take (each is a full refit). A flow fit's resample
#: costs ~0.08 s on one core here (issue #22: 100 000 ran ~2.2 h with no progress), so
#: 20 000 is at most ~30 min; the Monte-Carlo error of a 2.5 % percentile is already
#: ~0.1 percentage point at 20 000 resamples, so more buys nothing a user can see.
MAX_N_BOOT = 20_000

ResidualFn = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class LsqOutcome:
    """Optimum of one least-squares problem (internal)."""

    x: np.ndarray
    residuals: np.ndarray
    jac: np.ndarray
    chi2: float
    at_bound: np.ndarray
    nfev: int


def solve(fun: ResidualFn, x0: Sequence[float], lower: Sequence[float],
          upper: Sequence[float], x_scale: Sequence[float], *, what: str = "fit",
          fast: bool = False) -> LsqOutcome:
    """Minimise ½‖r(x)‖² within bounds with ``scipy.optimize.least_squares``.

    ``fast=True`` (bootstrap refits from a nearby optimum) first tries the unbounded
    Levenberg–Marquardt method (MINPACK, about twice faster) and keeps its answer only if
    it lies strictly inside the bounds; otherwise the bounded trust-region method runs.
    """
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    x0 = np.clip(np.asarray(x0, dtype=float), lo, hi)
    # start strictly inside the box (trf needs it)
    span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    x0 = np.clip(x0, lo + 1e-9 * span, hi - 1e-9 * span)
    r0 = fun(x0)
    if not np.all(np.isfinite(r0)):
        raise ConvergenceError(f"{what}: residuals are not finite at the start {x0.tolist()}")
    scale = np.asarray(x_scale, dtype=float)
    if fast:
        with np.errstate(all="ignore"):
            res = least_squares(fun, x0, x_scale=scale, method="lm")
        if (res.status > 0 and np.all(np.isfinite(res.fun)) and np.all(res.x > lo)
                and np.all(res.x < hi)):
            return LsqOutcome(res.x, res.fun, res.jac, float(res.fun @ res.fun),
                              np.zeros(res.x.size, dtype=bool), res.nfev)
    res = least_squares(fun, x0, bounds=(lo, hi), x_scale=scale, method="trf")
    if res.status <= 0:
        raise ConvergenceError(f"{what}: least_squares failed: {res.message}")
    tol = 1e-6 * np.asarray(x_scale, dtype=float)
    at_bound = (np.abs(res.x - lo) <= tol) | (np.abs(hi - res.x) <= tol) | (res.active_mask != 0)
    return LsqOutcome(res.x, res.fun, res.jac, float(res.fun @ res.fun), at_bound, res.nfev)


def covariance(jac: np.ndarray, chi2: float, n: int, weighted: bool
               ) -> tuple[np.ndarray, float, bool]:
    """Covariance of the parameters, the reduced χ² and whether J has full rank.

    ``redchi2 = χ²/(n − p)`` (NaN when n ≤ p). Unweighted fits scale the covariance by it.
    """
    p = jac.shape[1]
    dof = n - p
    redchi2 = chi2 / dof if dof > 0 else float("nan")
    u, s, vt = np.linalg.svd(jac, full_matrices=False)
    full_rank = bool(s.size == p and s[-1] > 1e-10 * s[0]) if s.size else False
    with np.errstate(divide="ignore"):
        inv_s2 = np.where(s > 1e-10 * (s[0] if s.size else 1.0), 1.0 / s**2, np.nan)
    cov = (vt.T * inv_s2) @ vt
    if not full_rank:
        cov = np.full((p, p), np.nan)
    if not weighted:
        cov = cov * redchi2
    return cov, redchi2, full_rank


def correlation(cov: np.ndarray) -> np.ndarray:
    """Correlation matrix of a covariance matrix (NaN where a variance is 0 or NaN)."""
    sd = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        return cov / np.outer(sd, sd)


def resample_rows(strata: np.ndarray, n_boot: int, rng: np.random.Generator) -> np.ndarray:
    """Row indices of ``n_boot`` stratified case resamples, shape (n_boot, n) (no longer
    used by the fits, which use the residual bootstrap; kept for callers).

    Each stratum (e.g. one pillar density) keeps its number of rows; rows are drawn with
    replacement inside it.
    """
    strata = np.asarray(strata)
    n = strata.size
    out = np.empty((n_boot, n), dtype=np.intp)
    start = 0
    for label in np.unique(strata):
        idx = np.flatnonzero(strata == label)
        pick = rng.integers(0, idx.size, size=(n_boot, idx.size))
        out[:, start:start + idx.size] = idx[pick]
        start += idx.size
    return out


def check_n_boot(n_boot: int) -> int:
    """0 (no bootstrap) or at least 20 resamples."""
    if (isinstance(n_boot, (bool, np.bool_)) or not isinstance(n_boot, (int, np.integer))
            or (n_boot != 0 and n_boot < 20)):
        raise ParameterError(f"n_boot = {n_boot!r} must be 0 (no bootstrap) or an integer >= 20")
    if n_boot > MAX_N_BOOT:  # each resample is a full refit: refuse what cannot end
        raise RequestTooLargeError(f"n_boot = {int(n_boot)} resamples (each a full refit) is "
                                   f"more than one fit may take; valid range: 20 <= n_boot <= "
                                   f"{MAX_N_BOOT} (or 0)")
    return int(n_boot)


WEIGHTS_P_VALUE = 1e-3
"""Two-sided level of the χ² test of given weights: refused when P(χ²) < 0.0005 or > 0.9995."""


def weights_inconsistency(chi2: float, dof: int) -> str | None:
    """Why the given σ are inconsistent with the scatter, or None when they are consistent.

    The weighted χ² of a correct model with correct σ follows χ²(dof); the weights are
    refused when χ² falls outside its central 1 − :data:`WEIGHTS_P_VALUE` (e.g. for 20 dof,
    reduced χ² outside [0.31, 2.4]). With dof ≤ 0 there is no test (None).
    """
    if dof <= 0 or not np.isfinite(chi2):
        return None
    lo = stats.chi2.ppf(WEIGHTS_P_VALUE / 2, dof)
    hi = stats.chi2.isf(WEIGHTS_P_VALUE / 2, dof)
    if lo <= chi2 <= hi:
        return None
    return (f"weighted reduced chi2 = {chi2 / dof:.3g} over {dof} dof, outside "
            f"[{lo / dof:.3g}, {hi / dof:.3g}] (chi2 test at p = {WEIGHTS_P_VALUE:g})")


def refused_weights_warning(what: str, column: str, reason: str, redchi2: float) -> str:
    """The warning of a fit whose weights were refused (one wording for every fit)."""
    return (f"{what}: the weights 1/{column} are inconsistent with the scatter ({reason}); "
            f"they were refused: the fit is unweighted, its covariance scaled by its "
            f"reduced chi2 = {redchi2:.3g}")


def residual_draws(resid: np.ndarray, n_params: int, n_boot: int, rng: np.random.Generator,
                   weighted: bool) -> np.ndarray:
    """Resampled residuals (n_boot, n) for the residual bootstrap (module docstring).

    The residuals at the optimum are centred and rescaled to the variance the covariance
    assumes: s² = χ²/(n − p) unweighted (factor √(n/(n − p))), 1 with accepted weights.
    """
    r = np.asarray(resid, dtype=float)
    n = r.size
    u = r - r.mean()
    if weighted:
        rms = float(np.sqrt(np.mean(u**2)))
        u = u / rms if rms > 0 else u
    elif n > n_params:
        u = u * np.sqrt(n / (n - n_params))
    return u[rng.integers(0, n, size=(n_boot, n))]


def perturbed(fun: ResidualFn, resid: np.ndarray, draw: np.ndarray) -> ResidualFn:
    """Residuals of a resampled data set: r*(x) = r(x) − r̂ + ε*.

    Exact for residuals linear in the data, (m(x) − y)/σ or ln(m(x)/y)/s: the resample is
    y* = m(x̂) + σ ε* (ε* from :func:`residual_draws`).
    """
    shift = np.asarray(draw, dtype=float) - np.asarray(resid, dtype=float)

    def fun_b(x: np.ndarray) -> np.ndarray:
        return fun(x) + shift
    return fun_b


def bootstrap(fun: ResidualFn, resid: np.ndarray, x_opt: np.ndarray,
              lower: Sequence[float], upper: Sequence[float], x_scale: Sequence[float],
              n_boot: int, seed: int | None, *, weighted: bool) -> np.ndarray:
    """Residual bootstrap of one fit: samples (n_boot, p), NaN rows where a refit failed."""
    rng = np.random.default_rng(check_seed("seed", seed))
    draws = residual_draws(resid, x_opt.size, n_boot, rng, weighted)
    samples = np.full((n_boot, x_opt.size), np.nan)
    for b in range(n_boot):
        try:
            samples[b] = solve(perturbed(fun, resid, draws[b]), x_opt, lower, upper, x_scale,
                               fast=True).x
        except (ConvergenceError, ParameterError, ValueError, np.linalg.LinAlgError):
            continue
    return samples


def percentile_ci(samples: np.ndarray, level: float = 0.95) -> np.ndarray:
    """Percentile intervals (p, 2) of bootstrap samples (NaN rows ignored)."""
    q = 50 * (1 - level)
    ok = np.all(np.isfinite(samples), axis=1)
    if ok.sum() < 2:
        return np.full((samples.shape[1], 2), np.nan)
    return np.percentile(samples[ok], [q, 100 - q], axis=0).T


def failed_fraction(samples: np.ndarray) -> float:
    """Fraction of bootstrap resamples whose refit failed."""
    if samples.shape[0] == 0:
        return 0.0
    return float(np.mean(~np.all(np.isfinite(samples), axis=1)))


# --------------------------------------------------------------------------------------
# Issue 20: uncertainties that do not assume the error model (docs/fitting.md, "Rule").
# --------------------------------------------------------------------------------------

MIN_DOF_PER_PARAM = 1.0
"""Smallest (n − p)/p at which given weights are tested (below it: ``unverified``)."""

HC_FEW_DOF_PER_PARAM = 3.0
"""Below this (n − p)/p the sandwich errors are said to rest on few residuals (HC3 is then
conservative: on 2 densities × 6 points its σ is ≈ 1.4 × the spread)."""

BP_P_VALUE = 0.01
"""Level of the Koenker–Breusch–Pagan test: constant variance rejected when p < 0.01."""

COOKS_WARN = 1.0
"""Cook's distance above which one point is said to move the fit on its own."""

HC_POWER = 2.0
"""Exponent of (1 − hᵢ) in the sandwich covariance: 2 is HC3 (1 would be HC2)."""

WILD_POWER = 2.0
"""Exponent of (1 − hᵢ) in the wild bootstrap's residuals: 2, rᵢ/(1 − hᵢ), the HC3 form,
so that for a linear fit the bootstrap covariance is the HC3 covariance itself and σ and
the interval agree. (The HC2 form rᵢ/√(1 − hᵢ) gave a spread 0.82–0.95 × σ and intervals
covering 0.78–0.86 on the 40-point relative-noise stopping fits.)"""

SHARE_WARN = 0.8
"""Share of one point in a parameter's sandwich variance above which it "carries" it."""


def weights_scale_p(chi2: float, dof: int) -> float:
    """Two-sided p-value of the weighted χ² against χ²(dof): 2 min(F, 1 − F) (NaN if dof ≤ 0)."""
    if dof <= 0 or not np.isfinite(chi2):
        return float("nan")
    return float(min(1.0, 2.0 * min(stats.chi2.cdf(chi2, dof), stats.chi2.sf(chi2, dof))))


def leverages(jac: np.ndarray) -> np.ndarray:
    """Diagonal hᵢ of the hat matrix J (JᵀJ)⁺ Jᵀ (rows of U of the thin SVD, squared)."""
    u, s, _ = np.linalg.svd(jac, full_matrices=False)
    keep = s > 1e-10 * (s[0] if s.size else 1.0)
    return np.sum(u[:, keep] ** 2, axis=1)


def breusch_pagan(resid: np.ndarray, z: np.ndarray) -> tuple[float, float, int]:
    r"""Koenker's studentized Breusch–Pagan test of constant variance.

    Regress rᵢ² on [1, zᵢ]; under constant variance LM = n R² ~ χ²(k), k the rank of z
    beyond the constant (Koenker 1981, J. Econometrics 17, 107; robust to non-normal
    errors, unlike the original Breusch & Pagan 1979 statistic).

    Returns (LM, p-value, k); (NaN, NaN, 0) when it cannot be computed.
    """
    r2 = np.asarray(resid, dtype=float) ** 2
    n = r2.size
    z = np.asarray(z, dtype=float).reshape(n, -1)
    z = z[:, np.all(np.isfinite(z), axis=0)]
    if z.shape[1]:
        sd = z.std(axis=0)
        z = (z[:, sd > 0] - z[:, sd > 0].mean(axis=0)) / np.where(sd[sd > 0] > 0, sd[sd > 0], 1)
    design = np.column_stack([np.ones(n), z])
    k = int(np.linalg.matrix_rank(design)) - 1
    tss = float(np.sum((r2 - r2.mean()) ** 2))
    if k < 1 or n <= k + 1 or tss <= 0:
        return float("nan"), float("nan"), 0
    coef = np.linalg.lstsq(design, r2, rcond=None)[0]
    rss = float(np.sum((r2 - design @ coef) ** 2))
    lm = n * (1.0 - rss / tss)
    return float(lm), float(stats.chi2.sf(lm, k)), k


def hc3_covariance(jac: np.ndarray, resid: np.ndarray, lev: np.ndarray | None = None
                   ) -> np.ndarray:
    r"""HC3 sandwich covariance of a least-squares optimum.

    .. math:: C = (J^TJ)^{-1}\,J^T\,\mathrm{diag}\!\left(\frac{r_i^2}{(1-h_i)^2}\right)J
              \,(J^TJ)^{-1}

    with J the Jacobian of the residuals at the optimum and hᵢ the leverages. Valid for any
    variance pattern; the (1 − hᵢ)⁻² factor makes it the (approximate) jackknife, so a
    high-leverage point counts with its leave-one-out residual instead of its near-zero
    residual (MacKinnon & White 1985; Long & Ervin 2000 recommend it for n < 250). NaN
    where J lacks full rank or a point has hᵢ = 1 (it alone determines a direction).
    """
    p = jac.shape[1]
    u, s, vt = np.linalg.svd(jac, full_matrices=False)
    if s.size < p or s[-1] <= 1e-10 * s[0]:
        return np.full((p, p), np.nan)
    h = np.sum(u**2, axis=1) if lev is None else lev
    one_h = 1.0 - h
    with np.errstate(divide="ignore", invalid="ignore"):
        ut = np.where(one_h > 1e-8, resid / one_h ** (HC_POWER / 2), np.nan)
    if not np.all(np.isfinite(ut)):
        return np.full((p, p), np.nan)
    bread = (vt.T / s**2) @ vt
    meat = (jac * ut[:, None] ** 2).T @ jac
    c = bread @ meat @ bread
    return 0.5 * (c + c.T)


@dataclass(frozen=True)
class Assessment:
    """Covariance, its method, the residual diagnosis and the bootstrap errors of one fit.

    ``method`` is ``weighted`` ((JᵀJ)⁻¹ with accepted σ), ``hc3`` (sandwich) or ``none``
    (no σ: 0 degrees of freedom or a rank-deficient J). ``wild`` selects the bootstrap:
    wild (Rademacher signs on the leverage-corrected residuals rᵢ/(1 − hᵢ)) for ``hc3``,
    residual resampling (i.i.d. errors) for ``weighted``.
    """

    cov: np.ndarray
    method: str
    weights: str
    redchi2: float
    diagnostics: dict
    warnings: tuple[str, ...]
    resid: np.ndarray
    lev: np.ndarray
    loo: np.ndarray

    @property
    def wild(self) -> bool:
        return self.method not in ("weighted", "rescaled")

    def draws(self, n_boot: int, rng: np.random.Generator) -> np.ndarray:
        """Bootstrap errors ε* (n_boot, n): the resample's residuals at the optimum."""
        p = self.cov.shape[0]
        if not self.wild:
            return residual_draws(self.resid, p, n_boot, rng, self.method == "weighted")
        with np.errstate(divide="ignore", invalid="ignore"):
            ut = np.where(1.0 - self.lev > 1e-8,
                          self.resid / (1.0 - self.lev) ** (WILD_POWER / 2), 0.0)
        signs = rng.integers(0, 2, size=(n_boot, ut.size)) * 2.0 - 1.0   # Rademacher
        return signs * ut


def assess(jac: np.ndarray, resid: np.ndarray, *, weights: str, what: str,
           fitted: np.ndarray | None = None, rows: Sequence[int] | None = None,
           weights_p: float = float("nan"), weights_redchi2: float = float("nan"),
           names: Sequence[str] | None = None) -> Assessment:
    """The covariance rule of every fit (docs/fitting.md, "Rule"), with its diagnosis.

    Parameters
    ----------
    jac, resid : ndarray
        Jacobian (n, p) and residuals (n,) at the optimum of the fit actually reported.
    weights : str
        ``none`` (no σ given), ``used`` (σ given, passed the χ² scale test) or ``refused``.
    what : str
        Name of the fit, for the warnings.
    fitted : ndarray, optional
        Fitted values (the Breusch–Pagan regressor; default: the columns of J).
    rows : sequence of int, optional
        Table rows of the residuals (for the leverage warning).
    weights_p, weights_redchi2 : float
        p-value and reduced χ² of the weights' scale test (before a refusal).
    names : sequence of str, optional
        Parameter names, for the leave-one-out entry.

    Rule: accepted weights whose weighted residuals pass the constant-variance test give
    the weighted covariance (JᵀJ)⁻¹ and the residual bootstrap; otherwise (no weights,
    refused weights, or weights whose relative sizes the test contradicts) the HC3
    sandwich and the wild bootstrap. Fewer than ``MIN_DOF_PER_PARAM`` dof per parameter:
    weights ``unverified`` (they cannot be tested) with a warning; 0 dof: no σ (NaN).
    """
    jac = np.asarray(jac, dtype=float)
    r = np.asarray(resid, dtype=float)
    n, p = jac.shape
    dof = n - p
    rows = list(range(n)) if rows is None else [int(i) for i in rows]
    names = [f"p{j}" for j in range(p)] if names is None else list(names)
    warns: list[str] = []
    chi2 = float(r @ r)
    redchi2 = chi2 / dof if dof > 0 else float("nan")
    lev = leverages(jac) if n else np.zeros(0)
    bp_stat, bp_p, bp_k = (breusch_pagan(r, bp_regressors(jac, fitted)) if dof > 0
                           else (float("nan"), float("nan"), 0))
    hetero = bool(np.isfinite(bp_p) and bp_p < BP_P_VALUE)
    few = dof < MIN_DOF_PER_PARAM * p
    state = weights
    if dof <= 0:
        cov = np.full((p, p), np.nan)
        method = "none"
        warns.append(f"{what}: {n} points for {p} free parameters (0 degrees of freedom): "
                     "the residuals cannot estimate an error; no standard error or interval "
                     "is reported")
        if weights == "used":
            state = "unverified"
    elif weights in ("used", "rescaled") and not hetero:
        cov, _, _ = covariance(jac, chi2, n, weights == "used")
        method = "weighted" if weights == "used" else "rescaled"
        if weights == "rescaled":
            warns.append(f"{what}: the given standard deviations are off in scale (weighted "
                         f"reduced chi2 = {weights_redchi2:.3g}, scale test p = "
                         f"{weights_p:.2g}) but not in their relative sizes "
                         f"(Koenker-Breusch-Pagan p = {bp_p:.2g}): they are kept as relative "
                         f"weights and the covariance is scaled by the reduced chi2 "
                         f"(sigma x {math.sqrt(weights_redchi2):.3g})")
        if few and weights == "used":
            state = "unverified"
            warns.append(f"{what}: {dof} degrees of freedom for {p} parameters (below "
                         f"{MIN_DOF_PER_PARAM:g} per parameter): the given standard "
                         "deviations cannot be tested against the scatter; the errors rest "
                         "on them unverified")
    else:
        cov = hc3_covariance(jac, r, lev)
        method = "hc3"
        if weights == "used":
            warns.append(f"{what}: the weighted residuals' variance is not constant "
                         f"(Koenker-Breusch-Pagan p = {bp_p:.2g}): the relative sizes of the "
                         "given standard deviations are contradicted; the covariance is the "
                         "HC3 sandwich and the interval a wild bootstrap")
        elif hetero:
            warns.append(f"{what}: the residuals' variance is not constant "
                         f"(Koenker-Breusch-Pagan p = {bp_p:.2g}, n R2 = {bp_stat:.3g} on "
                         f"{bp_k} regressor(s)); the covariance is the HC3 sandwich and the "
                         "interval a wild bootstrap, which do not assume it")
        if dof < HC_FEW_DOF_PER_PARAM * p:
            warns.append(f"{what}: {dof} degrees of freedom for {p} parameters (below "
                         f"{HC_FEW_DOF_PER_PARAM:g} per parameter): the HC3 standard errors "
                         "rest on few residuals; they are conservative on average but "
                         "themselves uncertain")
    # leverage: Cook's distance and the one-step leave-one-out change of every parameter
    s2 = redchi2 if np.isfinite(redchi2) and redchi2 > 0 else float("nan")
    with np.errstate(divide="ignore", invalid="ignore"):
        one_h = np.maximum(1.0 - lev, 1e-300)
        cook = r**2 * lev / (p * s2 * one_h**2) if n else np.zeros(0)
        u, s, vt = np.linalg.svd(jac, full_matrices=False)
        keep = s > 1e-10 * (s[0] if s.size else 1.0)
        pinv = (vt[keep].T / s[keep]) @ u[:, keep].T           # (JᵀJ)⁺ Jᵀ, (p, n)
        loo = (pinv * (r / one_h)[None, :]).T                   # Δx when row i is left out
        sd = np.sqrt(np.where(np.diag(cov) > 0, np.diag(cov), np.nan))
        loo_sigma = np.nanmax(np.abs(loo) / sd, axis=0) if n and np.any(np.isfinite(sd)) \
            else np.full(p, np.nan)
    cook_f = np.where(np.isfinite(cook), cook, -np.inf)
    i_max = int(np.argmax(cook_f)) if n else 0
    max_cook = float(cook[i_max]) if n and np.isfinite(cook[i_max]) else float("nan")
    i_lev = int(np.argmax(lev)) if n else 0
    # share of each point in the sandwich variance Σᵢ Δᵢ Δᵢᵀ of every parameter
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        share = loo**2 / np.sum(loo**2, axis=0) if n else np.zeros((0, p))
    share = np.where(np.isfinite(share), share, 0.0)
    i_sh, j_sh = np.unravel_index(int(np.argmax(share)), share.shape) if share.size \
        else (0, 0)
    max_share = float(share[i_sh, j_sh]) if share.size else float("nan")
    treated = ("its effect is in the HC3 covariance" if method == "hc3" else
               "the weighted covariance assumes the stated sigma hold there")
    # with dof < 2 p every point is influential by construction: reported, not warned
    flag = dof >= 2 * p
    if flag and np.isfinite(max_cook) and max_cook > COOKS_WARN:
        shift = ", ".join(f"{nm} by {abs(loo[i_max, j]):.3g}" for j, nm in enumerate(names))
        warns.append(f"{what}: row {rows[i_max]} has Cook's distance {max_cook:.3g} "
                     f"(> {COOKS_WARN:g}, leverage {lev[i_max]:.3g}): leaving it out moves "
                     f"{shift}; {treated}; check the point")
    if flag and np.isfinite(max_share) and max_share > SHARE_WARN:
        warns.append(f"{what}: row {rows[i_sh]} carries {100 * max_share:.0f} % of the "
                     f"variance of {names[j_sh]} (leave-one-out change "
                     f"{abs(loo[i_sh, j_sh]):.3g}, leverage {lev[i_sh]:.3g}): that parameter "
                     f"rests on one point; {treated}")
    diag = {
        "covariance_method": method,
        "breusch_pagan_stat": _f(bp_stat), "breusch_pagan_df": int(bp_k),
        "breusch_pagan_p": _f(bp_p),
        "constant_variance": None if not np.isfinite(bp_p) else not hetero,
        "reduced_chi2": _f(redchi2), "dof": int(dof),
        "dof_per_param": _f(dof / p) if p else None,
        "weights_scale_p": _f(weights_p), "weights_reduced_chi2": _f(weights_redchi2),
        "max_cooks_distance": _f(max_cook), "max_cooks_row": rows[i_max] if n else None,
        "max_leverage": _f(float(lev[i_lev])) if n else None,
        "max_leverage_row": rows[i_lev] if n else None,
        "max_point_share": _f(max_share), "max_point_share_row": rows[i_sh] if n else None,
        "max_point_share_param": names[j_sh] if n else None,
        "loo_max_shift_sigma": {nm: _f(float(v)) for nm, v in zip(names, loo_sigma,
                                                                   strict=True)},
    }
    return Assessment(cov, method, state, redchi2, diag, tuple(warns), r, lev, loo)


def _f(v: float) -> float | None:
    return float(v) if v is not None and np.isfinite(v) else None


def weights_test(chi2: float, dof: int) -> tuple[str | None, float, float]:
    """(reason to refuse or None, two-sided p, reduced χ²) of given weights."""
    return (weights_inconsistency(chi2, dof), weights_scale_p(chi2, dof),
            chi2 / dof if dof > 0 else float("nan"))


def bp_regressors(jac: np.ndarray, fitted: np.ndarray | None) -> np.ndarray:
    """Regressor of the variance test: the fitted values (variance as a function of the
    mean, one degree of freedom: the most power against relative noise, a noise floor or
    σ ∝ Q̃^k), else the columns of J."""
    return np.asarray(jac, dtype=float) if fitted is None else np.asarray(fitted, float)


def weights_decision(jac: np.ndarray, resid: np.ndarray, fitted: np.ndarray | None
                     ) -> tuple[str, str | None, float, float]:
    """What to do with given σ at the weighted optimum: ``used``, ``rescaled``, ``refused``.

    ``used`` when the weighted χ² passes the scale test (:func:`weights_inconsistency`);
    otherwise ``rescaled`` when the weighted residuals pass the constant-variance test
    (the σ are right in their relative sizes, wrong in scale: kept as relative weights,
    covariance × reduced χ²), else ``refused`` (wrong relative sizes: unweighted refit).
    Returns (state, reason of the scale test or None, its two-sided p, reduced χ²).
    """
    r = np.asarray(resid, dtype=float)
    dof = r.size - np.asarray(jac).shape[1]
    reason, wp, wred = weights_test(float(r @ r), dof)
    if reason is None:
        return "used", None, wp, wred
    _, bp_p, _ = breusch_pagan(r, bp_regressors(jac, fitted))
    if np.isfinite(bp_p) and bp_p >= BP_P_VALUE and dof >= MIN_DOF_PER_PARAM * \
            np.asarray(jac).shape[1]:
        return "rescaled", reason, wp, wred
    return "refused", reason, wp, wred


def bootstrap_assessed(fun: ResidualFn, unc: Assessment, x_opt: np.ndarray,
                       lower: Sequence[float], upper: Sequence[float],
                       x_scale: Sequence[float], n_boot: int, seed: int | None
                       ) -> np.ndarray:
    """Bootstrap of one fit with the errors of its assessment (wild or residual)."""
    rng = np.random.default_rng(check_seed("seed", seed))
    draws = unc.draws(n_boot, rng)
    samples = np.full((n_boot, x_opt.size), np.nan)
    for b in range(n_boot):
        try:
            samples[b] = solve(perturbed(fun, unc.resid, draws[b]), x_opt, lower, upper,
                               x_scale, fast=True).x
        except (ConvergenceError, ParameterError, ValueError, np.linalg.LinAlgError):
            continue
    return samples
