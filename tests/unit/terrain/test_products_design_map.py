"""``design`` on a forest map (pillarflow.terrain.design_map) against pillarflow.design."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest

from pillarflow.design import critical_density, flux_ratio_point
from pillarflow.errors import ParameterError
from pillarflow.params import PAPER
from pillarflow.terrain.design_map import (
    ABOVE_THETA2,
    BELOW_THETA1,
    STEADY,
    design_map,
    slope_rad,
)
from pillarflow.terrain.rasters import Grid, read_raster, write_raster

GRID = Grid(4, 6, 10.0, 0.0, 40.0, None)


def _plane(theta_deg):
    x = GRID.x_centres_m()[None, :] + np.zeros(GRID.shape)
    return 1000.0 - math.tan(math.radians(theta_deg)) * x


def test_slope_of_a_plane():
    np.testing.assert_allclose(np.degrees(slope_rad(_plane(30.0), 10.0)), 30.0, rtol=1e-12)


@pytest.mark.parametrize("theta_deg", [25.0, 29.4, 33.0])
def test_flux_ratio_matches_the_steady_model_cell_by_cell(theta_deg):
    n = np.linspace(0.0, 0.2, GRID.ncols)[None, :] + np.zeros(GRID.shape)   # stems / m² map
    d = np.full(GRID.shape, 0.25)
    dm = design_map(_plane(theta_deg), GRID, n, d, h_m=1.0, target_ratio=2 / 3)
    theta = math.radians(theta_deg)
    p = PAPER.replace(pillar_diameter_m=0.25, cd=0.0)
    for j in range(GRID.ncols):
        chi_bed = n[0, j] * math.cos(theta)          # stems per unit bed area
        ref = flux_ratio_point(theta, 1.0, chi_bed, params=p)
        assert dm.flux_ratio[0, j] == pytest.approx(ref, rel=1e-9, abs=1e-12)
    crit = critical_density(theta, 1.0, 2 / 3, params=p, inertial=False)
    need_ha = crit.chi_m2 / math.cos(theta) * 1e4   # per bed area -> per map area, per ha
    np.testing.assert_allclose(dm.required_stems_per_ha, need_ha, rtol=1e-10)
    np.testing.assert_allclose(dm.deficit_stems_per_ha, np.maximum(need_ha - n * 1e4, 0.0),
                               rtol=1e-10, atol=1e-9)
    assert np.all(dm.regime == STEADY)


def test_regimes_outside_theta1_theta2_are_nodata():
    n = np.full(GRID.shape, 0.05)
    d = np.full(GRID.shape, 0.3)
    low = design_map(_plane(15.0), GRID, n, d, h_m=1.0, target_ratio=0.5)
    high = design_map(_plane(40.0), GRID, n, d, h_m=1.0, target_ratio=0.5)
    assert np.all(low.regime == BELOW_THETA1) and np.all(np.isnan(low.flux_ratio))
    assert np.all(high.regime == ABOVE_THETA2) and np.all(np.isnan(high.deficit_stems_per_ha))


def test_dense_forest_arrests_the_flow():
    n = np.full(GRID.shape, 0.5)
    dm = design_map(_plane(25.0), GRID, n, np.full(GRID.shape, 0.4), h_m=2.0,
                    target_ratio=0.5)
    np.testing.assert_array_equal(dm.flux_ratio, 0.0)   # β n_b h D > tan θ − tan θ1
    assert np.all(dm.deficit_stems_per_ha == 0.0)


def test_bad_parameters():
    n = np.full(GRID.shape, 0.05)
    d = np.full(GRID.shape, 0.3)
    for kw in ({"h_m": -1.0, "target_ratio": 0.5}, {"h_m": 1.0, "target_ratio": 1.5}):
        with pytest.raises(ParameterError):
            design_map(_plane(30.0), GRID, n, d, **kw)
    with pytest.raises(ParameterError, match="no trees"):
        design_map(_plane(30.0), GRID, 0 * n, 0 * d, h_m=1.0, target_ratio=0.5)


def test_design_map_command(tmp_path, capsys):
    from pillarflow.commands.design_map import add_design_map_parser

    dem = write_raster(tmp_path / "dem.asc", _plane(30.0), GRID)
    n = write_raster(tmp_path / "n.asc", np.full(GRID.shape, 600.0), GRID)
    dcm = np.full(GRID.shape, 30.0)
    dcm[0, 0] = np.nan
    dcm = write_raster(tmp_path / "d.asc", dcm, GRID)
    parser = argparse.ArgumentParser()
    add_design_map_parser(parser.add_subparsers())
    out = tmp_path / "out"
    args = parser.parse_args(["map", "--dem", str(dem), "--forest-stems-per-ha", str(n),
                              "--tree-diameter-cm", str(dcm), "--h-m", "1",
                              "--target-ratio", "0.667", "--out", str(out), "--json"])
    assert args.func(args) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert "1 NODATA cells read as no forest" in cap.err
    assert doc["forest_area_m2"] == pytest.approx((GRID.nrows * GRID.ncols - 1) * 100.0)
    assert (out / "design_map.png").is_file()
    ratio = read_raster(out / "flux_ratio.tif").values
    theta = math.radians(30.0)
    ref = flux_ratio_point(theta, 1.0, 0.06 * math.cos(theta),
                           params=PAPER.replace(pillar_diameter_m=0.3, cd=0.0))
    assert ratio[2, 3] == pytest.approx(ref, rel=1e-6)
    assert read_raster(out / "deficit_stems_per_ha.asc").grid == GRID


def test_design_map_through_the_cli_and_point_design_unchanged(tmp_path, capsys):
    from pillarflow.cli import main
    from pillarflow.terrain.bundled import field_data_path

    d = field_data_path("norway_forest_20m")
    out = tmp_path / "dm"
    assert main(["design", "map", "--dem", str(d / "dem.asc"),
                 "--forest-stems-per-ha", str(d / "stems_per_ha.asc"),
                 "--tree-diameter-cm", str(d / "diameter_cm.asc"), "--h-m", "1",
                 "--target-ratio", "0.667", "--out", str(out), "--json", "--no-maps"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["forest_area_m2"] > 0 and doc["steady_area_m2"] > 0
    assert read_raster(out / "flux_ratio.tif").grid.shape == (85, 85)
    # the point question of `design` keeps its required flags
    for argv, needle in ((["design", "--h-m", "1", "--target-ratio", "0.5"], "--theta-deg"),
                         (["design", "map", "--h-m", "1"], "--dem")):
        with pytest.raises(SystemExit) as exc:        # a usage error: one line, exit 2
            main(argv)
        assert exc.value.code == 2
        assert needle in capsys.readouterr().err
