"""Fits recover the parameters used to draw synthetic data, within ~3 stated σ (one seed;
the coverage over many seeds is in test_coverage.py).

The data come from the physics functions (h_stop via tan_theta_stop; Q̃ via solve_steady)
with the PAPER parameters and realistic noise: 0.7 d on h_stop, 4 % on Q̃.
"""

import math

import numpy as np
import pytest

from pillarflow import PAPER, predict
from pillarflow.fitting import (
    fit_flow,
    fit_flow_sequence,
    fit_hstop,
    fit_scaling,
    synthetic_flow,
)
from pillarflow.fitting.results import theta1_name

TRUE_THETA1 = {c: math.degrees(math.atan(math.tan(math.radians(22.2)) + 10.2 * c * 1e4 * 9e-7))
               for c in (0.0, 0.25, 0.51, 1.0)}


def _within(est, truth, k=3.0):
    assert np.isfinite(est.std) and est.std > 0
    assert abs(est.value - truth) <= k * est.std, (est.name, est.value, truth, est.std)


def test_hstop_recovery(stopping_data):
    res = fit_hstop(stopping_data, n_boot=100, seed=1)
    per = res.per_density
    _within(per["theta2_deg"], 36.6)
    _within(per["lambda"], 1.55)
    for c, t in TRUE_THETA1.items():
        _within(per[theta1_name(c)], t)
        lo, hi = per[theta1_name(c)].ci95
        assert lo < per.value(theta1_name(c)) < hi
    _within(res.linear_law["alpha"], 10.2)
    _within(res.linear_law["tan_theta1_0"], math.tan(math.radians(22.2)))
    g = res.global_alpha
    for name, truth in (("theta1_0_deg", 22.2), ("alpha", 10.2), ("theta2_deg", 36.6),
                        ("lambda", 1.55)):
        _within(g[name], truth)
    assert 0.5 < per.redchi2 < 1.6  # weighted by the true σ
    assert res.params.stopping.alpha == pytest.approx(res.linear_law.value("alpha"))


def test_flow_sequence_recovery(flow_data):
    res = fit_flow_sequence(flow_data, n_boot=0)
    for name, truth in (("I0", 0.35), ("beta", 1.5), ("cd", 3.0)):
        _within(res[name], truth)
    assert 0.6 < res.redchi2 < 1.5
    assert -1 <= res.extra["corr_beta_cd"] <= 1
    # the fitted params feed predict and reproduce the data within the noise
    p = predict(flow_data.theta_deg, flow_data.h_over_d, flow_data.chi_per_cm2,
                params=res.params)
    assert np.sqrt(np.mean(np.log(p.Q_tilde / flow_data.Q_tilde) ** 2)) < 0.06


def test_noninertial_fit_on_noninertial_data():
    truth = PAPER.replace(cd=0.0, beta=1.2)
    data = synthetic_flow(truth, seed=5, theta_scan_deg=tuple(np.arange(26.5, 32.1, 0.5)))
    res = fit_flow_sequence(data, inertial=False, params=truth.replace(i0=0.5), n_boot=0)
    _within(res["beta"], 1.2)
    _within(res["I0"], 0.35)
    assert res["cd"].free is False and res.value("cd") == 0.0


def test_free_theta_and_absolute_residuals(flow_data):
    chi0 = np.flatnonzero(flow_data.chi_per_cm2 == 0)
    res = fit_flow(flow_data, free=("theta1_deg", "i0"), params=PAPER.replace(cd=0),
                   residuals="absolute", n_boot=0, rows=chi0)
    _within(res["theta1_deg"], 22.2, k=3.5)
    _within(res["I0"], 0.35, k=3.5)


def test_scaling_slope_recovered():
    # data drawn from Pouliquen's law itself: Q̃ = b X with 4 % noise
    from pillarflow.fitting import FlowData, pouliquen_abscissa
    rng = np.random.default_rng(0)
    th = np.linspace(25, 32, 30)
    hd = np.linspace(6, 14, 30)
    base = FlowData.from_columns({"chi_per_cm2": np.zeros(30), "theta_deg": th,
                                  "h_over_d": hd, "Q_tilde": np.ones(30)})
    x = pouliquen_abscissa(base)
    q = 0.14 * x * np.exp(0.04 * rng.standard_normal(30))
    data = FlowData.from_columns({"chi_per_cm2": np.zeros(30), "theta_deg": th,
                                  "h_over_d": hd, "Q_tilde": q})
    res = fit_scaling(data, n_boot=500)
    _within(res["b"], 0.14)
    # independent route: geometric mean of Q̃/X
    assert res.value("b") == pytest.approx(np.exp(np.mean(np.log(q / x))), rel=1e-12)
