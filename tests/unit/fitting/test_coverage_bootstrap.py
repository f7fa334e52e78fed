"""Coverage of the bootstrap intervals over many seeds, in a two-sided band around 95 %.

Independent route: synthetic data drawn from known parameters (and, for the flow fit, an
uncertain θ1, θ2 drawn about the truth as a stopping fit would give them). The fraction of
seeds whose interval holds the truth must lie in [0.90, 0.99] over ≥ 200 seeds (binomial
sd 1.5 %): too narrow intervals (an error source left out) and too wide ones both fail.

Nonlinear refits are costly, so the flow test uses 39 resamples per seed and the interval
[min, max] of the 39 refits: for a calibrated bootstrap the truth is exchangeable with the
39 draws, so it falls outside their range with probability 2/40 — exactly 95 % nominal.
"""

import math

import numpy as np
import pytest

from pillarflow.fitting import (
    FlowData,
    fit_flow_sequence,
    fit_linear_law,
    fit_scaling,
    pouliquen_abscissa,
    synthetic_flow,
)
from pillarflow.fitting.angles import FrictionAngles

BAND = (0.90, 0.99)


def _rate(hits):
    return float(np.mean(hits))


def test_bootstrap_coverage_scaling_slope():
    """Residual bootstrap (1000 resamples, vectorised) of Pouliquen's slope b."""
    th = np.linspace(25.0, 32.0, 25)
    hd = np.linspace(6.0, 14.0, 25)
    cols = {"chi_per_cm2": np.zeros(25), "theta_deg": th, "h_over_d": hd}
    x = pouliquen_abscissa(FlowData.from_columns({**cols, "Q_tilde": np.ones(25)}))
    hits = []
    for seed in range(200):
        rng = np.random.default_rng(3000 + seed)
        q = 0.14 * x * np.exp(0.04 * rng.standard_normal(25))
        res = fit_scaling(FlowData.from_columns({**cols, "Q_tilde": q}), n_boot=1000,
                          seed=seed)
        lo, hi = res["b"].ci95
        hits.append(lo <= 0.14 <= hi)
        # σ and the interval carry the same error: half-width ≈ 1.96 σ
        assert (hi - lo) / (2 * 1.96 * res["b"].std) == pytest.approx(1, abs=0.25)
    assert BAND[0] <= _rate(hits) <= BAND[1], _rate(hits)


def test_bootstrap_coverage_linear_law_from_theta1_samples():
    """The line refitted to every θ1 resample (as fit_hstop does with its bootstrap)."""
    chi = np.array([0.0, 0.25, 0.51, 1.0])
    x = chi * 1e4 * 2e-3 * 450e-6
    th_true = np.degrees(np.arctan(0.4081 + 10.2 * x))
    sd = np.array([0.15, 0.12, 0.10, 0.08])
    cov = (0.6 + 0.4 * np.eye(4)) * np.outer(sd, sd)
    rng = np.random.default_rng(12)
    hits = {"tan_theta1_0": [], "alpha": []}
    for _ in range(300):
        th = rng.multivariate_normal(th_true, cov)
        # the sampling distribution of θ1 about its estimate, as a bootstrap gives it
        samples = th + rng.multivariate_normal(np.zeros(4), cov, size=400)
        res = fit_linear_law(chi, th, theta1_cov_deg2=cov, theta1_samples_deg=samples)
        for k, t in (("tan_theta1_0", 0.4081), ("alpha", 10.2)):
            lo, hi = res[k].ci95
            hits[k].append(lo <= t <= hi)
    for k, h in hits.items():
        assert BAND[0] <= _rate(h) <= BAND[1], (k, _rate(h))


def test_bootstrap_coverage_flow_i0_with_propagated_angles():
    """I0 on χ = 0 with θ1, θ2 uncertain: each resample draws its own (θ1, θ2)."""
    cov = np.array([[0.15**2, 0.5 * 0.15 * 0.8], [0.5 * 0.15 * 0.8, 0.8**2]])
    rng = np.random.default_rng(21)
    hits = []
    ratio = []
    for seed in range(200):
        data = synthetic_flow(seed=4000 + seed, chi_per_cm2=(0.0,),
                              h_scan_over_d=(5.0, 8.0, 11.0, 14.0),
                              theta_scan_deg=(26.0, 28.0, 30.0, 32.0), with_std=False)
        t1, t2 = rng.multivariate_normal([22.2, 36.6], cov)
        res = fit_flow_sequence(data, inertial=False, n_boot=39, seed=seed,
                                angles=FrictionAngles(t1, t2, cov))
        s = res.boot_samples[:, 0]
        s = s[np.isfinite(s)]
        assert s.size >= 37
        hits.append(s.min() <= 0.35 <= s.max())
        ratio.append(np.std(s, ddof=1) / res["I0"].std)
    assert BAND[0] <= _rate(hits) <= BAND[1], _rate(hits)
    # bootstrap spread and covariance σ carry the same errors (median over seeds)
    assert math.isclose(float(np.median(ratio)), 1.0, abs_tol=0.2), np.median(ratio)
