"""Independent checks of issue #19 (review R4): energy of a frictionless layer in a smooth
parabolic bowl, the terrain the solver was not tuned on.

Bowl z = r²/(2R), R = 100 m, 5 m cells (slopes to 61° at the domain edge), a 1 m disc of
radius 20 m released at r = 120 m, Coulomb δ = 0 (no friction), order 1. The total energy
per map area, e = H(½|u|² + g z) + ½ g h² (H = h/cos θ, h bed-normal, |u| the tangent
speed), is summed here from the output snapshots, not taken from the solver's own
bookkeeping. In continuum it is conserved (no shocks before the layer reaches the bottom);
the issue asks that the discrete rise be time-discretisation error only, falling with Δt at
the scheme's order. Measured by the reviewer (commit of 18:00 UTC, 23 Dec): largest rise
over the first 8 s, as a fraction of the peak kinetic energy, 3.5 % at CFL 0.4 and 1.9 % at
CFL 0.1 (order 1 predicts 0.9 %), 8.2 % / 3.5 % / 1.5 % at 10 / 5 / 2.5 m (CFL 0.4): a
spatial (O(dx)) source, not a time error. On a 30° plane the same rise does fall to 0 with
Δt, so it comes with the varying slope.

Why (reviewer's derivation, 1-D, first order, flow to +x): the potential energy changes by
the upwind mass fluxes, g dt Σ_i H_i u_i (z_{i+1} − z_i)/dx, while the gravity impulse of the
bed reaction does the work −g dt Σ_i H_i u_i p_i with the centred slope p_i = (z_{i+1} −
z_{i−1})/(2 dx) (kernel_numba._update: M = M* − dt c² H λ p). The sum of the two is
+g dt Σ_i H_i |u_i| z''_i dx/2 (either flow direction): energy created on every concave bed
(z'' > 0: gully and valley floors, the runout transition, a bowl), destroyed on convex ones,
O(dx) at order 1 and O(dx²) at order 2; it vanishes on a plane, as measured. It is not the
curvature projection (that one only removes energy, as the docs say), it is the hydrostatic
part of the source against the upwind mass flux; a gravity source consistent with the mass
flux (e.g. hydrostatic reconstruction, Audusse, Bouchut, Bristeau, Klein & Perthame 2004,
SIAM J. Sci. Comput. 25, 2050–2065, which has a semi-discrete energy inequality) removes it.
"""

import numpy as np
import pytest

from pillarflow.laws import make_law
from pillarflow.terrain import run_terrain

G = 9.81


KNOWN_ORDER1_SOURCE = pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "known defect (issue #19, open): at order 1 the potential energy moves with the upwind "
    "mass flux while gravity works with the centred slope, an O(dx) energy source "
    "g dt sum H|u| z'' dx/2 on concave beds; an energy-consistent gravity source is not "
    "built yet (docs/terrain.md, 'What remains'). strict: the test reports when it is "
    "fixed"))


def _energy_rise(hs, ss, c, z):
    """Largest rise of the total energy (kinetic + potential of the column + ½ g h² per
    map area, H = h/c) over the run, as a fraction of the peak kinetic energy."""
    e = np.array([np.sum(h / c * (0.5 * s * s + G * z) + 0.5 * G * h * h)
                  for h, s in zip(hs, ss, strict=True)])
    ke = np.array([np.sum(h / c * 0.5 * s * s) for h, s in zip(hs, ss, strict=True)])
    return (e.max() - e[0]) / ke.max()


def bowl_energy_rise(dx, cfl, order=1, t_end=8.0):
    r_bowl = 100.0
    n = int(round(360.0 / dx))
    x = (np.arange(n) + 0.5) * dx - 180.0
    xx, yy = np.meshgrid(x, x)
    z = (xx**2 + yy**2) / (2.0 * r_bowl)
    gy, gx = np.gradient(z, dx)
    c = 1.0 / np.sqrt(1.0 + gx**2 + gy**2)
    rel = np.where(np.hypot(xx - 120.0, yy) < 20.0, 1.0, 0.0)
    res = run_terrain(z, dx, rel, friction=make_law("coulomb", delta_deg=0.0), t_end_s=t_end,
                      ke_stop_fraction=0.0, snapshot_every_s=0.1, order=order, cfl=cfl)
    hs = res.snapshot_thickness_m.astype(float)
    ss = res.snapshot_speed_m_s.astype(float)
    assert res.volume_out_m3[-1] == 0.0
    return _energy_rise(hs, ss, c, z)


@KNOWN_ORDER1_SOURCE
def test_frictionless_bowl_energy_rise_falls_with_dt_at_first_order():
    # order 1: the rise over 8 s must shrink at least like dt (x 1/8 for CFL 0.4 -> 0.05;
    # allow x 1/4); a spatial energy source leaves a floor that does not shrink
    r_coarse = bowl_energy_rise(5.0, 0.4)
    r_fine = bowl_energy_rise(5.0, 0.05)
    assert r_coarse > 0.0
    assert r_fine < 0.25 * r_coarse, (r_coarse, r_fine)


def halfpipe_energy_rise(dx, cfl, order=1, t_end=8.0):
    """1-D half-pipe z = x²/(2R), R = 100 m (a strip 3 cells wide), a 40 m × 1 m block at
    x = 100-140 m, no friction; largest rise of the total energy over the peak KE."""
    r_pipe = 100.0
    n = int(round(360.0 / dx))
    x = (np.arange(n) + 0.5) * dx - 180.0
    z1 = x**2 / (2.0 * r_pipe)
    c1 = 1.0 / np.sqrt(1.0 + (x / r_pipe) ** 2)
    h1 = np.where((x > 100.0) & (x < 140.0), 1.0, 0.0)
    res = run_terrain(np.tile(z1, (3, 1)), dx, np.tile(h1, (3, 1)),
                      friction=make_law("coulomb", delta_deg=0.0), t_end_s=t_end,
                      ke_stop_fraction=0.0, snapshot_every_s=0.1, order=order, cfl=cfl)
    hs = res.snapshot_thickness_m[:, 1].astype(float)
    ss = res.snapshot_speed_m_s[:, 1].astype(float)
    return _energy_rise(hs, ss, c1, z1)


@KNOWN_ORDER1_SOURCE
def test_frictionless_halfpipe_energy_rise_is_not_only_time_error():
    # measured on 3f07e1e (order 1, rise over 8 s / peak KE): CFL 0.4 / 0.1 / 0.025 ->
    # 3.52 / 1.87 / 1.53 % at dx = 5 m, 1.65 / 0.88 / 0.70 % at 2.5 m, 0.79 / 0.41 / 0.32 %
    # at 1.25 m: the dt -> 0 floor halves with dx (an O(dx) source), the time part is the
    # rest. A time error only would fall x 16 from CFL 0.4 to 0.025; allow x 4.
    r_coarse = halfpipe_energy_rise(2.5, 0.4)
    r_fine = halfpipe_energy_rise(2.5, 0.025)
    assert r_coarse > 0.0
    assert r_fine < 0.25 * r_coarse, (r_coarse, r_fine)
