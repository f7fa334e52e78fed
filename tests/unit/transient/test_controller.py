"""The run controller: its compiled loop against a plain Python driver, stopping rules,
outputs, the NumPy backend, the scenario protocol."""

import math

import numpy as np
import pytest

from pillarflow import PAPER, solve_steady
from pillarflow.transient import (
    BC,
    Boundaries,
    CoulombFriction,
    Grid,
    SchemeOptions,
    Solver,
    make_friction,
)
from pillarflow.transient.controller import Controller, OutputPlan, StopRules
from pillarflow.transient.scenario import Scenario
from pillarflow.transient.scenarios.lab import LabConfig, LabScenario
from pillarflow.transient.scenarios.release import ReleaseScenario


def _python_driver(cfg, t_end, dt_sample):
    """The lab run written out by hand with Solver.step (the driver before the controller):
    CFL steps to each sample time, the reservoir's flux cut to what is left."""
    sc = LabScenario(cfg)
    solver = sc.solver
    sup = sc.supply()
    state = sc.initial_state()
    rho, width = sup.rho_kg_m3, sup.width_m
    reservoir, scale = sup.mass_kg, 0.0
    empty = 1e-12 * sup.mass_kg
    out = [scale]
    k = 1
    while state.time_s < t_end * (1 - 1e-14):
        t_next = min(k * dt_sample, t_end)
        while state.time_s < t_next * (1 - 1e-14):
            full = reservoir > empty
            dt = solver.stable_dt(state, inflow_h_m=sup.h_m,
                                  inflow_q_m2_s=sup.q_m2_s if full else 0.0)
            dt = min(dt, t_next - state.time_s)
            q_now = min(sup.q_m2_s, reservoir / (rho * width * dt)) if full else 0.0
            v_in, v_out = solver.step(state, dt, inflow_q_m2_s=q_now, inflow_h_m=sup.h_m)
            reservoir -= rho * v_in
            scale += rho * v_out
        out.append(scale)
        k += 1
    return np.array(out), state


def test_compiled_loop_equals_a_python_driver_bitwise():
    cfg = LabConfig(theta_deg=29.5, chi_per_cm2=0.25, reservoir_kg=0.3, nx=30)
    t_end = 3.0
    ref, ref_state = _python_driver(cfg, t_end, 1.0 / cfg.sample_hz)
    rec = Controller(LabScenario(cfg), StopRules(t_end_s=t_end),
                     OutputPlan(sample_every_s=1.0 / cfg.sample_hz), progress=None).run()
    assert np.array_equal(rec.series["outflow_kg"], ref)
    assert np.array_equal(rec.state.q, ref_state.q)
    # the same loop run as Python gives the same bits
    Controller.COMPILED = False
    try:
        rec_py = Controller(LabScenario(cfg), StopRules(t_end_s=t_end),
                            OutputPlan(sample_every_s=1.0 / cfg.sample_hz), progress=None).run()
    finally:
        Controller.COMPILED = True
    assert np.array_equal(rec_py.series["outflow_kg"], ref)


def _pf_solver(nx=40, theta_deg=29.5, boundaries=None):
    grid = Grid(nx=nx, length_m=0.5, width_m=0.37)
    return Solver(grid, theta_rad=math.radians(theta_deg),
                  friction=make_friction("pouliquen_forterre", PAPER),
                  boundaries=boundaries or Boundaries(x_lo=BC.WALL, x_hi=BC.OUTFLOW),
                  scheme=SchemeOptions(order=1))


def test_arrest_rule_stops_a_draining_layer_at_rest():
    rec = Controller(ReleaseScenario(_pf_solver(), 4e-3), StopRules(t_end_s=60.0, arrest=True),
                     OutputPlan(sample_every_s=0.1, snapshot_every_s=None),
                     progress=None).run()
    assert rec.stop_reason == "arrest"
    assert rec.stop_time_s < 60.0
    assert np.all(rec.state.hu_m2_s == 0.0)  # every momentum exactly zero
    assert rec.series["kinetic_energy_J"][-1] == 0.0
    # the mass that left plus the deposit is the released mass (independent sum)
    released = 4e-3 * 0.5 * 0.37 * PAPER.grains.rho_bulk_kg_m3
    assert rec.outflow_kg + rec.series["plane_kg"][-1] == pytest.approx(released, rel=1e-12)


def test_ke_fraction_rule_and_the_recorded_energy():
    # a heap on a slope gentler than the Coulomb angle spreads and stops
    grid = Grid(nx=80, length_m=1.0, width_m=1.0)
    solver = Solver(grid, theta_rad=math.radians(10.0),
                    friction=CoulombFriction.from_degrees(20.0),
                    boundaries=Boundaries(x_lo=BC.WALL, x_hi=BC.WALL),
                    scheme=SchemeOptions(order=1))
    h0 = np.where(np.abs(grid.x_m - 0.5) < 0.1, 0.05, 0.0)
    rec = Controller(ReleaseScenario(solver, h0), StopRules(t_end_s=10.0, ke_fraction=0.05),
                     OutputPlan(sample_every_s=0.01), progress=None).run()
    ke = rec.series["kinetic_energy_J"]
    assert rec.stop_reason == "ke_fraction"
    assert ke[-1] <= 0.05 * ke.max()
    assert np.all(ke[ke.argmax():-1] > 0.05 * ke.max())  # the first sample below stops it
    assert rec.stop_time_s < 10.0
    # the energy recorded at the stop is ½ρ Σ (hu)²/h dx dy of the final state (NumPy)
    h, hu = rec.state.h_m, rec.state.hu_m2_s
    wet = h > solver.scheme.h_dry_m
    ke_np = 0.5 * PAPER.grains.rho_bulk_kg_m3 * np.sum(
        np.where(wet, hu**2 / np.where(wet, h, 1.0), 0.0)) * grid.cell_area_m2
    assert ke[-1] == pytest.approx(ke_np, rel=1e-12)


def test_steady_rule_on_a_periodic_uniform_flow():
    solver = Solver(Grid(nx=8, length_m=0.5, width_m=0.37), theta_rad=math.radians(25.0),
                    friction=make_friction("mu_i", PAPER), boundaries=Boundaries.periodic(),
                    scheme=SchemeOptions(order=1))
    h = 10 * PAPER.grains.diameter_m
    rec = Controller(ReleaseScenario(solver, h),
                     StopRules(t_end_s=200.0, steady_rel_change_per_s=1e-6, steady_for_s=1.0),
                     OutputPlan(sample_every_s=0.1, snapshot_every_s=None),
                     progress=None).run()
    assert rec.stop_reason == "steady"
    u = rec.state.hu_m2_s[0, 0] / rec.state.h_m[0, 0]
    assert u == pytest.approx(float(solve_steady(math.radians(25.0), h).U_m_s), rel=1e-4)


def test_peak_fields_and_snapshots():
    solver = _pf_solver(nx=40)
    hook_calls = []

    def hook(state):
        hook_calls.append(state.time_s)
        return {"twice_h_m": 2.0 * state.h_m}

    rec = Controller(ReleaseScenario(solver, 4e-3), StopRules(t_end_s=2.0),
                     OutputPlan(sample_every_s=0.05, snapshot_every_s=0.5, peak_fields=True,
                                snapshot_hook=hook), progress=None).run()
    np.testing.assert_allclose(rec.snapshot_time_s, [0.0, 0.5, 1.0, 1.5, 2.0], atol=1e-12)
    assert np.array_equal(rec.snapshots["twice_h_m"], 2.0 * rec.snapshots["h_m"])
    assert len(hook_calls) == 5
    # the peaks bound every snapshot, and the release thickness is the peak where nothing
    # thickened it
    assert np.all(rec.peaks["h_max_m"] >= rec.snapshots["h_m"].max(axis=0))
    assert np.all(rec.peaks["speed_max_m_s"] >= np.abs(rec.snapshots["u_m_s"]).max(axis=0))
    assert rec.peaks["h_max_m"].min() >= 4e-3


def test_numpy_backend_runs_the_same_loop_in_python():
    cfg = dict(nx=16, theta_deg=31.0)
    runs = []
    for backend in ("numba", "numpy"):
        grid = Grid(nx=cfg["nx"], length_m=0.5, width_m=0.37)
        solver = Solver(grid, theta_rad=math.radians(cfg["theta_deg"]),
                        friction=make_friction("mu_i", PAPER),
                        boundaries=Boundaries(x_lo=BC.WALL, x_hi=BC.OUTFLOW),
                        scheme=SchemeOptions(order=2, backend=backend))
        runs.append(Controller(ReleaseScenario(solver, 3e-3), StopRules(t_end_s=0.05),
                               OutputPlan(sample_every_s=0.01), progress=None).run())
    a, b = runs
    assert a.n_steps == b.n_steps
    np.testing.assert_allclose(a.state.q, b.state.q, rtol=0, atol=1e-12)


def test_scenarios_follow_the_protocol():
    assert isinstance(LabScenario(LabConfig(theta_deg=29.5, nx=10)), Scenario)
    assert isinstance(ReleaseScenario(_pf_solver(nx=8), 1e-3), Scenario)


def test_bad_rules_are_refused():
    from pillarflow import ParameterError

    with pytest.raises(ParameterError, match="ke_fraction"):
        StopRules(t_end_s=1.0, ke_fraction=2.0)
    with pytest.raises(ParameterError, match="t_end_s"):
        StopRules(t_end_s=-1.0)
    with pytest.raises(ParameterError, match="sample_every_s"):
        OutputPlan(sample_every_s=0.0)
