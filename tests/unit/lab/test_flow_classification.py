"""A run that moves grains is never called 'no flow'; a run that moves none is."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from pillarflow.lab import analyse_run
from pillarflow.lab.plateau import q_noise_sigma


def _record(tmp_path, q_of_t, *, seed=0, noise_kg=5e-4, duration_s=47.0):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 0.02)
    q = q_of_t(t)
    m = np.concatenate(([0.0], np.cumsum(0.5 * (q[1:] + q[:-1]) * np.diff(t))))
    m = m + rng.normal(0.0, noise_kg, t.size)
    path = tmp_path / "run.csv"
    lines = ["# theta_deg = 28.0", "# chi_per_cm2 = 0.51", "# gate_mm = 5.5", "time_s,mass_kg"]
    lines += [f"{a:.4f},{b:.7f}" for a, b in zip(t, m, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path, float(m[-1] - m[0])


def _hump(t):
    # the shape of the virtual 28° gate run at chi = 0.51 (a deposit builds): a rise to
    # 0.108 kg/s, then a slow linear fall to zero; no plateau anywhere
    up = np.clip((t - 8.0) / 6.0, 0.0, 1.0) * 0.108
    down = np.clip((39.0 - t) / 25.0, 0.0, 1.0)
    return np.where(t < 14.0, up, 0.108 * down)


def test_a_flow_without_plateau_is_not_called_no_flow(tmp_path):
    path, moved = _record(tmp_path, _hump)
    assert moved > 1.5  # kg: this run clearly moved grains
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = analyse_run(path)
    assert not res.steady
    assert res.reason.startswith("no plateau"), res.reason
    assert "no flow" not in res.reason
    assert "kg moved" in res.reason


def test_a_record_of_noise_alone_is_no_flow(tmp_path):
    path, _ = _record(tmp_path, lambda t: np.zeros_like(t))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = analyse_run(path)
    assert not res.steady and res.reason.startswith("no flow"), res.reason


def test_steady_flow_still_steady(tmp_path):
    path, _ = _record(tmp_path, lambda t: np.where((t > 5) & (t < 40), 0.2, 0.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = analyse_run(path)
    assert res.steady and res.Q_kg_s == pytest.approx(0.2, rel=2e-3)


def test_q_noise_sigma_blind_to_a_linear_trend():
    rng = np.random.default_rng(3)
    noise = rng.normal(0.0, 0.01, 5000)
    ramp = np.linspace(0.0, 10.0, 5000)  # 1000 σ of trend across the series
    # independent samples: second differences at lag L have variance 6 σ²
    assert q_noise_sigma(noise + ramp, 50) == pytest.approx(0.01, rel=0.05)
    assert q_noise_sigma(noise, 50) == pytest.approx(0.01, rel=0.05)


def test_h_over_d_and_h_mm_together_are_an_error(tmp_path):
    from pillarflow.errors import ParameterError

    path, _ = _record(tmp_path, lambda t: np.where((t > 5) & (t < 40), 0.2, 0.0))
    with pytest.raises(ParameterError, match="h_over_d.*h_mm"):
        analyse_run(path, h_mm=4.0, h_over_d=9.0)


def test_a_short_pulse_that_moved_grains_is_not_no_flow(tmp_path):
    # 1.5 s of flow in a 47 s record: the 95th percentile of Q is ~0, the mass moved is not
    path, moved = _record(tmp_path, lambda t: np.where((t > 10) & (t < 11.5), 0.2, 0.0))
    assert moved > 0.25
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = analyse_run(path)
    assert not res.steady and not res.reason.startswith("no flow"), res.reason
