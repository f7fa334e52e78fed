"""Coverage: over many seeds the 95 % intervals contain the true value ≈ 95 % of the time.

Independent route: the truth is known (the parameters that drew the synthetic data); the
fraction of seeds whose interval contains it is compared with the nominal 0.95. With 200
seeds the binomial standard deviation is 1.5 %, so [0.88, 0.99] is a loose, stable band.
"""

import math

import numpy as np
import pytest

from pillarflow import PAPER
from pillarflow.fitting import (
    FlowData,
    fit_flow,
    fit_flow_sequence,
    fit_hstop_per_density,
    fit_scaling,
    pouliquen_abscissa,
    synthetic_flow,
    synthetic_stopping,
)

Z95 = 1.959963984540054


def _rate(hits):
    return float(np.mean(hits))


def test_standard_error_coverage_hstop():
    truth = {"theta2_deg": 36.6, "lambda": 1.55, "theta1_deg[chi=0]": 22.2,
             "theta1_deg[chi=1]": math.degrees(math.atan(math.tan(math.radians(22.2))
                                                         + 10.2 * 1e4 * 9e-7))}
    hits = {k: [] for k in truth}
    for seed in range(200):
        data = synthetic_stopping(seed=1000 + seed, chi_per_cm2=(0.0, 1.0))
        res = fit_hstop_per_density(data, n_boot=0)
        for k, t in truth.items():
            e = res[k]
            hits[k].append(abs(e.value - t) <= Z95 * e.std)
    for k, h in hits.items():
        assert 0.88 <= _rate(h) <= 0.99, (k, _rate(h))


def test_standard_error_coverage_flow_sequence():
    hits = {"I0": [], "beta": [], "cd": []}
    truth = {"I0": 0.35, "beta": 1.5, "cd": 3.0}
    for seed in range(200):
        data = synthetic_flow(seed=2000 + seed, chi_per_cm2=(0.0, 0.51),
                              h_scan_over_d=(5.0, 7.0, 9.0, 11.0),
                              theta_scan_deg=(27.0, 28.5, 30.0, 31.5, 33.0))
        res = fit_flow_sequence(data, n_boot=0)
        for k, t in truth.items():
            hits[k].append(abs(res.value(k) - t) <= Z95 * res[k].std)
    for k, h in hits.items():
        assert 0.88 <= _rate(h) <= 0.99, (k, _rate(h))


def test_bootstrap_coverage_scaling_slope():
    """Percentile bootstrap (1000 resamples, vectorised) of Pouliquen's slope b."""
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
    assert 0.88 <= _rate(hits) <= 0.99, _rate(hits)


@pytest.mark.parametrize("n_seeds", [60])
def test_bootstrap_coverage_i0(n_seeds):
    """Percentile case bootstrap of the nonlinear I0 fit (solve_steady at chi = 0)."""
    hits = []
    for seed in range(n_seeds):
        data = synthetic_flow(seed=4000 + seed, chi_per_cm2=(0.0,),
                              h_scan_over_d=(5.0, 7.0, 9.0, 11.0, 13.0),
                              theta_scan_deg=(26.0, 27.5, 29.0, 30.5, 32.0, 33.5),
                              with_std=False)
        res = fit_flow(data, free=("i0",), params=PAPER.replace(i0=0.3), n_boot=100,
                       seed=seed)
        lo, hi = res["I0"].ci95
        hits.append(lo <= 0.35 <= hi)
    # 60 seeds: binomial sd 2.8 %, hence the wider band
    assert 0.85 <= _rate(hits) <= 1.0, _rate(hits)
