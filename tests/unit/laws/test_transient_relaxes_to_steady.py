"""For every registered law, a uniform layer on a periodic plane relaxes in the transient
solver (explicit gravity, implicit friction and drag) to the law's own steady speed
(``steady_speed``: closed form or exact root): two independent routes to one state."""

import math

import pytest

from pillarflow import PAPER, solve_steady
from pillarflow.laws import law_names
from pillarflow.transient import (
    Boundaries,
    ForestField,
    Grid,
    SchemeOptions,
    Solver,
    State,
    make_friction,
)


@pytest.mark.parametrize("name", law_names())
@pytest.mark.parametrize("order", [1, 2])
def test_uniform_flow_relaxes_to_the_laws_steady_speed(name, order):
    theta, h, chi_per_cm2 = math.radians(29.5), 10 * PAPER.grains.diameter_m, 0.51
    law = make_friction(name)
    steady = solve_steady(theta, h, chi_per_cm2 * 1e4, law=law)
    assert str(steady.state) == "steady"  # the point has a steady state for every law
    expected = float(steady.U_m_s)
    grid = Grid(nx=4, length_m=0.02, width_m=PAPER.setup.width_m)
    solver = Solver(grid, theta_rad=theta, friction=law,
                    forest=ForestField.from_per_cm2(grid, chi_per_cm2, 2e-3),
                    boundaries=Boundaries.periodic(), scheme=SchemeOptions(order=order))
    state = State.from_fields(grid, h, 0.0)
    solver.advance(state, 6.0)
    u, _ = state.velocity()
    assert abs(u.mean() / expected - 1) < 1e-6
    assert abs(state.h_m - h).max() < 1e-15
