"""Coverage of the standard-error intervals: over many seeds ±1.96 σ holds the truth ≈ 95 %.

Independent route: the truth is known (the parameters that drew the synthetic data); the
fraction of seeds whose interval contains it is compared with the nominal 0.95 in a
TWO-SIDED band. With 200 seeds the binomial standard deviation is 1.5 %, so [0.90, 0.99]
fails intervals that are too narrow (σ missing an error source) as well as too wide.
The bootstrap intervals are tested the same way in ``test_coverage_bootstrap.py``.
"""

import math

import numpy as np
import pytest

from pillarflow import PAPER
from pillarflow.fitting import (
    FlowData,
    fit_flow_sequence,
    fit_hstop_per_density,
    fit_linear_law,
    fit_scaling,
    pouliquen_abscissa,
    synthetic_flow,
    synthetic_stopping,
)
from pillarflow.fitting.angles import FrictionAngles

Z95 = 1.959963984540054
BAND = (0.90, 0.99)
N_SEEDS = 200

# (θ1, θ2) uncertainty of a stopping fit, about what fit_hstop gives on the paper's campaign
ANGLE_STD_DEG = (0.15, 0.8)
ANGLE_CORR = 0.5


def _rate(hits):
    return float(np.mean(hits))


def _assert_sigma_matches_scatter(values, stds, truth, tol=0.2):
    """σ against the spread of the estimates over the seeds: sd(estimates)/median(σ) in
    [1 − tol, 1 + tol]. The coverage band alone lets σ 30 % too wide pass (±2.55 σ covers
    98.9 %); with 200 seeds the sample sd is good to ≈ 5 %, so ±20 % fails that."""
    v = np.asarray(values, dtype=float)
    s = np.asarray(stds, dtype=float)
    ratio = float(np.std(v, ddof=1) / np.median(s))
    assert 1 - tol <= ratio <= 1 + tol, (truth, ratio)


def _angle_cov():
    s1, s2 = ANGLE_STD_DEG
    c = ANGLE_CORR * s1 * s2
    return np.array([[s1**2, c], [c, s2**2]])


def test_standard_error_coverage_hstop():
    truth = {"theta2_deg": 36.6, "lambda": 1.55, "theta1_deg[chi=0]": 22.2,
             "theta1_deg[chi=1]": math.degrees(math.atan(math.tan(math.radians(22.2))
                                                         + 10.2 * 1e4 * 9e-7))}
    hits = {k: [] for k in truth}
    vals: dict = {}
    sds: dict = {}
    for seed in range(N_SEEDS):
        data = synthetic_stopping(seed=1000 + seed, chi_per_cm2=(0.0, 1.0))
        res = fit_hstop_per_density(data, n_boot=0)
        assert res.weights == "used"  # the stated 0.7 d noise is the true one
        for k, t in truth.items():
            e = res[k]
            hits[k].append(abs(e.value - t) <= Z95 * e.std)
            vals.setdefault(k, []).append(e.value)
            sds.setdefault(k, []).append(e.std)
    for k, h in hits.items():
        assert BAND[0] <= _rate(h) <= BAND[1], (k, _rate(h))
    # θ1 is near-linear: σ matches the scatter. θ2 and λ are not (θ2's σ spans 0.7°–52° over
    # these seeds and (θ2 − truth)/σ lies in [−6.4, +0.9]: the σ interval is lopsided; the
    # bootstrap interval is the guide there, docs/fitting.md)
    # (measured ratios 1.09 and 1.07; ±15 % fails a σ 30 % too wide: 0.84)
    for k in ("theta1_deg[chi=0]", "theta1_deg[chi=1]"):
        _assert_sigma_matches_scatter(vals[k], sds[k], k, tol=0.15)


def test_standard_error_coverage_flow_with_propagated_angles():
    """θ1, θ2 are fixed at an uncertain stopping-fit estimate (drawn about the truth); the
    flow fit's σ must carry that uncertainty. Without it I0's coverage collapses."""
    truth = {"I0": 0.35, "beta": 1.5, "cd": 3.0}
    cov = _angle_cov()
    rng = np.random.default_rng(7)
    hits = {k: [] for k in truth}
    vals = {k: [] for k in truth}
    sds = {k: [] for k in truth}
    hits_fixed = []
    for seed in range(N_SEEDS):
        data = synthetic_flow(seed=2000 + seed, chi_per_cm2=(0.0, 0.51),
                              h_scan_over_d=(5.0, 7.0, 9.0, 11.0),
                              theta_scan_deg=(27.0, 28.5, 30.0, 31.5, 33.0))
        t1, t2 = rng.multivariate_normal([22.2, 36.6], cov)
        res = fit_flow_sequence(data, n_boot=0, angles=FrictionAngles(t1, t2, cov))
        for k, t in truth.items():
            hits[k].append(abs(res.value(k) - t) <= Z95 * res[k].std)
            vals[k].append(res.value(k))
            sds[k].append(res[k].std)
        # the same fit without the angles' uncertainty (today's CLI): σ too small
        s_fit = math.sqrt(res.covariance[0, 0] - _angle_var_i0(res))
        hits_fixed.append(abs(res.value("I0") - 0.35) <= Z95 * s_fit)
    for k, h in hits.items():
        assert BAND[0] <= _rate(h) <= BAND[1], (k, _rate(h))
        # measured ratios 0.94 (I0), 1.00 (β), 1.03 (C_d); σ 30 % too wide gives ≤ 0.79
        _assert_sigma_matches_scatter(vals[k], sds[k], k)
    assert _rate(hits_fixed) < 0.85, _rate(hits_fixed)


def _angle_var_i0(res) -> float:
    """The angle part of var(I0), S Σθ Sᵀ, from the joint covariance (column I0 = Σθ Sᵀ)."""
    c = np.asarray(res.extra["joint"]["covariance"], dtype=float)
    a = c[:2, :2]
    s_row = np.linalg.solve(a, c[:2, 2])  # Σθ Sᵀ = column -> Sᵀ
    return float(s_row @ a @ s_row)


def test_standard_error_coverage_linear_law_with_correlated_theta1():
    """GLS with the θ1 covariance (the per-density θ1 share θ2 and λ: correlated).

    Closed form, so 1000 seeds (binomial sd 0.7 %)."""
    chi = np.array([0.0, 0.25, 0.51, 1.0])
    x = chi * 1e4 * 2e-3 * 450e-6
    tan_true = 0.4081 + 10.2 * x
    th_true = np.degrees(np.arctan(tan_true))
    sd = np.array([0.15, 0.12, 0.10, 0.08])
    corr = 0.6 + 0.4 * np.eye(4)
    cov = corr * np.outer(sd, sd)
    rng = np.random.default_rng(11)
    hits = {"tan_theta1_0": [], "alpha": []}
    vals: dict = {}
    sds: dict = {}
    for _ in range(1000):
        th = rng.multivariate_normal(th_true, cov)
        res = fit_linear_law(chi, th, theta1_cov_deg2=cov, n_boot=0)
        for k, t in (("tan_theta1_0", 0.4081), ("alpha", 10.2)):
            hits[k].append(abs(res.value(k) - t) <= Z95 * res[k].std)
            vals.setdefault(k, []).append(res.value(k))
            sds.setdefault(k, []).append(res[k].std)
    for k, h in hits.items():
        assert BAND[0] <= _rate(h) <= BAND[1], (k, _rate(h))
        _assert_sigma_matches_scatter(vals[k], sds[k], k, tol=0.1)  # 1000 seeds: sd to 2 %


def test_misscaled_weights_keep_coverage():
    """Q_tilde_std 30 times too small but of the right shape (∝ Q̃): the scale test fails,
    the variance test passes, so the weights are kept as relative weights and the
    covariance scaled by the reduced χ² (issue 20; said in a warning). Accepting them as
    stated gave σ 30 times too small."""
    th = np.linspace(25.0, 32.0, 25)
    hd = np.linspace(6.0, 14.0, 25)
    cols = {"chi_per_cm2": np.zeros(25), "theta_deg": th, "h_over_d": hd}
    x = pouliquen_abscissa(FlowData.from_columns({**cols, "Q_tilde": np.ones(25)}))
    hits = []
    for seed in range(N_SEEDS):
        rng = np.random.default_rng(5000 + seed)
        q = 0.14 * x * np.exp(0.04 * rng.standard_normal(25))
        data = FlowData.from_columns({**cols, "Q_tilde": q, "Q_tilde_std": 0.04 / 30 * q})
        res = fit_scaling(data, n_boot=0)
        assert res.weights in ("rescaled", "refused")
        assert any("off in scale" in w or "refused" in w for w in res.warnings)
        hits.append(abs(res.value("b") - 0.14) <= Z95 * res["b"].std)
    assert BAND[0] <= _rate(hits) <= BAND[1], _rate(hits)


def test_flow_sequence_weights_rescaled_on_misscaled_std(flow_data):
    """A table whose Q_tilde_std is far below the scatter but ∝ Q̃ (reduced χ² ≫ 1):
    rescaled with a warning; with log residuals weights ∝ 1/Q̃ do not change the optimum,
    so the estimate is the unweighted one, and σ (classical, scaled) is that of the
    scatter: within a factor 2 of the unweighted fit's HC3 σ (one table; accepted as
    stated, the weights gave σ 10⁴ times smaller)."""
    cols = {"chi_per_cm2": flow_data.chi_per_cm2, "theta_deg": flow_data.theta_deg,
            "h_over_d": flow_data.h_over_d, "Q_tilde": flow_data.Q_tilde}
    tiny = FlowData.from_columns({**cols, "Q_tilde_std": 1e-4 * flow_data.Q_tilde})
    plain = FlowData.from_columns(cols)
    a = fit_flow_sequence(tiny, n_boot=0, params=PAPER)
    b = fit_flow_sequence(plain, n_boot=0, params=PAPER)
    assert a.weights == "rescaled" and b.weights == "none"
    assert a.covariance_method == "rescaled" and b.covariance_method == "hc3"
    assert sum("off in scale" in w for w in a.warnings) == 2
    for k in ("I0", "beta", "cd"):
        assert a.value(k) == pytest.approx(b.value(k), rel=1e-6)
        assert 0.5 <= a[k].std / b[k].std <= 2.0, (k, a[k].std, b[k].std)
    # with its own (correct) std the weights are kept
    ok = fit_flow_sequence(flow_data, n_boot=0)
    assert ok.weights == "used"
    assert not any("inconsistent" in w for w in ok.warnings)
