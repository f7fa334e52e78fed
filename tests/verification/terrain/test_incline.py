"""The terrain solver on a uniform incline, against two independent routes:

- the slope-aligned lab solver :mod:`pillarflow.transient` (another code, other unknowns:
  h and h U along the slope on a grid of dξ = dx / cos θ): front position and profile
  within 1 %;
- the analytic dam break of Mangeney, Heinrich & Roche (2000, Pure Appl. Geophys. 157,
  1081-1096) with Coulomb friction: the Ritter rarefaction in the frame moving with the
  acceleration m = g cos θ (tan θ − tan δ).
"""

import math

import numpy as np
import pytest

from pillarflow.terrain import run_terrain
from pillarflow.transient import Boundaries, CoulombFriction, Grid, SchemeOptions, Solver, State

THETA = math.radians(35.0)
DELTA_DEG = 25.0
G = 9.81
NY = 3


def plane(nx, dx_h):
    """A plane falling towards the east: z = −x tan θ (x the horizontal distance)."""
    x = (np.arange(nx) + 0.5) * dx_h
    return np.tile(-x * math.tan(THETA), (NY, 1)), x


def terrain_run(nx, dx_h, h0_slope, t_end, order=1):
    z, _ = plane(nx, dx_h)
    rel = np.tile(h0_slope, (NY, 1))
    res = run_terrain(z, dx_h, rel, friction=CoulombFriction.from_degrees(DELTA_DEG),
                      t_end_s=t_end, ke_stop_fraction=0.0, snapshot_every_s=None,
                      h_dry_m=1e-12, density_kg_m3=1500.0, order=order)
    return res


def test_matches_the_slope_aligned_lab_solver():
    # slope grid dξ = 0.05 m; the terrain grid is its horizontal projection
    nx, dxi = 600, 0.05
    dx_h = dxi * math.cos(THETA)
    xi = (np.arange(nx) + 0.5) * dxi
    h0 = np.where((xi > 2.0) & (xi < 5.0), 1.0, 0.0)
    t_end = 3.0
    res = terrain_run(nx, dx_h, h0, t_end)
    h_t = res.final_thickness_m[1]
    # no cross-slope structure (HLL of two equal states is their flux up to round-off)
    assert np.allclose(res.final_thickness_m[0], h_t, rtol=1e-10, atol=1e-13)

    grid = Grid(nx=nx, length_m=nx * dxi, width_m=1.0)
    lab = Solver(grid, theta_rad=THETA, friction=CoulombFriction.from_degrees(DELTA_DEG),
                 boundaries=Boundaries(x_lo="outflow", x_hi="outflow"),
                 scheme=SchemeOptions(order=1, h_dry_m=1e-12, cfl=0.45))
    state = State.from_fields(grid, h0)
    lab.advance(state, t_end)
    h_l = state.h_m[0]

    vol = h0.sum() * dxi
    # profile: L1 difference below 1 % of the released volume
    assert np.sum(np.abs(h_t - h_l)) * dxi < 0.01 * vol
    # front: the farthest cell thicker than 1 mm, along the slope
    f_t = xi[np.nonzero(h_t > 1e-3)[0].max()]
    f_l = xi[np.nonzero(h_l > 1e-3)[0].max()]
    travel = f_l - 5.0
    assert travel > 10.0  # the front moved
    assert abs(f_t - f_l) < 0.01 * travel
    # speeds: the peak speed (tangent) agrees
    u_l = state.velocity(1e-6)[0][0]
    assert res.max_speed_m_s == pytest.approx(np.abs(u_l).max(), rel=0.02)


def exact_h(xi, t, h0):
    gc = G * math.cos(THETA)
    m = gc * (math.tan(THETA) - math.tan(math.radians(DELTA_DEG)))
    c0 = math.sqrt(gc * h0)
    xs = xi - 0.5 * m * t * t
    return np.where(xs <= -c0 * t, h0,
                    np.where(xs >= 2 * c0 * t, 0.0, (2 * c0 - xs / t) ** 2 / (9 * gc)))


def dam_break_error(nx, order=1):
    h0, t = 0.01, 0.5
    length = 2.6  # ξ in [-1.5, 1.1], the dam at ξ = 0 on a face (nx a multiple of 26)
    dxi = length / nx
    dx_h = dxi * math.cos(THETA)
    xi = -1.5 + (np.arange(nx) + 0.5) * dxi
    res = terrain_run(nx, dx_h, np.where(xi < 0, h0, 0.0), t, order)
    sub = (np.arange(10) + 0.5) / 10
    xe = -1.5 + (np.arange(nx)[:, None] + sub[None, :]) * dxi
    he = exact_h(xe, t, h0).mean(axis=1)
    h = res.final_thickness_m[1]
    assert h.min() >= 0.0
    # the exact solution is fed from an endless upslope reservoir; the domain's upslope edge
    # lets nothing in, and its depletion wave (c0 t = 0.14 m behind the layer that moved
    # m t²/2 = 0.24 m) stays above ξ = -1.1 at t = 0.5 s: compare below ξ = -1
    keep = xi > -1.0
    return float(np.sum(np.abs(h - he)[keep]) * dxi), res


@pytest.mark.parametrize(("order", "min_rate"), [(1, 0.6), (2, 0.9)])
def test_mangeney_dam_break_converges(order, min_rate):
    errs = []
    for nx in (260, 520, 1040):
        e, res = dam_break_error(nx, order)
        errs.append(e)
        assert res.mass_balance_rel_error < 1e-13
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    # a solution with a wet/dry front (h ~ (x_f - x)²) and a kink at the tail: order 1
    # gives ~0.7, order 2 ~1 (as the lab solver); measured here 0.62, 0.69 and 1.05, 1.02
    assert np.all(rates > min_rate - 0.1) and rates[-1] > min_rate, rates
    assert errs[-1] < 0.02 * 0.01 * 0.6  # < 2 % of the released volume per unit width


def test_front_speed_bounded_by_the_dam_break_front():
    # μ(I) of the lab grains at field scale (μ ≥ μ1 = tan θ1): no material can move faster
    # than the front of Mangeney's dam break with Coulomb friction tan θ1, u = m t + 2 c0
    # (c0 = √(g cos θ h0))
    from pillarflow.laws import make_law

    law = make_law("mu_i")
    ny, nx, dx_h = 40, 160, 5.0 * math.cos(THETA)
    y, x = np.mgrid[0:ny, 0:nx]
    z = -(x + 0.5) * dx_h * math.tan(THETA)
    h0 = 2.0
    rel = np.where((np.abs(y - 20) < 8) & (x > 10) & (x < 26), h0, 0.0)
    t = 10.0
    res = run_terrain(z, dx_h, rel, friction=law, t_end_s=t, ke_stop_fraction=0.0,
                      snapshot_every_s=None)
    gc = G * math.cos(THETA)
    bound = gc * (math.tan(THETA) - law.mu1) * t + 2.0 * math.sqrt(gc * h0)
    assert 0.5 * bound < res.max_speed_m_s <= bound


def test_no_speed_above_free_fall_on_real_terrain():
    # energy bound: nothing moves faster than a frictionless fall from the highest released
    # cell to the lowest terrain, √(2 g Δz). On the bundled Norwegian path (20 m cells) with
    # μ(I), a cell being wetted reached 2.5e3 m/s (bound 125 m/s) before the front-speed cap
    # of thin cells
    from pathlib import Path

    import pillarflow
    from pillarflow.laws import make_law

    d = Path(pillarflow.__file__).parent / "data" / "field" / "norway_forest_20m"

    def read(name):
        a = np.loadtxt(d / name, skiprows=6)
        return np.where(a == -9999, np.nan, a)

    z = read("dem.asc")
    rel = np.nan_to_num(read("release.asc"))
    nd = np.nan_to_num(read("nd_per_m.asc"))
    res = run_terrain(z, 20.0, rel, friction=make_law("mu_i"), forest_nd_per_m=nd,
                      t_end_s=200.0, snapshot_every_s=None)
    bound = math.sqrt(2 * G * (z[rel > 0].max() - z.min()))
    assert 10.0 < res.max_speed_m_s < bound
    assert res.mass_balance_rel_error < 1e-12
