r"""Bounded least squares, covariance, the weights test and the bootstrap of every fit.

A fit is a residual function r(x) of the free parameters x (already divided by the data's
standard deviations when they are given), with box bounds. The optimum comes from
:func:`scipy.optimize.least_squares` (trust-region reflective, ``x_scale`` for parameters
of different magnitudes). One treatment of uncertainty serves every fit (``docs/fitting.md``):

* **Weights.** Given standard deviations σᵢ are used only if the weighted χ² is consistent
  with them: χ² inside the central 1 − :data:`WEIGHTS_P_VALUE` of the χ²(n − p)
  distribution (:func:`weights_inconsistency`). Otherwise they are refused: the fit is
  redone unweighted and a warning says so, with the weighted reduced χ².
* **Covariance.** Gauss–Newton

  .. math:: C = (J^T J)^{-1}\,s^2, \qquad s^2 = \begin{cases}\chi^2/(n-p) & \text{unweighted}
            \\ 1 & \text{weights accepted}\end{cases}

  (lmfit's ``scale_covar`` for unweighted fits, the stated σ for accepted weights;
  pseudo-inverse through the SVD of J, so an unidentifiable direction gives NaN errors and
  a warning rather than a huge number).
* **Bootstrap.** Residual bootstrap (:func:`residual_draws`): the centred residuals at the
  optimum, rescaled to the variance s² the covariance uses (factor √(n/(n − p)) unweighted),
  are resampled with replacement and added to the fitted model; every resample is refitted
  from the optimum; the 2.5 and 97.5 percentiles give the 95 % interval. It carries the same
  error as the covariance, so for a near-linear fit the interval is ≈ ±1.96 σ, while a
  curved or bounded fit shows its asymmetry. Inputs held fixed with a known uncertainty
  (θ1, θ2 in the flow fits) are drawn afresh for every resample (:mod:`.angles`).

Source: Davison & Hinkley, *Bootstrap Methods and their Application* (1997), Sec. 6.2.3
(residual resampling in regression, the √(n/(n − p)) leverage-free rescaling).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats
from scipy.optimize import least_squares

from .._validate import check_seed
from ..errors import ConvergenceError, ParameterError, RequestTooLargeError

#: most bootstrap resamples one fit may take (each is a full refit)
MAX_N_BOOT = 100_000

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
