"""Pouliquen's b with the h_stop law's uncertainty propagated (review of issue 11).

X = (h/d)^{3/2} h/h_stop depends on the stopping fit's θ1(0), θ2, λ; with the law held
fixed, b's σ and interval came from the flow scatter alone. Independent route: synthetic
stopping data (four densities, 0.3 d noise) and flow data (4 % noise) drawn from the truth
(b = 0.14, PAPER's law); the stopping fit is redone per seed, and its uncertainty must be
in b's errors. Two-sided bands over 200 seeds (binomial sd 1.5 %).

Measured (these seeds): σ covers 0.96, the bootstrap interval 0.915 (Gaussian draws of
(θ1, θ2, λ) through the curved h_stop map skew it low), sd(b)/median σ = 1.00; with the
law held fixed, σ covers 0.46.
"""

import numpy as np

from pillarflow.fitting import (
    FlowData,
    fit_hstop_per_density,
    fit_scaling,
    pouliquen_abscissa,
    synthetic_stopping,
)

Z95 = 1.959963984540054


def test_scaling_slope_carries_the_stopping_law_uncertainty():
    n = 25
    th = np.linspace(25.0, 32.0, n)
    hd = np.linspace(6.0, 14.0, n)
    cols = {"chi_per_cm2": np.zeros(n), "theta_deg": th, "h_over_d": hd}
    x_true = pouliquen_abscissa(FlowData.from_columns({**cols, "Q_tilde": np.ones(n)}))
    sig, boot, fixed, vals, sds = [], [], [], [], []
    for seed in range(200):
        stop = fit_hstop_per_density(synthetic_stopping(seed=7000 + seed, noise_over_d=0.3),
                                     n_boot=0)
        rng = np.random.default_rng(8000 + seed)
        q = 0.14 * x_true * np.exp(0.04 * rng.standard_normal(n))
        data = FlowData.from_columns({**cols, "Q_tilde": q})
        res = fit_scaling(data, stopping=stop, n_boot=200, seed=seed)
        e = res["b"]
        sig.append(abs(e.value - 0.14) <= Z95 * e.std)
        boot.append(e.ci95[0] <= 0.14 <= e.ci95[1])
        vals.append(e.value)
        sds.append(e.std)
        held = fit_scaling(data, params=stop.params, n_boot=0)
        assert any("held fixed" in w for w in held.warnings)
        fixed.append(abs(held.value("b") - 0.14) <= Z95 * held["b"].std)
    assert 0.90 <= np.mean(sig) <= 0.99, np.mean(sig)
    assert 0.88 <= np.mean(boot) <= 0.99, np.mean(boot)
    ratio = np.std(vals, ddof=1) / np.median(sds)
    assert 0.85 <= ratio <= 1.15, ratio
    assert np.mean(fixed) < 0.8, np.mean(fixed)  # the law's uncertainty is not negligible
