"""Issue #19 at unit level: the curvature and earth-pressure options, the total energy and
the free-fall bound of the summary, each against a hand computation."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from pillarflow.errors import ParameterError, PillarflowWarning
from pillarflow.laws import make_law
from pillarflow.terrain import run_terrain
from pillarflow.terrain.products import energy_checks

G = 9.81


def _plane(theta_deg=30.0, n=(30, 40), dx=5.0):
    ny, nx = n
    x = (np.arange(nx) + 0.5) * dx
    z = np.tile(-np.tan(np.radians(theta_deg)) * x, (ny, 1)) + 500.0
    rel = np.zeros(n)
    rel[10:20, 5:12] = 1.0
    return z, rel, dx


def test_curvature_none_is_full_on_a_plane():
    """No curvature on a plane: the slope-transport terms vanish (Δp = 0 up to the
    round-off of the DEM's differences)."""
    z, rel, dx = _plane()
    kw = dict(friction=make_law("coulomb", delta_deg=20.0), t_end_s=4.0,
              snapshot_every_s=None)
    a = run_terrain(z, dx, rel, curvature="full", **kw)
    b = run_terrain(z, dx, rel, curvature="none", **kw)
    np.testing.assert_allclose(a.peak_speed_m_s, b.peak_speed_m_s, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.final_thickness_m, b.final_thickness_m, rtol=1e-9,
                               atol=1e-12)
    assert a.parameters["curvature"] == "full" and b.parameters["curvature"] == "none"


def test_k_zero_slides_like_a_point_mass():
    """K = 0: no pressure gradient, every wet cell accelerates at g (sin θ − tan δ cos θ)."""
    z, rel, dx = _plane(30.0)
    r = run_terrain(z, dx, rel, friction=make_law("coulomb", delta_deg=20.0), t_end_s=3.0,
                    ke_stop_fraction=0.0, snapshot_every_s=None, earth_pressure_coefficient=0.0)
    th = math.radians(30.0)
    s_exact = G * (math.sin(th) - math.tan(math.radians(20.0)) * math.cos(th)) * r.t_stop_s
    wet = r.final_thickness_m > 1e-3
    assert wet.sum() > 50
    # (rtol 2e-4: the front cells, wetted late, lag by the thin-front cap of one step)
    np.testing.assert_allclose(r.final_speed_m_s[wet], s_exact, rtol=2e-4)
    r1 = run_terrain(z, dx, rel, friction=make_law("coulomb", delta_deg=20.0), t_end_s=3.0,
                     ke_stop_fraction=0.0, snapshot_every_s=None)
    assert r1.final_speed_m_s.max() > 1.05 * s_exact        # K = 1: the front runs ahead


@pytest.mark.parametrize(("kw", "word"), [({"curvature": "half"}, "curvature"),
                                          ({"earth_pressure_coefficient": -0.5},
                                           "earth_pressure_coefficient"),
                                          ({"earth_pressure_coefficient": 11.0},
                                           "earth_pressure_coefficient")])
def test_bad_options_name_the_parameter(kw, word):
    z, rel, dx = _plane()
    with pytest.raises(ParameterError, match=word):
        run_terrain(z, dx, rel, friction="coulomb", t_end_s=1.0, **kw)


def test_total_energy_at_start_is_the_hand_sum():
    z, rel, dx = _plane()
    r = run_terrain(z, dx, rel, friction=make_law("coulomb", delta_deg=20.0), t_end_s=2.0,
                    snapshot_every_s=None, density_kg_m3=300.0)
    c = 1.0 / math.sqrt(1.0 + math.tan(math.radians(30.0)) ** 2)
    H = rel / c
    e0 = 300.0 * dx * dx * np.sum(G * H * z + 0.5 * G * (c * H) ** 2)
    e_start, e_end = r.parameters["energy_total_J"]
    assert e_start == pytest.approx(e0, rel=1e-12)
    assert e_end < e_start                       # Coulomb friction dissipates
    assert r.parameters["release_top_elevation_m"] == pytest.approx(np.max((z + H)[rel > 0]))


def test_energy_checks_against_hand_values():
    z = np.array([[100.0, 80.0, 60.0, 120.0]])
    res = SimpleNamespace(
        elevation_m=z, peak_thickness_m=np.array([[1.0, 1.0, 0.05, 1.0]]),
        peak_speed_m_s=np.array([[3.0, 10.0, 40.0, 5.0]]),
        parameters={"energy_total_J": [5.0, 4.0], "release_top_elevation_m": 101.0,
                    "g_m_s2": G})
    doc = energy_checks(res)
    # cell 0: 3/√(2g·1) = 0.677; cell 1: 10/√(2g·21) = 0.493; cell 2 too thin; cell 3 above
    assert doc["energy_bound_ratio_max"] == pytest.approx(3.0 / math.sqrt(2 * G * 1.0))
    assert doc["energy_bound_cells_above"] == 0
    res.peak_speed_m_s[0, 1] = 30.0                  # 30/√(2g·21) = 1.478, 21 m below: near
    with pytest.warns(PillarflowWarning, match="energy_bound_ratio_max"):
        doc = energy_checks(res)
    assert doc["energy_bound_ratio_max"] == pytest.approx(30.0 / math.sqrt(2 * G * 21.0))
    assert doc["energy_bound_cells_above"] == 1 and doc["energy_bound_cells_above_far"] == 0
    assert "within 30 m" in doc["warnings"][0]
    assert doc["energy_total_J"] == {"start": 5.0, "end": 4.0}
