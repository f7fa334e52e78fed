"""Independent checks of the terrain solver (review R3 of issue #13).

- a 1-D slope-aligned shallow-water solver written here (Rusanov fluxes on h and h U along
  the slope, implicit Voellmy friction; Savage & Hutter 1989 / Gray, Wieland & Hutter 1999
  without curvature) against ``run_terrain`` on the corresponding map raster;
- the steady uniform Voellmy speed U = √(ξ h cos θ (tan θ − μ)) with the bed-normal h
  (Voellmy 1955; the form of RAMMS, Christen, Kowalski & Bartelt 2010);
- a pile below its friction angle stays bitwise at rest;
- no speed above the free-fall bound on the bundled field case *without* the thin-front
  cap: a cell dry before a step took the centred pressure of a locked face next to a held
  pile as momentum, and 2.5e3 m/s once a few µm of mass arrived from another face.
"""

import math
from pathlib import Path

import numpy as np
import pytest

import pillarflow
import pillarflow.terrain.kernel_numba as kn
from pillarflow.laws import make_law
from pillarflow.terrain import run_terrain

G = 9.81


def slope_aligned_reference(theta, mu, xi, h_rel, s0, s1, ds, length, t_end, cfl=0.4):
    """First-order Rusanov solution of ∂t h + ∂s(hU) = 0, ∂t(hU) + ∂s(hU² + ½ g cosθ h²) =
    g h sinθ − (μ g cosθ h + g U²/ξ) sign(U) on a line along the slope (walls at the ends);
    friction by backward Euler on the speed (stops, never reverses)."""
    c, sn = math.cos(theta), math.sin(theta)
    n = int(round(length / ds))
    s = (np.arange(n) + 0.5) * ds
    h = np.where((s > s0) & (s < s1), h_rel, 0.0)
    q = np.zeros(n)
    t = 0.0
    while t < t_end:
        u = np.where(h > 1e-10, q / np.maximum(h, 1e-10), 0.0)
        a = np.abs(u) + np.sqrt(G * c * h)
        dt = min(cfl * ds / a.max(), t_end - t)
        hg = np.r_[h[0], h, h[-1]]
        ug = np.r_[-u[0], u, -u[-1]]
        ag = np.r_[a[0], a, a[-1]]
        am = np.maximum(ag[:-1], ag[1:])
        f0 = 0.5 * (hg[:-1] * ug[:-1] + hg[1:] * ug[1:]) - 0.5 * am * (hg[1:] - hg[:-1])
        m = hg * ug * ug + 0.5 * G * c * hg * hg
        f1 = 0.5 * (m[:-1] + m[1:]) - 0.5 * am * (hg[1:] * ug[1:] - hg[:-1] * ug[:-1])
        h = np.maximum(h - dt / ds * np.diff(f0), 0.0)
        q = q - dt / ds * np.diff(f1) + dt * G * sn * h
        r = np.abs(q) - dt * mu * G * c * h
        k2 = dt * G / xi
        rp = np.maximum(r, 0.0)
        den = h + np.sqrt(h * h + 4.0 * k2 * rp)
        sp = np.where((r > 0) & (h > 1e-10), 2.0 * rp / np.where(den > 0, den, 1.0), 0.0)
        q = np.sign(q) * h * sp
        t += dt
    return s, h


def test_voellmy_block_slide_matches_an_independent_slope_aligned_solver():
    th, mu, xi = math.radians(30.0), 0.2, 1000.0
    c = math.cos(th)
    s_ref, h_ref = slope_aligned_reference(th, mu, xi, 2.0, 20.0, 60.0, 0.125, 500.0, 10.0)
    ds = 0.25
    nx, ny = int(round(500.0 / ds)), 3
    x = (np.arange(nx) + 0.5) * ds * c
    s = x / c
    z = np.tile(-x * math.tan(th), (ny, 1))
    rel = np.tile(np.where((s > 20.0) & (s < 60.0), 2.0, 0.0), (ny, 1))
    res = run_terrain(z, ds * c, rel, friction=make_law("voellmy", mu=mu, xi_m_s2=xi),
                      t_end_s=10.0, ke_stop_fraction=0.0, snapshot_every_s=None)
    h = res.final_thickness_m[1]
    # measured (review R3): front 196.38 m vs 196.19 m, L1 1.5 % of the volume
    front, front_ref = s[h > 0.01].max(), s_ref[h_ref > 0.01].max()
    assert abs(front - front_ref) < 1.0
    l1 = np.abs(h - np.interp(s, s_ref, h_ref)).sum() * ds / (h_ref.sum() * 0.125)
    assert l1 < 0.025, l1
    assert abs(h.sum() * ds - 80.0) < 1e-9  # volume per unit width, 2 m × 40 m


def test_steady_voellmy_speed_uses_the_bed_normal_thickness():
    th, mu, xi, h0 = math.radians(30.0), 0.2, 1000.0, 1.0
    c = math.cos(th)
    dx = 10.0 * c
    x = (np.arange(400) + 0.5) * dx
    z = np.tile(-x * math.tan(th), (3, 1))
    res = run_terrain(z, dx, np.full(z.shape, h0),
                      friction=make_law("voellmy", mu=mu, xi_m_s2=xi), t_end_s=60.0,
                      ke_stop_fraction=0.0, snapshot_every_s=None)
    u_steady = math.sqrt(xi * h0 * c * (math.tan(th) - mu))  # 18.077 m/s (19.43 with h/c)
    mid = res.final_speed_m_s[1, 300:310]
    assert np.allclose(mid, u_steady, rtol=1e-6), mid
    assert np.allclose(res.final_thickness_m[1, 300:310], h0, rtol=1e-9)


@pytest.mark.parametrize("law", [make_law("coulomb", delta_deg=30.0),
                                 make_law("voellmy", mu=math.tan(math.radians(30.0)),
                                          xi_m_s2=1000.0)])
def test_pile_at_20_deg_with_30_deg_friction_is_bitwise_at_rest(law):
    th = math.radians(20.0)
    ny, nx, dx = 30, 40, 2.0
    y, x = np.mgrid[0:ny, 0:nx]
    z = -(x + 0.5) * dx * math.tan(th)
    r = np.hypot(x - 20, y - 15) * dx
    rel = np.where(r < 12.0, 1.0 + 0.5 * (1 - r / 12.0), 0.0)  # a low cone on a plateau
    res = run_terrain(z, dx, rel, friction=law, t_end_s=20.0, ke_stop_fraction=0.0,
                      snapshot_every_s=None)
    assert np.array_equal(res.final_thickness_m, rel)
    assert np.all(res.final_speed_m_s == 0.0)


def test_no_speed_above_free_fall_without_the_thin_front_cap(monkeypatch):
    # the bundled Norwegian path (20 m cells) with μ(I), the cap of thin cells switched off:
    # before the locked-face fix a wetted cell reached 2541 m/s (bound 125 m/s); after it
    # 45.9 m/s, the same as with the cap
    monkeypatch.setattr(kn, "H_THIN_M", 0.0)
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
    assert 10.0 < res.max_speed_m_s < 0.5 * bound
    assert res.mass_balance_rel_error < 1e-12


def bend_profile(x, x1=200.0, radius=100.0, theta_deg=30.0):
    """A slope, a circular (concave) arc of ``radius`` [m] tangent to it at x1, then flat."""
    theta = math.radians(theta_deg)
    x2 = x1 + radius * math.sin(theta)
    arc = radius - np.sqrt(np.maximum(radius**2 - (x - x2) ** 2, 0.0))
    z1 = radius - math.sqrt(radius**2 - (x1 - x2) ** 2)
    return np.where(x < x1, (x1 - x) * math.tan(theta) + z1, np.where(x < x2, arc, 0.0)), x2


def test_frictionless_flow_keeps_its_energy_through_a_concave_bend():
    # energy conservation of a frictionless layer, ½|u|² + g z + ½ g h (per unit bed mass):
    # through a 30° -> 0° arc of radius 100 m the bed reaction must include the centripetal
    # u·(∇∇z)·u; with the hydrostatic reaction alone 23 % of the energy was lost (E1/E0 =
    # 0.770, 0.768, 0.767 at dx = 2, 1, 0.5 m: a missing term, not grid error; the point
    # mass loses sin²30° = 25 %). Measured after the fix: 1.0058, 1.0027, 1.0013.
    dx = 2.0
    x = (np.arange(300) + 0.5) * dx
    z1, x2 = bend_profile(x)
    z = np.tile(z1, (3, 1))
    h0 = np.where((x > 20.0) & (x < 60.0), 0.5, 0.0)
    res = run_terrain(z, dx, np.tile(h0, (3, 1)), friction=make_law("coulomb", delta_deg=0.0),
                      t_end_s=12.0, ke_stop_fraction=0.0, snapshot_every_s=None)
    c = res.cos_theta[1]
    h, s = res.final_thickness_m[1], res.final_speed_m_s[1]
    assert np.all(h[x < x2] < 1e-3)  # the layer is past the bend
    e0 = np.sum(h0 / c * G * z1 + 0.5 * G * h0 * h0)
    e1 = np.sum(h / c * (0.5 * s * s + G * z1) + 0.5 * G * h * h)
    assert abs(e1 / e0 - 1.0) < 0.01, e1 / e0


def test_frictionless_flow_keeps_its_energy_over_a_convex_bend():
    # a 10° slope that steepens to 35° over a convex arc of radius 200 m (sin of the slope
    # angle linear in x): without the centripetal reaction the energy grew by 2.0 % at dx =
    # 2 and 1 m (relative to the lowest point); with it 1.0000
    dx = 2.0
    x = (np.arange(350) + 0.5) * dx
    s_lo, s_hi = math.sin(math.radians(10.0)), math.sin(math.radians(35.0))
    sa = np.clip(s_lo + (x - 150.0) / 200.0, s_lo, s_hi)
    z1 = -np.cumsum(np.tan(np.arcsin(sa))) * dx
    z1 -= z1.min()
    h0 = np.where((x > 20.0) & (x < 60.0), 0.5, 0.0)
    res = run_terrain(np.tile(z1, (3, 1)), dx, np.tile(h0, (3, 1)),
                      friction=make_law("coulomb", delta_deg=0.0), t_end_s=14.0,
                      ke_stop_fraction=0.0, snapshot_every_s=None)
    c = res.cos_theta[1]
    h, s = res.final_thickness_m[1], res.final_speed_m_s[1]
    e0 = np.sum(h0 / c * G * z1 + 0.5 * G * h0 * h0)
    e1 = np.sum(h / c * (0.5 * s * s + G * z1) + 0.5 * G * h * h)
    assert abs(e1 / e0 - 1.0) < 0.002, e1 / e0
