"""Q(t), steady window and <Q> on synthetic records of known truth."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pillarflow.lab import (
    NoPlateauWarning,
    ScaleRecord,
    analyse_run,
    fit_steady_flow_rate,
    flow_rate,
    long_run_variance,
    synthetic_record,
)
from pillarflow.lab.plateau import _random_walk_slope_variance


def _run(**kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec, truth = synthetic_record(**kw)
        return analyse_run(rec), truth


REALISTIC = [
    dict(q_kg_s=0.05, rate_hz=20, plateau_s=10),
    dict(q_kg_s=0.05, rate_hz=50, plateau_s=40, ramp_s=3.0),
    dict(q_kg_s=0.2, rate_hz=50, plateau_s=25, n_spikes=10, jitter=0.4),
    dict(q_kg_s=0.5, rate_hz=20, plateau_s=15, empty_tau_s=0.5, tare_kg=1.2),
    dict(q_kg_s=0.3, rate_hz=50, plateau_s=20, ar_noise_kg=1e-3, ar_tau_s=0.3),
    dict(q_kg_s=0.2, rate_hz=50, plateau_s=25, flux_fluct=0.01),
]


@pytest.mark.parametrize("kw", REALISTIC)
def test_recovers_q_and_window(kw):
    # truth: the generator's plateau value and the ends of its plateau
    for seed in range(5):
        res, truth = _run(seed=seed, **kw)
        assert res.steady
        assert res.Q_kg_s == pytest.approx(truth.q_kg_s, rel=5e-3)
        assert abs(res.t_start_s - truth.t_start_s) < 1.0
        assert abs(res.t_end_s - truth.t_end_s) < 1.0
        assert abs(res.tare_kg - truth.tare_kg) < 5e-3


@pytest.mark.parametrize(("kw", "n"), [
    (dict(q_kg_s=0.1, rate_hz=50, plateau_s=20), 200),
    (dict(q_kg_s=0.05, rate_hz=20, plateau_s=15, jitter=0.3, n_spikes=5), 100),
    (dict(q_kg_s=0.3, rate_hz=50, plateau_s=20, ar_noise_kg=1e-3, ar_tau_s=0.5), 100),
    (dict(q_kg_s=0.2, rate_hz=50, plateau_s=25, flux_fluct=0.02), 100),
])
def test_uncertainty_calibrated_over_seeds(kw, n):
    z = []
    for seed in range(n):
        res, truth = _run(seed=1000 + seed, **kw)
        z.append((res.Q_kg_s - truth.q_kg_s) / res.Q_std_kg_s)
    z = np.array(z)
    assert 0.7 <= z.std() <= 1.4
    assert abs(z.mean()) < 4 / np.sqrt(n) + 0.3


def test_long_run_variance_ar1_matches_analytic():
    # AR(1): sum of autocovariances = s^2 (1 + rho) / (1 - rho) (independent closed form)
    rng = np.random.default_rng(5)
    rho, n = 0.8, 200_000
    from scipy.signal import lfilter

    x = lfilter([1.0], [1.0, -rho], rng.standard_normal(n))
    s2 = 1 / (1 - rho**2)
    assert long_run_variance(x) == pytest.approx(s2 * (1 + rho) / (1 - rho), rel=0.05)
    assert long_run_variance(rng.standard_normal(n)) == pytest.approx(1.0, rel=0.02)


def test_random_walk_slope_variance_matches_continuum():
    # OLS slope of Brownian motion of intensity s2 over T: Var = 6 s2 / (5 T)
    t = np.linspace(0, 20, 4001)
    x = t - t.mean()
    var = _random_walk_slope_variance(t, x / np.sum(x * x), 1.0)
    assert var == pytest.approx(6 / (5 * 20), rel=1e-3)


def test_savgol_derivative_of_quadratic_is_exact():
    t = np.sort(np.random.default_rng(0).uniform(0, 10, 2000))
    m = 0.3 * t**2 + 0.1 * t
    series = flow_rate(t, m, smooth_s=0.5)
    inner = slice(20, -20)
    # resampling is linear interpolation: error ~ curvature * dt^2
    np.testing.assert_allclose(series.q_kg_s[inner], 0.6 * series.time_s[inner] + 0.1,
                               atol=2e-3)


def test_fit_on_exact_line():
    t = np.linspace(0, 10, 500)
    fit = fit_steady_flow_rate(t, 2.0 + 0.25 * t, 1.0, 9.0)
    assert fit.q_kg_s == pytest.approx(0.25, rel=1e-12)


@pytest.mark.parametrize("kw", [
    dict(plateau_s=1.0, ramp_s=1.0, tail_s=8.0),          # too short a plateau
    dict(q_kg_s=1e-6, noise_kg=1e-3),                     # no flow
])
def test_no_plateau_flagged(kw):
    rec, _ = synthetic_record(seed=0, **kw)
    with pytest.warns(NoPlateauWarning):
        res = analyse_run(rec)
    assert not res.steady and res.reason


def test_accelerating_flow_has_no_plateau():
    t = np.arange(0, 30, 0.02)
    m = 0.5 * 0.02 * t**2 + 1e-4 * np.random.default_rng(1).standard_normal(t.size)
    with pytest.warns(NoPlateauWarning):
        res = analyse_run(ScaleRecord(t, m))
    assert not res.steady


@settings(max_examples=25, deadline=None)
@given(tare=st.floats(-5, 5), shift=st.floats(-1e3, 1e3), seed=st.integers(0, 10**6))
def test_property_tare_and_time_shift_invariance(tare, shift, seed):
    rec, truth = synthetic_record(seed=seed, plateau_s=15, tail_s=5)
    base = analyse_run(rec)
    moved = analyse_run(ScaleRecord(rec.time_s + shift, rec.mass_kg + tare))
    assert moved.steady == base.steady
    # a clock offset may move a window edge by one sample: far less than the error bar
    assert moved.Q_kg_s == pytest.approx(base.Q_kg_s, abs=0.1 * base.Q_std_kg_s)
    assert moved.t_start_s - shift == pytest.approx(base.t_start_s, abs=0.05)
    assert moved.t_end_s - shift == pytest.approx(base.t_end_s, abs=0.05)


@settings(max_examples=25, deadline=None)
@given(q=st.floats(0.01, 2.0), duration=st.floats(8, 60), rate=st.sampled_from([20, 50, 100]),
       m0=st.floats(0, 3))
def test_property_linear_record_window_covers_it(q, duration, rate, m0):
    t = np.arange(0, duration, 1 / rate)
    res = analyse_run(ScaleRecord(t, m0 + q * t))
    assert res.steady
    assert res.t_start_s == pytest.approx(t[0]) and res.t_end_s == pytest.approx(t[-1])
    assert res.Q_kg_s == pytest.approx(q, rel=1e-9)
