"""Exact rest, mass conservation with outflow, symmetry and grid convergence of the
terrain solver (independent routes: the rest state itself, the released volume, the
mirror/transposed case, the finer grid)."""

import math

import numpy as np
import pytest

from pillarflow.terrain import run_terrain
from pillarflow.transient.friction import CoulombFriction, VoellmyFriction


def tilted_plane(ny, nx, dx, theta_deg, azimuth_deg=0.0):
    """A plane of slope θ falling towards the azimuth (0 = east, 90 = south)."""
    y, x = np.mgrid[0:ny, 0:nx] * dx
    a = math.radians(azimuth_deg)
    return -(x * math.cos(a) + y * math.sin(a)) * math.tan(math.radians(theta_deg))


def pile(ny, nx, r0, c0, radius, h_max):
    y, x = np.mgrid[0:ny, 0:nx]
    d = np.hypot(y - r0, x - c0) / radius
    return np.where(d < 1, h_max * (1 - d * d), 0.0)


@pytest.mark.parametrize(("azimuth_deg", "order"), [(0.0, 1), (30.0, 1), (90.0, 1), (30.0, 2)])
def test_pile_below_its_friction_angle_stays_put_bitwise(azimuth_deg, order):
    z = tilted_plane(40, 40, 5.0, 15.0, azimuth_deg)
    rel = pile(40, 40, 20, 20, 8, 2.0)
    res = run_terrain(z, 5.0, rel, friction=CoulombFriction.from_degrees(30.0), t_end_s=20.0,
                      snapshot_every_s=None, order=order)
    assert res.n_steps > 50
    # bitwise: the state H = h0 / cos θ never changed (h = H cos θ on the way out)
    assert np.array_equal(res.final_thickness_m, rel / res.cos_theta * res.cos_theta)
    assert np.array_equal(res.peak_thickness_m, res.final_thickness_m)
    assert np.all(res.peak_speed_m_s == 0.0)
    assert res.energy_bed_J == 0.0


def test_pile_above_its_friction_angle_moves():
    # the same pile with δ below the slope: it must slide (the rest test can fail)
    z = tilted_plane(40, 40, 5.0, 15.0)
    rel = pile(40, 40, 20, 12, 6, 2.0)
    res = run_terrain(z, 5.0, rel, friction=CoulombFriction.from_degrees(10.0), t_end_s=5.0,
                      snapshot_every_s=None)
    assert res.max_speed_m_s > 1.0
    assert not np.array_equal(res.final_thickness_m, rel)


@pytest.mark.parametrize("order", [1, 2])
def test_mass_conserved_to_round_off_with_outflow(order):
    # a flow that leaves the grid through its lower (eastern) edge
    z = tilted_plane(30, 60, 5.0, 35.0, 10.0)
    rel = pile(30, 60, 15, 15, 8, 3.0)
    res = run_terrain(z, 5.0, rel, friction=VoellmyFriction(mu_coulomb=0.2, xi_m_s2=2000.0),
                      t_end_s=60.0, ke_stop_fraction=0.0, snapshot_every_s=None, order=order)
    v0 = res.released_volume_m3
    # released volume from the input (bed area dx²/cos θ per cell)
    assert v0 == pytest.approx(np.sum(rel * 25.0 / res.cos_theta), rel=1e-14)
    assert res.volume_out_m3[-1] > 0.5 * v0
    v_grid = np.sum(res.final_thickness_m * 25.0 / res.cos_theta)
    assert abs(v_grid + res.volume_out_m3[-1] - v0) < 1e-12 * v0
    assert res.mass_balance_rel_error < 1e-12
    assert np.all(np.diff(res.volume_out_m3) >= 0)  # nothing ever flows in


def valley(ny, nx, dx):
    """A valley falling towards the south, symmetric about its central column."""
    y, x = np.mgrid[0:ny, 0:nx] * dx
    xc = (nx - 1) * dx / 2
    return -y * math.tan(math.radians(28.0)) + 0.002 * (x - xc) ** 2 * dx / 5.0


def test_mirror_symmetric_case_gives_a_mirror_symmetric_result():
    ny, nx = 60, 31
    z = valley(ny, nx, 5.0)
    rel = pile(ny, nx, 10, 15, 5, 2.0)
    assert np.array_equal(z, z[:, ::-1]) and np.array_equal(rel, rel[:, ::-1])
    res = run_terrain(z, 5.0, rel, friction=VoellmyFriction(mu_coulomb=0.2, xi_m_s2=2000.0),
                      t_end_s=30.0, snapshot_every_s=None)
    for f in (res.peak_thickness_m, res.peak_speed_m_s, res.final_thickness_m):
        assert np.allclose(f, f[:, ::-1], rtol=1e-10, atol=1e-12 * f.max())
    assert res.max_speed_m_s > 5.0


@pytest.mark.parametrize("order", [1, 2])
def test_transposed_case_gives_the_transposed_result(order):
    # x and y faces take different code paths: the transposed terrain must give the
    # transposed result
    ny, nx = 50, 36
    z = tilted_plane(ny, nx, 5.0, 30.0, 35.0) + 0.01 * np.sin(np.arange(nx) / 4.0)[None, :]
    rel = pile(ny, nx, 14, 12, 6, 2.0)
    kw = dict(friction=VoellmyFriction(mu_coulomb=0.25, xi_m_s2=1500.0), t_end_s=25.0,
              snapshot_every_s=None, order=order)
    a = run_terrain(z, 5.0, rel, **kw)
    b = run_terrain(z.T.copy(), 5.0, rel.T.copy(), **kw)
    for fa, fb in ((a.peak_thickness_m, b.peak_thickness_m),
                   (a.final_thickness_m, b.final_thickness_m),
                   (a.peak_speed_m_s, b.peak_speed_m_s)):
        assert np.allclose(fa, fb.T, rtol=1e-9, atol=1e-11 * fa.max())
    assert a.max_speed_m_s > 5.0


def path_runout(dx):
    """Runout on a generated path: a 30° slope that bends into a flat runout (quasi-1-D:
    a release uniform across 4 rows)."""
    x = np.arange(int(round(1600 / dx))) * dx + dx / 2
    # a smooth bend from 30° to 0° between x = 500 and 700 m (a hockey stick)
    t30 = math.tan(math.radians(30.0))
    s = np.clip((x - 500.0) / 200.0, 0, 1)
    slope = t30 * (1 - s)
    zx = -np.cumsum(slope) * dx
    z = np.tile(zx, (4, 1))
    rel = np.tile(np.where((x > 100) & (x < 200), 2.0, 0.0), (4, 1))
    res = run_terrain(z, dx, rel, friction=VoellmyFriction(mu_coulomb=0.2, xi_m_s2=1000.0),
                      t_end_s=200.0, snapshot_every_s=None)
    reached = np.nonzero(res.peak_pressure_kPa[1] > 1.0)[0]
    return x[reached.max()] + dx / 2


def test_runout_converges_with_the_grid():
    r = [path_runout(dx) for dx in (10.0, 5.0, 2.5)]
    assert r[0] > 600.0  # it ran into the bend
    d1 = abs(r[1] - r[0])
    d2 = abs(r[2] - r[1])
    # measured: 700, 710, 717.5 m (and 721.25 m at dx = 1.25 m): differences shrink; with the
    # centripetal bed reaction (review R3) 710, 715, 720 m (725, 729.4 m at 1.25, 0.625 m):
    # the 1 kPa runout moves by cells of dx, the deposit's centre converges at first order
    # (633.5, 638.6, 641.3, 642.7 m)
    assert d2 <= d1
    assert d2 < 0.02 * r[2]


@pytest.mark.parametrize(("h_mm", "moves"), [(2.0, False), (6.0, True)])
def test_pouliquen_forterre_layer_rests_below_h_stop(h_mm, moves):
    # lab law: h_stop(25°) = λ d (tan θ2 − tan 25°)/(tan 25° − tan θ1) = 3.3 mm (paper
    # Eq. 1 with θ1 = 22.2°, θ2 = 36.6°, λ = 1.55, d = 0.45 mm): a uniform layer thinner
    # than that is held, bitwise; a thicker one flows
    from pillarflow.laws import make_law

    law = make_law("pouliquen_forterre")
    z = tilted_plane(6, 40, 0.005, 25.0)
    rel = np.full(z.shape, h_mm * 1e-3)
    res = run_terrain(z, 0.005, rel, friction=law, t_end_s=0.5, ke_stop_fraction=0.0,
                      snapshot_every_s=None, density_kg_m3=1512.0, h_dry_m=1e-9)
    still = np.array_equal(res.final_thickness_m, rel / res.cos_theta * res.cos_theta)
    assert still is not moves
    assert (res.max_speed_m_s > 0.01) is moves
