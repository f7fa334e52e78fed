"""DEM geometry, units and input deck (no LAMMPS needed)."""

import math
from pathlib import Path

import numpy as np
import pytest

from pillarflow.dem.geometry import (
    periodic_distance,
    random_pillars,
    square_lattice,
)
from pillarflow.dem.inputs import (
    TYPE_FREE,
    DemConfig,
    build_system,
    data_text,
    deck_text,
    tilt_commands,
)
from pillarflow.dem.setup import cell_config
from pillarflow.dem.units import ReducedUnits
from pillarflow.errors import ParameterError

GOLDEN = Path(__file__).parent / "golden" / "deck_tiny.lmp"


@pytest.mark.parametrize("orientation, n", [(0.0, 1), (45.0, 2), (26.565051, 5)])
def test_lattice_density_and_nearest_neighbour(orientation, n):
    lay = square_lattice(10.0, 4.4, orientation_deg=orientation)
    assert lay.n_pillars == n
    assert lay.chi == pytest.approx(1 / 10.0**2)  # χ = 1/Δ² whatever the orientation
    if n > 1:  # nearest neighbours at Δ (square lattice)
        dist = periodic_distance(lay.xy[:, None], lay.xy[None], lay.lx, lay.ly)
        np.fill_diagonal(dist, np.inf)
        assert dist.min() == pytest.approx(10.0)


def test_45_degrees_is_the_centred_square():
    lay = square_lattice(10.0, 4.4, orientation_deg=45.0)
    assert lay.lx == pytest.approx(10.0 * math.sqrt(2))
    np.testing.assert_allclose(sorted(map(tuple, lay.xy)), [(0, 0), (lay.lx / 2, lay.ly / 2)],
                               atol=1e-9)


def test_bad_orientation_lists_valid_ones():
    with pytest.raises(ParameterError, match="valid orientations"):
        square_lattice(10.0, 4.4, orientation_deg=10.0)


def test_random_pillars_respect_gap_and_are_seeded():
    a = random_pillars(12, 60.0, 4.4, min_gap=3.0, seed=7)
    b = random_pillars(12, 60.0, 4.4, min_gap=3.0, seed=7)
    np.testing.assert_array_equal(a.xy, b.xy)
    dist = periodic_distance(a.xy[:, None], a.xy[None], 60.0, 60.0)
    np.fill_diagonal(dist, np.inf)
    assert dist.min() >= 4.4 + 3.0


def test_random_pillars_impossible():
    with pytest.raises(ParameterError, match="could not place"):
        random_pillars(50, 20.0, 4.4, min_gap=2.0, seed=1, max_tries=2000)


def test_units_of_a_glass_bead():
    u = ReducedUnits(grain_diameter_m=450e-6, rho_grain_kg_m3=2520.0, g_m_s2=9.81)
    assert u.mass_kg == pytest.approx(2520.0 * math.pi / 6 * 450e-6**3)
    assert u.velocity_m_s == pytest.approx(math.sqrt(9.81 * 450e-6))
    assert u.time_s * u.velocity_m_s == pytest.approx(450e-6)


def test_cell_from_lab_units():
    # χ = 1 cm⁻² → Δ = 10 mm = 22.2 d; D = 2 mm = 4.44 d
    cfg, _ = cell_config(theta_deg=28, h_over_d=10, chi_per_cm2=1.0)
    assert cfg.layout.lx == pytest.approx(0.01 / 450e-6)
    assert cfg.layout.diameter == pytest.approx(2e-3 / 450e-6)
    with pytest.raises(ParameterError, match="arrangement"):
        cell_config(theta_deg=28, h_over_d=10, chi_per_cm2=1.0, arrangement="hexagonal")


def test_system_fills_target_volume_without_overlaps(tiny_config):
    s = build_system(tiny_config)
    free = s.types == TYPE_FREE
    # grain volume = φ_fill h A_free to within one grain
    target = tiny_config.phi_fill * tiny_config.h_target * tiny_config.layout.free_area
    assert abs(s.free_volume - target) <= math.pi / 6 * 1.1**3
    x = s.xyz[free]
    d = s.diameter[free]
    lx, ly = tiny_config.layout.lx, tiny_config.layout.ly
    dxy = x[:, None, :2] - x[None, :, :2]
    dxy[..., 0] -= lx * np.round(dxy[..., 0] / lx)
    dxy[..., 1] -= ly * np.round(dxy[..., 1] / ly)
    r = np.sqrt((dxy**2).sum(-1) + (x[:, None, 2] - x[None, :, 2]) ** 2)
    np.fill_diagonal(r, np.inf)
    assert np.all(r >= (d[:, None] + d[None, :]) / 2)
    assert np.all(np.abs(d - 1) <= tiny_config.polydispersity)
    # the data file lists every atom once
    text = data_text(s)
    assert f"{s.xyz.shape[0]} atoms" in text


def test_golden_deck(tiny_config):
    s = build_system(tiny_config)
    deck = deck_text(tiny_config, s, "cell.data", chunk_steps=500)
    assert deck == GOLDEN.read_text()


def test_tilted_gravity_components(tiny_config):
    line = [c for c in tilt_commands(tiny_config) if "gravity" in c][0]
    gx, gy, gz = map(float, line.split()[-3:])
    th = math.radians(10.0)
    assert (gx, gy, gz) == pytest.approx((math.sin(th), 0.0, -math.cos(th)))


def test_config_roundtrip(tiny_config):
    again = DemConfig.from_dict(tiny_config.to_dict())
    assert again.to_dict() == tiny_config.to_dict()
