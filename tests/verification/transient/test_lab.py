"""The virtual lab: plateau against the steady model, budget closure, Fig. 3a shapes."""

import math

import numpy as np
import pytest

from pillarflow import solve_steady
from pillarflow.transient.scenarios.lab import LabConfig, PrescribedInflow, run_lab

M0 = 15.0  # outlasts the start-up at chi = 0.51 (8 kg emptied ~9 s after it settled)


@pytest.fixture(scope="module", params=[0.0, 0.51])
def lab_run(request):
    cfg = LabConfig(theta_deg=29.5, chi_per_cm2=request.param, gate_mm=5.5,
                    reservoir_kg=M0, nx=100, tail_s=15.0)
    return run_lab(cfg, progress=None)


def test_plateau_matches_steady_model_at_measured_thickness(lab_run):
    s = lab_run.summary
    cfg = lab_run.config
    steady = solve_steady(cfg.theta_rad, s["h_center_m"], cfg.chi_per_cm2 * 1e4)
    assert s["Q_plateau_kg_s"] == pytest.approx(float(steady.Q_kg_s), rel=0.02)


def test_budget_closes(lab_run):
    ds = lab_run.dataset
    assert lab_run.summary["mass_balance_rel_error"] < 1e-10
    total = ds["reservoir_kg"] + ds["plane_kg"] + ds["mass_kg"]
    assert np.abs(total.values - M0).max() < 1e-10 * M0
    assert ds["h_m"].values.min() >= 0.0


def test_fig3a_shapes_startup_plateau_end(lab_run):
    ds = lab_run.dataset
    t = ds["time_s"].values
    m = ds["mass_kg"].values
    s = lab_run.summary
    q_gate = ds.attrs["gate_flux_kg_s"]  # the discharge law, independent of the solver
    t_empty = M0 / q_gate
    # start-up: nothing reaches the scale before the front has crossed the plane
    assert m[t < 0.5].max() == 0.0
    # plateau: the scale rate equals the gate discharge (mass conservation), long-lived
    assert s["Q_plateau_kg_s"] == pytest.approx(q_gate, rel=0.01)
    assert s["plateau_end_s"] - s["plateau_start_s"] > 0.3 * t_empty
    # end: once the reservoir is empty the flux at the foot falls (after the transit of
    # the signal down the plane) and keeps falling (mu(I) has no h_stop: the plane drains
    # slowly; see the Pouliquen-Forterre test for a flow that stops)
    q = np.gradient(m, t)
    drop = np.flatnonzero((t > s["plateau_start_s"]) & (q < 0.9 * q_gate))
    t_drop = t[drop[0]]
    assert t_empty < t_drop < t_empty + 10.0
    # the detected window (the lab pipeline's detector) ends before the flux falls
    assert s["plateau_end_s"] <= t_drop + 0.5
    assert np.all(np.diff(q[drop[0]:]) <= 1e-6)
    assert q[-2] < 0.5 * q_gate
    assert np.all(np.diff(m) >= -1e-15)  # the scale never loses mass


def test_prescribed_inflow_thickness_sets_the_layer():
    # the inflow carries the steady flux at h = 10 d; the plateau layer is then 10 d
    d = 450e-6
    cfg = LabConfig(theta_deg=29.5, chi_per_cm2=0.25, reservoir_kg=4.0, nx=80,
                    inflow=PrescribedInflow(thickness_m=10 * d))
    run = run_lab(cfg, progress=None)
    assert run.summary["h_center_over_d"] == pytest.approx(10.0, rel=0.01)
    q = float(solve_steady(math.radians(29.5), 10 * d, 2500.0).Q_kg_s)
    assert run.summary["Q_plateau_kg_s"] == pytest.approx(q, rel=0.01)


def test_pouliquen_forterre_run_stops_and_leaves_a_deposit_of_hstop():
    # the virtual h_stop measurement: after the supply stops, the layer left on the plane
    # is at rest with the thickness of the paper's stopping law (Eq. 1, independent route)
    from pillarflow import PAPER
    from pillarflow.physics import hstop

    p = PAPER
    cfg = LabConfig(theta_deg=29.5, reservoir_kg=3.0, nx=100, friction="pouliquen_forterre",
                    tail_s=10.0)
    run = run_lab(cfg, progress=None)
    hs = float(hstop(cfg.theta_rad, tan_theta1=p.friction.mu1, tan_theta2=p.friction.mu2,
                     lambda_=p.stopping.lambda_, grain_diameter_m=p.grains.diameter_m))
    h_final = run.dataset["h_m"].values[-1, 0]
    u_final = run.dataset["u_m_s"].values[-1, 0]
    assert np.all(u_final == 0.0)
    assert np.median(h_final) == pytest.approx(hs, rel=0.01)
    assert run.summary["mass_balance_rel_error"] < 1e-10
