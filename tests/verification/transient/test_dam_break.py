"""Dam break on an inclined plane with Coulomb friction against the analytic solution of
Mangeney, Heinrich & Roche (2000), Pure Appl. Geophys. 157, 1081-1096: the Ritter
rarefaction in the frame x' = x - m t^2/2 that moves with the constant acceleration
m = g cos(theta) (tan(theta) - tan(delta)):

    h = h0                          for x' <= -c0 t
    h = (2 c0 - x'/t)^2 / (9 g cos) for -c0 t < x' < 2 c0 t,   c0 = sqrt(g cos h0)
    h = 0                           for x' >= 2 c0 t
"""

import math

import numpy as np
import pytest

from pillarflow.transient import Boundaries, CoulombFriction, Grid, SchemeOptions, Solver, State

THETA = math.radians(35.0)
DELTA_DEG = 25.0
H0 = 0.01
T = 0.5
G = 9.81


def exact_h(x, t):
    gc = G * math.cos(THETA)
    m = gc * (math.tan(THETA) - math.tan(math.radians(DELTA_DEG)))
    c0 = math.sqrt(gc * H0)
    xs = x - 0.5 * m * t * t
    return np.where(xs <= -c0 * t, H0,
                    np.where(xs >= 2 * c0 * t, 0.0, (2 * c0 - xs / t) ** 2 / (9 * gc)))


def l1_error(nx, order):
    # x in [-0.5, 1.1]: the dam at x = 0 lies on a cell face for nx a multiple of 16
    grid = Grid(nx=nx, length_m=1.6, width_m=1.0, x0_m=-0.5)
    solver = Solver(grid, theta_rad=THETA, friction=CoulombFriction.from_degrees(DELTA_DEG),
                    boundaries=Boundaries(x_lo="outflow", x_hi="outflow"),
                    scheme=SchemeOptions(order=order, h_dry_m=1e-12))
    state = State.from_fields(grid, np.where(grid.x_m < 0, H0, 0.0))
    h_min = [0.0]

    def watch(st, dt):
        h_min[0] = min(h_min[0], float(st.h_m.min()))

    solver.advance(state, T, callback=watch)
    sub = (np.arange(10) + 0.5) / 10  # cell averages of the exact solution
    xe = grid.x0_m + (np.arange(nx)[:, None] + sub[None, :]) * grid.dx
    he = exact_h(xe, T).mean(axis=1)
    return float(np.sum(np.abs(state.h_m[0] - he)) * grid.dx), h_min[0]


@pytest.mark.parametrize(("order", "min_rate", "first_rate"), [(1, 0.65, 0.6), (2, 0.9, 0.9)])
def test_mangeney_dam_break_converges(order, min_rate, first_rate):
    nxs = [160, 320, 640, 1280]
    results = [l1_error(n, order) for n in nxs]
    errors = np.array([e for e, _ in results])
    assert all(hm >= 0.0 for _, hm in results)  # h never negative
    rates = np.log2(errors[:-1] / errors[1:])
    # measured (L1 orders between successive levels 160-320, 320-640, 640-1280):
    # order 1: 0.64, 0.71, 0.74; order 2: 1.10, 1.03, 0.98. The solution has a wet/dry front
    # with h ~ (x_f - x)^2 and a kink at the tail of the rarefaction, so second order
    # gives ~1 and first order approaches its rate from below: on the coarsest pair the
    # rarefaction (3 c0 T = 0.43 m) spans only 42 cells at 160 cells, the smearing of the
    # front and of the kink is not yet small against it, the error is pre-asymptotic and
    # the first-order rate lower (0.64); the test asserts that level too, and that the
    # order-1 rate rises from level to level.
    assert np.all(errors[1:] < errors[:-1]), errors  # every level is more accurate
    assert rates[0] > first_rate, rates  # the pre-asymptotic first pair
    assert np.all(rates[1:] > min_rate), rates
    if order == 1:
        assert np.all(np.diff(rates) > 0.0), rates  # the rate rises towards its asymptote
    else:
        assert abs(rates[-1] - 1.0) < 0.1, rates  # ~1 on the finest pair
    assert errors[-1] < 0.02 * H0 * 0.6  # < 2 % of the released volume per unit width
