"""Assemble estimates and warnings from an optimum, a covariance and bootstrap samples."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import core
from .results import Estimate


def estimates(names: Sequence[str], x: np.ndarray, cov: np.ndarray, at_bound: np.ndarray,
              samples: np.ndarray | None, units: Sequence[str] | None = None
              ) -> tuple[tuple[Estimate, ...], list[str]]:
    """Free estimates and the warnings they raise (bound hit, failed resamples)."""
    warns: list[str] = []
    ci = None if samples is None else core.percentile_ci(samples)
    out = []
    std = np.sqrt(np.where(np.diag(cov) >= 0, np.diag(cov), np.nan))
    for i, name in enumerate(names):
        ci_i = None if ci is None else (float(ci[i, 0]), float(ci[i, 1]))
        out.append(Estimate(name, float(x[i]), float(std[i]), ci_i, True, bool(at_bound[i]),
                            "" if units is None else units[i]))
        if at_bound[i]:
            warns.append(f"{name} = {x[i]:.6g} is at a bound of its allowed range; its "
                         "standard error and interval are not reliable")
    if np.any(~np.isfinite(std)):
        bad = [n for n, s in zip(names, std, strict=True) if not np.isfinite(s)]
        warns.append(f"no standard error for {', '.join(bad)}: the data do not determine "
                     "it (too few points or a flat direction of the fit)")
    if samples is not None:
        frac = core.failed_fraction(samples)
        if frac > 0.05:
            warns.append(f"{100 * frac:.1f} % of the bootstrap refits failed; the 95 % "
                         "intervals may be too narrow")
    return tuple(out), warns
