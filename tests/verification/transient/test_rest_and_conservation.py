"""Well-balancing at rest (exact), mass conservation to round-off, positivity."""

import math

import numpy as np
import pytest

from pillarflow import PAPER
from pillarflow.physics import hstop
from pillarflow.transient import (
    Boundaries,
    CoulombFriction,
    ForestField,
    Grid,
    SchemeOptions,
    Solver,
    State,
    make_friction,
)


def _heap_1d(grid, h0, half_width, center):
    return h0 * np.clip(1 - np.abs(grid.x_m - center) / half_width, 0, None)


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("law", ["coulomb", "mu_i"])
def test_heap_below_threshold_stays_exactly_at_rest_1d(law, order):
    # driving on the down-slope flank: tan(theta) + |dh/dx| = 0.176 + 0.1 < mu_s
    # (mu_s = tan 22.2 deg = 0.408 for both laws here)
    theta = math.radians(10.0)
    grid = Grid(nx=120, length_m=0.3, width_m=0.37)
    solver = Solver(grid, theta_rad=theta, friction=make_friction(law),
                    boundaries=Boundaries.closed(), scheme=SchemeOptions(order=order))
    state = State.from_fields(grid, _heap_1d(grid, 0.005, 0.05, 0.15))
    q0 = state.q.copy()
    for _ in range(300):
        solver.step(state, solver.stable_dt(state))
    interior = (slice(None), *grid.interior)
    assert np.array_equal(state.q[interior], q0[interior])  # bitwise: exactly at rest


def test_heap_above_threshold_moves():
    # the same heap on a slope steeper than the friction angle must flow (test can fail)
    grid = Grid(nx=120, length_m=0.3, width_m=0.37)
    solver = Solver(grid, theta_rad=math.radians(30.0),
                    friction=CoulombFriction.from_degrees(22.2),
                    boundaries=Boundaries.closed(), scheme=SchemeOptions(order=2))
    state = State.from_fields(grid, _heap_1d(grid, 0.005, 0.05, 0.15))
    h0 = state.h_m.copy()
    for _ in range(50):
        solver.step(state, solver.stable_dt(state))
    assert np.abs(state.h_m - h0).max() > 1e-4


@pytest.mark.parametrize("order", [1, 2])
def test_cone_at_rest_in_2d_with_forest(order):
    theta = math.radians(15.0)
    grid = Grid(nx=40, ny=30, length_m=0.2, width_m=0.15, dims=2)
    x, y = np.meshgrid(grid.x_m, grid.y_m)
    r = np.hypot(x - 0.1, y - 0.075)
    h = 0.004 * np.clip(1 - r / 0.06, 0, None)  # surface slope 0.067
    solver = Solver(grid, theta_rad=theta, friction=make_friction("mu_i"),
                    forest=ForestField.region(grid, 5000.0, 2e-3, x_range_m=(0.0, 0.1)),
                    boundaries=Boundaries.closed(), scheme=SchemeOptions(order=order))
    state = State.from_fields(grid, h)
    q0 = state.q.copy()
    for _ in range(100):
        solver.step(state, solver.stable_dt(state))
    interior = (slice(None), *grid.interior)
    assert np.array_equal(state.q[interior], q0[interior])


def test_pouliquen_forterre_holds_layer_below_hstop_and_stops_thicker_flow_there():
    theta = math.radians(25.0)
    p = PAPER
    hs = float(hstop(theta, tan_theta1=p.friction.mu1, tan_theta2=p.friction.mu2,
                     lambda_=p.stopping.lambda_, grain_diameter_m=p.grains.diameter_m))
    grid = Grid(nx=4, length_m=0.02, width_m=0.37)
    solver = Solver(grid, theta_rad=theta, friction=make_friction("pouliquen_forterre"),
                    boundaries=Boundaries.periodic())
    # a layer at rest just below h_stop stays exactly at rest
    state = State.from_fields(grid, 0.98 * hs)
    solver.advance(state, 1.0)
    assert np.all(state.hu_m2_s == 0.0)
    # a moving layer below h_stop decelerates and stops (never reverses)
    state = State.from_fields(grid, 0.9 * hs, 0.05)
    speeds = []
    solver.advance(state, 2.0, callback=lambda st, dt: speeds.append(st.hu_m2_s.min()))
    assert min(speeds) >= 0.0 and state.hu_m2_s.max() == 0.0
    # a layer above h_stop flows: steady Fr = beta_pf h/h_stop (Pouliquen's flow rule)
    h = 2.0 * hs
    state = State.from_fields(grid, h, 0.0)
    solver.advance(state, 8.0)
    fr = state.hu_m2_s.mean() / h / math.sqrt(p.setup.g_m_s2 * math.cos(theta) * h)
    assert fr == pytest.approx(0.136 * h / hs, rel=2e-3)


@pytest.mark.parametrize("order", [1, 2])
def test_mass_conserved_to_round_off_in_closed_box_and_h_positive(order):
    grid = Grid(nx=60, ny=24, length_m=0.3, width_m=0.12, dims=2)
    x, y = np.meshgrid(grid.x_m, grid.y_m)
    h = 0.006 * np.exp(-((x - 0.08) ** 2 + (y - 0.05) ** 2) / 0.02**2)
    solver = Solver(grid, theta_rad=math.radians(32.0), friction=make_friction("mu_i"),
                    forest=ForestField.region(grid, 2500.0, 2e-3, x_range_m=(0.15, 0.3)),
                    boundaries=Boundaries.closed(), scheme=SchemeOptions(order=order))
    state = State.from_fields(grid, h)
    v0 = state.volume_m3()
    h_min = []
    solver.advance(state, 0.5, callback=lambda st, dt: h_min.append(st.h_m.min()))
    assert abs(state.volume_m3() / v0 - 1) < 1e-13
    assert min(h_min) >= 0.0
    assert state.hu_m2_s.max() > 0  # it did flow
