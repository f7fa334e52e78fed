"""The virtual lab says when there is no steady state (issue 11).

Independent routes: the gate flux comes from the discharge law (not the solver); the
largest steady flux is checked against a dense grid search of the steady model (another
algorithm than the bounded minimisation of the code) and against the dynamics (past the
deposit the layer runs at that maximum flux); the reservoir's emptying time is M0 / q_gate.
"""

import json
import math

import numpy as np
import pytest

from pillarflow import solve_steady
from pillarflow.cli import main
from pillarflow.transient.scenarios.lab import LabConfig, max_steady_flux, run_lab

D = 450e-6  # grain diameter of the paper's lab [m]


@pytest.fixture(scope="module")
def default_run():
    # the CLI defaults: 29.5 deg, chi = 0.51 cm^-2, gate 5.5 mm, the default reservoir
    return run_lab(LabConfig(theta_deg=29.5, chi_per_cm2=0.51, gate_mm=5.5), progress=None)


def test_defaults_give_a_true_plateau_before_the_reservoir_empties(default_run):
    s = default_run.summary
    ds = default_run.dataset
    q_gate = ds.attrs["gate_flux_kg_s"]
    t_empty = default_run.config.reservoir_kg / q_gate
    assert s["steady"] is True and s["not_steady_reason"] is None
    assert s["Q_plateau_kg_s"] == pytest.approx(q_gate, rel=0.005)
    # the window ends before the reservoir empties and lasts
    assert s["plateau_end_s"] <= t_empty + 1e-9
    assert s["plateau_end_s"] - s["plateau_start_s"] > 20.0
    # the foot flux is steady over the window: the scale's rate in each quarter of it is
    # the gate flux within 0.5 %
    t = ds["time_s"].values
    m = ds["mass_kg"].values
    edges = np.linspace(s["plateau_start_s"], s["plateau_end_s"], 5)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        sel = (t >= a) & (t <= b)
        assert np.polyfit(t[sel], m[sel], 1)[0] == pytest.approx(q_gate, rel=0.005)


def test_flux_and_thickness_averaged_over_the_same_window(default_run):
    s = default_run.summary
    ds = default_run.dataset
    t = ds["time_s"].values
    sel = (t >= s["plateau_start_s"]) & (t <= s["plateau_end_s"])
    assert s["h_center_m"] == pytest.approx(float(np.mean(ds["h_center_m"].values[sel])),
                                            rel=1e-12)
    # and the pair (h, Q) lies on the steady model's curve
    steady = solve_steady(math.radians(29.5), s["h_center_m"], 0.51e4)
    assert s["Q_plateau_kg_s"] == pytest.approx(float(steady.Q_kg_s), rel=0.002)


def test_max_steady_flux_is_the_maximum_of_the_steady_curve():
    theta, chi = math.radians(30.5), 1.0e4
    lim = max_steady_flux(theta, chi)
    h = np.linspace(0.5, 30.0, 6000) * D  # dense grid search of Q(h)
    q = np.asarray(solve_steady(theta, h, chi).Q_kg_s, dtype=float)
    q = np.where(np.isfinite(q), q, 0.0)
    assert lim.Q_kg_s == pytest.approx(q.max(), rel=1e-6)
    assert lim.h_over_d == pytest.approx(h[np.argmax(q)] / D, abs=0.01)
    assert lim.Q_kg_s >= q.max() * (1 - 1e-12)
    # no maximum without drag (the flux grows with h)
    assert max_steady_flux(theta, 0.0) is None


def test_gate_above_the_forest_capacity_is_not_steady_and_runs_at_the_maximum():
    cfg = LabConfig(theta_deg=30.5, chi_per_cm2=1.0, gate_mm=6.0, nx=50, t_end_s=20.0)
    run = run_lab(cfg, progress=None)
    s = run.summary
    assert s["steady"] is False
    assert s["gate_exceeds_max_steady_flux"] is True
    assert "exceeds the largest steady flux" in s["not_steady_reason"]
    assert math.isnan(s["Q_tilde"]) and math.isnan(s["h_center_over_d"])
    lim = max_steady_flux(cfg.theta_rad, 1.0e4)
    assert s["max_steady_Q_tilde"] == pytest.approx(lim.Q_tilde, rel=1e-12)
    assert s["max_steady_h_over_d"] == pytest.approx(lim.h_over_d, rel=1e-12)
    assert s["gate_flux_kg_s"] > lim.Q_kg_s
    # a deposit builds, and past it the layer leaves the plane at the largest steady flux
    ds = run.dataset
    t, m = ds["time_s"].values, ds["mass_kg"].values
    sel = t > t[-1] - 5.0
    assert np.polyfit(t[sel], m[sel], 1)[0] == pytest.approx(lim.Q_kg_s, rel=0.01)
    assert ds["plane_kg"].values[-1] > 1.0


def test_cli_json_says_steady_false_with_the_maximum(capsys):
    args = ["simulate", "lab", "--theta-deg", "30.5", "--chi-per-cm2", "1", "--gate-mm", "6",
            "--dims", "1", "--nx", "40", "--t-end-s", "10", "--json"]
    assert main(args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["steady"] is False
    assert doc["Q_tilde"] is None and doc["h_center_over_d"] is None
    # the maximum of the steady curve by a dense grid search (the old "plateau",
    # Q~ = 4.47, was the flux of the layer past the deposit: this maximum)
    h = np.linspace(0.5, 30.0, 6000) * D
    q = np.asarray(solve_steady(math.radians(30.5), h, 1.0e4).Q_tilde, dtype=float)
    q = np.where(np.isfinite(q), q, 0.0)
    assert doc["max_steady_Q_tilde"] == pytest.approx(q.max(), rel=1e-6)
    assert doc["max_steady_h_over_d"] == pytest.approx(h[np.argmax(q)] / D, abs=0.01)
    assert isinstance(doc["not_steady_reason"], str)


def test_too_small_reservoir_is_not_steady():
    # 2 kg empty the reservoir (at ~10 s) before the slow forest flow has settled
    run = run_lab(LabConfig(theta_deg=29.5, chi_per_cm2=0.51, reservoir_kg=2.0, nx=50),
                  progress=None)
    assert run.summary["steady"] is False
    assert run.summary["not_steady_reason"]
