"""Energy invariants of the terrain solver on rough terrain it was never tuned on (issue #19).

Terrain: :mod:`terrain_generator` (seeded fractal surface, gullies, a crest, a cliff up to
~65–70°, a closed basin). Independent routes: the total energy (kinetic + potential,
``solver.total_energy_J``) of a frictionless run (conservation law: it may only fall,
apart from the time-discretisation error, which must shrink at the scheme's order); the
frictionless free-fall bound √(2 g (z_top − z)) of a point mass released at the top of the
release (an energy bound: no friction law can beat it); refinement (10 → 5 → 2.5 m).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from terrain_generator import free_fall_ratio, generate  # noqa: E402

from pillarflow.laws import make_law  # noqa: E402
from pillarflow.terrain import run_terrain  # noqa: E402
from pillarflow.terrain.scenario import build_scenario  # noqa: E402
from pillarflow.terrain.solver import total_energy_J  # noqa: E402
from pillarflow.transient.friction import VoellmyFriction  # noqa: E402

RHO = 200.0


def _scenario(t, friction, order, cfl, **kw):
    return build_scenario(
        t.z_m, t.cell_size_m, kw.pop("release", t.release_m), friction=friction,
        forest_nd_per_m=None, forest_stems_per_m2=None, tree_diameter_m=None, drag="paper",
        density_kg_m3=RHO, breakage=None, detrainment=None, mu_raster=None, xi_raster=None,
        g_m_s2=9.81, h_dry_m=1e-6, cfl=cfl, arrival_thickness_m=0.01, order=order, **kw)


def _energy_history(t, order, cfl, t_end_s=10.0, every_s=0.25):
    """(largest rise of E over its start, final change, peak kinetic energy, volume out)."""
    sc = _scenario(t, make_law("coulomb", delta_deg=0.0), order, cfl)
    e0 = total_energy_J(sc)
    rise, ke_pk, tt = 0.0, 0.0, 0.0
    while tt < t_end_s - 1e-9:
        tt = min(tt + every_s, t_end_s)
        _, _, rec = sc.advance(tt, t_end_s, 0.0, 1_000_000)
        rise = max(rise, total_energy_J(sc) - e0)
        ke_pk = max(ke_pk, float(rec[1].max()) * 0.5 * RHO * t.cell_size_m ** 2)
    return rise, total_energy_J(sc) - e0, ke_pk, float(sc.acc[5])


@pytest.mark.parametrize(("seed", "order"), [(1, 1), (2, 1), (1, 2)])
def test_frictionless_energy_rise_is_time_discretisation_error(seed, order):
    """Frictionless (Coulomb δ = 0), 10 s over 5 m rough terrain: the total energy rises by
    at most a small fraction of the peak kinetic energy, and that rise shrinks with the
    time step at the scheme's order (CFL 0.4 → 0.2 → 0.1: ≈ ½ per halving at order 1,
    ≤ ¼ at order 2); the run dissipates (E_end < E_0), less than half the peak kinetic
    energy."""
    t = generate(seed, 5.0)
    cfls = (0.4, 0.2, 0.1) if order == 1 else (0.4, 0.2)
    runs = [_energy_history(t, order, c) for c in cfls]
    rises = [r[0] / r[2] for r in runs]
    for _rise, d_end, ke_pk, v_out in runs:
        assert v_out == 0.0                      # closed basin: the energy is all on the grid
        assert -0.5 * ke_pk < d_end < 0.0          # seeds 1, 2: -16 %, -30 % (cliff foot)
    if order == 1:
        assert rises[0] < 1.5e-2
        for a, b in zip(rises, rises[1:], strict=False):
            assert b < 0.65 * a, rises
    else:
        assert rises[0] < 5e-4
        assert rises[1] <= 0.25 * rises[0] + 1e-7, rises


LAWS = {"voellmy": lambda: VoellmyFriction(mu_coulomb=0.2, xi_m_s2=2000.0),
        "mu_i": lambda: make_law("mu_i")}
DZ_MIN_M = 30.0
"""The bound is checked in the cells more than 30 m (20 release thicknesses) below the top
of the release: nearer, a depth-averaged front may carry the pile's pressure energy (a
dam-break front runs at 2√(g h) against the free-fall √(2 g h)), and the draining tail of
the release, which first-order upwinding smears over the cells it left, accelerates in place
(``docs/terrain.md``, *Curvature*, what remains)."""


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("law", sorted(LAWS))
def test_no_cell_faster_than_a_frictionless_fall(law, order):
    """Voellmy and μ(I), orders 1 and 2, three seeds at 10 m and one at 5 m: no cell (peak
    h > 0.1 m, more than :data:`DZ_MIN_M` below the release top) has a peak speed above
    √(2 g (z_top − z)). (Before issue #19 the bundled 5 m path had 106 / 763 m/s at orders
    1 / 2, and at order 2 1656 cells above their bound, up to 5.7×.)"""
    for seed, dx in ((1, 10.0), (2, 10.0), (3, 10.0), (1, 5.0)):
        t = generate(seed, dx)
        r = run_terrain(t.z_m, dx, t.release_m, friction=LAWS[law](), order=order,
                        t_end_s=150.0, snapshot_every_s=None)
        z_top = r.parameters["release_top_elevation_m"]
        ratio = free_fall_ratio(r.peak_speed_m_s, r.peak_thickness_m, t.z_m, z_top)
        far = (z_top - t.z_m) > DZ_MIN_M
        assert np.any(far & (r.peak_thickness_m > 0.1))
        assert ratio[far].max() <= 1.0, (seed, dx, ratio[far].max())


def _runout_x_m(r, dx):
    hit = r.peak_pressure_kPa > 1.0
    return (np.nonzero(hit.any(axis=0))[0].max() + 0.5) * dx


@pytest.mark.parametrize("order", [1, 2])
def test_peak_speed_and_runout_converge_under_refinement(order):
    """Voellmy, seed 1 at 10, 5, 2.5 m. Measured (issue #19): peak speed 30.95 / 31.17 /
    32.28 m/s and runout 905 / 817.5 / 833.75 m at order 1; 30.79 / 32.99 / 34.37 m/s and
    825 / 827.5 / 838.75 m at order 2. The order-1 peak speed rises at 2.5 m, where the
    4.5 m wide cliff is first resolved; checked: every value within 12 % of the finest, the
    runout's change shrinking at order 1 and the peak speed's at order 2 (before the issue the
    peak speed grew without bound under refinement: 37 / 74 / 320 m/s on a 5 m path)."""
    v, x = [], []
    for dx in (10.0, 5.0, 2.5):
        t = generate(1, dx)
        r = run_terrain(t.z_m, dx, t.release_m, friction=LAWS["voellmy"](), order=order,
                        t_end_s=150.0, snapshot_every_s=None)
        v.append(float(r.peak_speed_m_s.max()))
        x.append(_runout_x_m(r, dx))
    assert max(abs(a - v[2]) for a in v) < 0.12 * v[2], v
    assert max(abs(a - x[2]) for a in x) < 0.12 * x[2], x
    if order == 1:
        assert abs(x[2] - x[1]) < abs(x[1] - x[0]), x
    else:
        assert abs(v[2] - v[1]) < abs(v[1] - v[0]), v
