"""Thin fronts and second surges meeting arrested material on terrain (issue #19, item 4).

First an avalanche on generated rough terrain comes to rest (Voellmy μ = 0.3); its deposit
is then the initial state, at rest, of a second run with a new release at the top: a thin
front (1 cm) or a second surge (1 m). Independent checks: no cell far below the new
release's top is faster than a frictionless fall from it; no dry cell (H ≤ h_dry) carries
momentum at any sampled time; the time step never falls below a tenth of the one that the
free-fall speed and the deepest wave allow, CFL dx / (√(2 g Δz_max) + √(g h_max)); volume is
conserved.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from terrain_generator import generate  # noqa: E402

from pillarflow.terrain import run_terrain  # noqa: E402
from pillarflow.terrain.scenario import build_scenario  # noqa: E402
from pillarflow.terrain.solver import release_top_m  # noqa: E402
from pillarflow.transient.friction import VoellmyFriction  # noqa: E402

G = 9.81
H_DRY = 1e-6


def _law():
    return VoellmyFriction(mu_coulomb=0.3, xi_m_s2=2000.0)


@pytest.fixture(scope="module")
def deposit():
    t = generate(1, 10.0)
    r = run_terrain(t.z_m, 10.0, t.release_m, friction=_law(), t_end_s=300.0,
                    ke_stop_fraction=1e-4, snapshot_every_s=None)
    return t, r.final_thickness_m


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("h_new_m", [0.01, 1.0])
def test_second_release_onto_an_arrested_deposit(deposit, order, h_new_m):
    t, dep = deposit
    assert dep.max() > 0.5 and np.count_nonzero(dep > 0.1) > 20
    rel = dep + np.where(t.release_m > 0, h_new_m, 0.0)
    cfl = 0.45
    sc = build_scenario(
        t.z_m, 10.0, rel, friction=_law(), forest_nd_per_m=None, forest_stems_per_m2=None,
        tree_diameter_m=None, drag="paper", density_kg_m3=200.0, breakage=None,
        detrainment=None, mu_raster=None, xi_raster=None, g_m_s2=G, h_dry_m=H_DRY, cfl=cfl,
        arrival_thickness_m=0.01, order=order)
    z_top = release_top_m(sc)
    v0 = sc.volume_m3()
    dz_max = z_top - float(t.z_m.min())
    dt_floor = 0.1 * cfl * 10.0 / (math.sqrt(2 * G * dz_max) + math.sqrt(G * rel.max()))
    tt, dt_min, t_end = 0.0, math.inf, 120.0
    while tt < t_end - 1e-9:
        tt = min(tt + 5.0, t_end)
        n, code, rec = sc.advance(tt, t_end, 0.0, 1_000_000)
        dry = sc.H <= H_DRY
        assert not np.any(sc.MX[dry]) and not np.any(sc.MY[dry])
        if n > 1:
            dt_min = min(dt_min, float(np.diff(rec[0]).min()))
        if code != 0:
            break
    assert dt_min >= dt_floor, (dt_min, dt_floor)
    held0 = (dep > 0.1) & (t.release_m == 0)
    assert np.count_nonzero(held0 & (sc.smax > 0.0)) >= 5       # the front met the pile
    assert np.count_nonzero(held0 & (sc.smax == 0.0)) >= 5      # ... and parts stayed held
    far = (z_top - t.z_m) > 30.0
    bound = np.sqrt(2 * G * np.maximum(z_top - t.z_m, 0.0))
    moved = far & (sc.hmax > 0.1)
    assert np.all(sc.smax[moved] <= bound[moved]), float((sc.smax[moved] / bound[moved]).max())
    assert abs(sc.volume_m3() + sc.acc[5] - v0) <= 1e-9 * v0
