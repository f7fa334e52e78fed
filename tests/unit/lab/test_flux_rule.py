"""The flux rule: a plateau needs a flux distinguishable from zero at its own noise.

Issue 21: a constant scale record (a dead channel) came out ``steady = True`` with
Q ≈ 2e-18 kg/s on a fresh install: Savitzky–Golay round-off of a constant is ±1e-18 kg/s,
its robust spread was 0, and "Q > 5 × 0" held. Every noise level is now floored at the
round-off resolution of the record, and ⟨Q⟩ must exceed 5 of its standard errors.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from pillarflow.lab import (
    Campaign,
    PlateauOptions,
    ScaleRecord,
    SlopeFit,
    SteadyWindow,
    analyse_run,
    fit_steady_flow_rate,
    mass_resolution_kg,
    require_resolved_flux,
)

T = np.arange(0.0, 30.0, 0.02)
META = {"theta_deg": 25.0, "chi_per_cm2": 0.51, "h_over_d": 10.0, "gate_mm": 5.5}


def _analyse(mass_kg, time_s=T):
    rec = ScaleRecord(time_s=time_s, mass_kg=np.asarray(mass_kg, dtype=float),
                      metadata=dict(META, run_id="r"), source="r", warnings=())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return analyse_run(rec)


@pytest.mark.parametrize("tare_kg", [0.0, 0.35, 1.7, 123.456, -2.5])
def test_a_constant_record_is_never_steady(tare_kg):
    res = _analyse(np.full(T.size, tare_kg))
    assert not res.steady
    assert res.reason.startswith("no flow"), res.reason
    assert not np.isfinite(res.Q_kg_s)  # no flux is reported as a measured zero


def test_round_off_jitter_and_drift_are_not_a_flow():
    # masses that differ from the tare by a few units in the last place only: the
    # arithmetic of a logger, not grains (a drift of 6 ulp over 30 s is 1e-17 kg/s)
    rng = np.random.default_rng(3)
    ulp = np.spacing(0.35)
    for m in (0.35 + ulp * rng.integers(-3, 4, T.size),
              0.35 + 6 * ulp * T / T[-1]):
        res = _analyse(m)
        assert not res.steady and res.reason.startswith("no flow"), res.reason


@pytest.mark.parametrize("noise_kg", [1e-13, 1e-9, 1e-4])
def test_flat_record_with_small_noise_is_no_flow(noise_kg):
    m = 0.35 + noise_kg * np.random.default_rng(1).standard_normal(T.size)
    res = _analyse(m)
    assert not res.steady and res.reason.startswith("no flow"), res.reason


def test_a_tiny_real_flux_well_above_its_noise_is_steady():
    # 1 mg/s with 1 ug of scale noise: tiny in absolute terms, 1e5 noise levels of the
    # slope and 6 orders of magnitude above the round-off resolution
    rng = np.random.default_rng(2)
    q = 1e-6
    m = 0.35 + q * T + 1e-9 * rng.standard_normal(T.size)
    res = _analyse(m)
    assert res.steady, res.reason
    assert res.Q_kg_s == pytest.approx(q, rel=1e-3)
    assert 0 < res.Q_std_kg_s < q / 1e3
    # the expected white-noise slope error sigma sqrt(12 / (N T^2)) within a factor 2
    se = 1e-9 * np.sqrt(12 / (T.size * (T[-1] - T[0]) ** 2))
    assert 0.5 * se < res.Q_std_kg_s < 2 * se


def test_the_same_flux_buried_in_noise_is_not_steady():
    # 1 mg/s under 1 g of scale noise: 30 mg moved against 1 g of noise
    rng = np.random.default_rng(2)
    m = 0.35 + 1e-6 * T + 1e-3 * rng.standard_normal(T.size)
    assert not _analyse(m).steady


def test_exact_line_has_a_positive_finite_error():
    t = np.linspace(0, 10, 500)
    fit = fit_steady_flow_rate(t, 2.0 + 0.25 * t, 1.0, 9.0)
    assert fit.q_kg_s == pytest.approx(0.25, rel=1e-12)
    # the round-off floor: delta M sum|x| / sum x^2, delta M = 1e-12 * max(|M|, 1 kg)
    x = t[(t >= 1.0) & (t <= 9.0)]
    x = x - x.mean()
    floor = 1e-12 * (2.0 + 0.25 * 9.0) * np.sum(np.abs(x)) / np.sum(x * x)
    assert fit.q_std_kg_s == pytest.approx(floor, rel=0.05)


def test_mass_resolution():
    assert mass_resolution_kg(np.array([0.35, 0.2])) == pytest.approx(1e-12)
    assert mass_resolution_kg(np.array([-40.0, 3.0])) == pytest.approx(4e-11)


def test_second_half_of_the_rule_on_the_fit():
    window = SteadyWindow(1.0, 20.0, 0.1, 0.01, 0.0, True)
    opt = PlateauOptions()

    def fit(q, s):
        return SlopeFit(q, s, s, q, 0.0, 10.0, 1000, 1e-3)

    assert require_resolved_flux(window, fit(1e-3, 1e-4), opt).steady  # 10 standard errors
    out = require_resolved_flux(window, fit(1e-3, 3e-4), opt)           # 3.3 standard errors
    assert not out.steady and "not distinguishable from zero" in out.reason
    assert not require_resolved_flux(window, fit(-1e-3, 1e-5), opt).steady  # mass falling
    assert not require_resolved_flux(window, fit(1e-3, np.inf), opt).steady
    assert require_resolved_flux(window, fit(1e-3, 3e-4),
                                 PlateauOptions(flux_sigma=3.0)).steady


def test_flat_condition_leaves_the_tidy_table(tmp_path):
    rng = np.random.default_rng(5)
    good = _analyse(0.35 + 0.2 * np.clip(T - 3.0, 0.0, 24.0) + 5e-4 * rng.standard_normal(T.size))
    assert good.steady
    flat = ScaleRecord(time_s=T, mass_kg=np.full(T.size, 0.35),
                       metadata=dict(META, theta_deg=27.0, run_id="flat"), source="flat",
                       warnings=())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table = Campaign([good, analyse_run(flat)]).table()
    assert len(table) == 1 and list(table["theta_deg"]) == [25.0]
