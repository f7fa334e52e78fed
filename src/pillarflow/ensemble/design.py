"""Uncertainty-aware design: the forest density that reaches a target with a stated confidence.

With the fit's posterior (:mod:`.posterior`) the critical density χ_c(x) of
:func:`pillarflow.design.critical_density` is a random variable: for each draw x_k of the
fitted parameters (β, C_d, I0, ... from their joint normal) the density needed for the
target flux ratio r is χ_c,k. At fixed θ and h the steady flux decreases as χ grows (the
forest only adds resistance), so a forest of density χ reaches Q(χ)/Q(0) ≤ r exactly for
the draws with χ_c,k ≤ χ, and

.. math:: P\\big(Q(\\chi)/Q(0) \\le r\\big) = F_{\\chi_c}(\\chi),

the CDF of χ_c. The density with confidence c (e.g. "a reduction to 2/3 with 95 %
confidence") is its c-quantile; from n draws we take the order statistic
χ_(⌈c n⌉) (at least a fraction c of the draws reach the target), and give a
distribution-free 95 % interval for the quantile from the binomial distribution of the
number of draws below it (e.g. Hahn & Meeker 1991, *Statistical Intervals*, Sec. 5.2).

Four numbers, four meanings (issue 21: a reader took the second for an interval of χ_c):

* the **c-quantile** of χ_c (``chi_c_quantile_per_m2``): the design density;
* its **Monte-Carlo interval** (``chi_c_quantile_mc_interval_per_m2``): where the
  c-quantile itself lies given the finite number of draws — a sampling error of the
  computation that shrinks as 1/√n, not the spread of χ_c;
* the **best-fit** χ_c (``chi_c_best_fit_per_m2``): at the fit's mean parameters;
* the **central 95 % interval** of χ_c (``chi_c_central_interval_per_m2``): its 2.5 % and
  97.5 % quantiles over the posterior — the uncertainty of χ_c itself, which holds the
  best-fit value whenever the posterior is not far from symmetric.
Draws for which the model has no steady bare-incline flow or no valid parameters are
counted and left out; draws that no non-overlapping forest can bring to r count as
χ_c = ∞ (never reached).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from .._validate import check_range, check_work, scalar
from ..errors import ParameterError, PillarflowError
from ..params import PAPER, PER_CM2, ModelParams, apply_overrides
from .distributions import Posterior, check_seed

MAX_DRAWS = 1e6
"""Most posterior draws of one design (about 1 ms each: a quarter of an hour)."""


@dataclass(frozen=True)
class ConfidentDensity:
    """The forest density reaching ``target_ratio`` with probability ``confidence``."""

    chi_m2: float
    confidence: float
    target_ratio: float
    theta_deg: float
    h_m: float
    chi_point_m2: float
    chi_ci95_m2: tuple[float, float]
    n_draws: int
    n_used: int
    n_invalid: int
    n_unreachable: int
    seed: int
    posterior: str
    #: 2.5 % and 97.5 % quantiles of χ_c over the posterior draws [m⁻²]
    chi_central95_m2: tuple[float, float] = (math.nan, math.nan)

    @property
    def chi_per_cm2(self) -> float:
        return self.chi_m2 / PER_CM2

    def to_dict(self) -> dict[str, Any]:
        """JSON keys (module docstring for what each number is).

        ``chi_c_m2``, ``chi_c_per_cm2``, ``chi_c_stems_per_ha`` and ``spacing_m`` are the
        design density as every ``design`` output gives it (here the c-quantile);
        ``chi_c_point_m2``, ``chi_c_point_per_cm2`` and ``chi_c_ci95_m2`` are the former
        names of the best fit and of the Monte-Carlo interval, kept as deprecated aliases.
        """
        lo, hi = self.chi_ci95_m2
        return {"chi_c_m2": self.chi_m2, "chi_c_per_cm2": self.chi_per_cm2,
                "chi_c_stems_per_ha": self.chi_m2 * 1e4,
                "spacing_m": self.chi_m2 ** -0.5 if self.chi_m2 > 0 else math.inf,
                "confidence": self.confidence, "target_ratio": self.target_ratio,
                "chi_c_quantile_per_m2": self.chi_m2,
                "chi_c_quantile_per_cm2": self.chi_per_cm2,
                "chi_c_quantile_mc_interval_per_m2": [lo, hi],
                "chi_c_quantile_mc_interval_level": 0.95,
                "chi_c_best_fit_per_m2": self.chi_point_m2,
                "chi_c_best_fit_per_cm2": self.chi_point_m2 / PER_CM2,
                "chi_c_central_interval_per_m2": list(self.chi_central95_m2),
                "chi_c_central_interval_level": 0.95,
                "chi_c_point_m2": self.chi_point_m2,
                "chi_c_point_per_cm2": self.chi_point_m2 / PER_CM2,
                "chi_c_ci95_m2": [lo, hi],
                "theta_deg": self.theta_deg, "h_m": self.h_m, "n_draws": self.n_draws,
                "n_used": self.n_used, "n_invalid": self.n_invalid,
                "n_unreachable": self.n_unreachable, "seed": self.seed,
                "posterior": self.posterior}


def critical_density_samples(theta_rad: float, h_m: float, target_ratio: float,
                             posterior: Posterior, *, params: ModelParams = PAPER,
                             inertial: bool = True, n_draws: int = 1000, seed: int = 0
                             ) -> tuple[np.ndarray, int]:
    """χ_c [m⁻²] for ``n_draws`` posterior draws (inf: unreachable), and the invalid count."""
    from ..design import critical_density

    draws = posterior.draw(int(n_draws), int(seed))
    out = []
    invalid = 0
    for row in draws:
        try:
            p = apply_overrides(params, {**posterior.fixed, **dict(
                zip(posterior.names, map(float, row), strict=True))})
        except PillarflowError:
            invalid += 1
            continue
        try:
            out.append(critical_density(theta_rad, h_m, target_ratio, params=p,
                                        inertial=inertial).chi_m2)
        except ParameterError as exc:
            if "not reached" in str(exc) or "overlap" in str(exc):
                out.append(math.inf)
            else:
                invalid += 1
    return np.asarray(out, dtype=float), invalid


def design_with_confidence(theta_rad: float, h_m: float, target_ratio: float,
                           posterior: Posterior, *, confidence: float = 0.95,
                           params: ModelParams = PAPER, inertial: bool = True,
                           n_draws: int = 1000, seed: int = 0) -> ConfidentDensity:
    """The density at which the flux falls to ``target_ratio`` × bare with probability
    ``confidence`` over the posterior (see the module docstring).

    Parameters
    ----------
    theta_rad, h_m, target_ratio
        As :func:`pillarflow.design.critical_density`.
    posterior : Posterior
        Joint normal of fitted parameters (names of :data:`pillarflow.params.OVERRIDE_KEYS`).
    confidence : float
        0 < c < 1, e.g. 0.95.
    n_draws, seed
        Monte-Carlo draws of the posterior and their seed.
    """
    from ..design import critical_density

    c = float(check_range("confidence", scalar("confidence", confidence), 0.0, 1.0))
    seed = check_seed(seed)
    if int(n_draws) != n_draws or n_draws < 10:
        raise ParameterError(f"draws = {n_draws!r} is out of range; valid range: draws >= 10")
    check_work("design --draws", float(n_draws), MAX_DRAWS, "posterior draws",
               hint="each draw solves the steady model; 1e5 draws give the 95 % quantile "
               "to well under 1 %")
    # the fit's own parameters: its free ones drawn, the ones it held fixed at their values
    base = apply_overrides(params, {**posterior.fixed, **dict(
        zip(posterior.names, map(float, posterior.mean), strict=True))})
    point = critical_density(theta_rad, h_m, target_ratio, params=base, inertial=inertial)
    chi, invalid = critical_density_samples(theta_rad, h_m, target_ratio, posterior,
                                            params=params, inertial=inertial,
                                            n_draws=n_draws, seed=seed)
    n = chi.size
    if n < 10:
        raise ParameterError(f"only {n} of {n_draws} posterior draws give a valid model; the "
                             "posterior is too wide for this design point")
    srt = np.sort(chi)
    k = math.ceil(c * n)  # 1-based order statistic
    value = float(srt[k - 1])
    lo_k = int(stats.binom.ppf(0.025, n, c))
    hi_k = int(stats.binom.ppf(0.975, n, c)) + 1
    ci = (float(srt[max(lo_k, 1) - 1]), float(srt[min(hi_k, n) - 1]))
    # the spread of chi_c itself: its 2.5 % and 97.5 % quantiles (order statistics as above)
    central = (float(srt[max(math.ceil(0.025 * n), 1) - 1]),
               float(srt[min(math.ceil(0.975 * n), n) - 1]))
    return ConfidentDensity(value, c, float(target_ratio), math.degrees(theta_rad),
                            float(h_m), point.chi_m2, ci, int(n_draws), int(n), invalid,
                            int(np.sum(~np.isfinite(chi))), int(seed), posterior.source,
                            central)


__all__ = ["ConfidentDensity", "critical_density_samples", "design_with_confidence"]
