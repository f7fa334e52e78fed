"""A uniform layer on a periodic plane relaxes to the steady model's U (pillarflow.steady)."""

import math

import pytest

from pillarflow import PAPER, solve_steady
from pillarflow.transient import (
    Boundaries,
    ForestField,
    Grid,
    SchemeOptions,
    Solver,
    State,
    make_friction,
)

D = PAPER.grains.diameter_m


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize(("theta_deg", "h_over_d", "chi_per_cm2"),
                         [(29.5, 10.0, 0.0), (29.5, 10.0, 0.51), (27.0, 15.0, 0.25),
                          (31.0, 8.0, 1.0)])
def test_uniform_flow_relaxes_to_steady_u(theta_deg, h_over_d, chi_per_cm2, order):
    theta = math.radians(theta_deg)
    h = h_over_d * D
    grid = Grid(nx=4, length_m=0.02, width_m=PAPER.setup.width_m)
    solver = Solver(grid, theta_rad=theta, friction=make_friction("mu_i"),
                    forest=ForestField.from_per_cm2(grid, chi_per_cm2, 2e-3),
                    boundaries=Boundaries.periodic(), scheme=SchemeOptions(order=order))
    state = State.from_fields(grid, h, 0.0)
    solver.advance(state, 6.0)
    u, _ = state.velocity()
    expected = float(solve_steady(theta, h, chi_per_cm2 * 1e4).U_m_s)  # independent route
    assert expected > 0
    # the issue asks for 0.2 %; the solver reaches ~1e-13, so guard regressions tighter
    assert abs(u.mean() / expected - 1) < 1e-6
    # the layer stays uniform and keeps its thickness exactly (periodic, conservative)
    assert abs(state.h_m - h).max() < 1e-15
