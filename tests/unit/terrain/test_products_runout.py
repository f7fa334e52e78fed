"""Products of a terrain run: the path, the runout (AIMEC style), front position, files."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import xarray as xr

from pillarflow.terrain.products import (
    Path2D,
    front_position,
    read_path_line,
    runout,
    summary,
    thalweg,
    write_products,
)
from pillarflow.terrain.rasters import Grid, read_raster
from pillarflow.terrain.result import TerrainResult

GRID = Grid(20, 50, 10.0, 0.0, 100.0, None)       # x 0..500 m, y -100..100 m


def _xy():
    return np.meshgrid(GRID.x_centres_m(), GRID.y_centres_m())


def test_projection_on_a_bent_path_by_hand():
    path = Path2D(np.array([0.0, 100.0, 100.0]), np.array([0.0, 0.0, 100.0]), "L")
    s, d = path.project(np.array([50.0, 110.0, 90.0, 200.0]), np.array([5.0, 60.0, 30.0, 0.0]))
    np.testing.assert_allclose(s, [50.0, 160.0, 130.0, 100.0])
    np.testing.assert_allclose(d, [5.0, 10.0, 10.0, 100.0])
    assert path.length_m == 200.0
    assert path.point_at(150.0) == (100.0, 50.0)


def test_thalweg_on_an_inclined_plane_runs_straight_down_to_the_edge():
    x, y = _xy()
    z = 1000.0 - math.tan(math.radians(30)) * x + 0.0 * y   # falls eastwards
    rel = np.zeros(GRID.shape)
    rel[8:12, 3:6] = 1.0
    p = thalweg(z, GRID, rel)
    # starts at the release's highest cell (westernmost column), row 8 (the first of the
    # tied cells in row-major order), and follows -grad z: constant y, x to the last centre
    assert p.x_m[0] == pytest.approx(35.0) and p.y_m[0] == pytest.approx(15.0)
    np.testing.assert_allclose(p.y_m, 15.0, atol=1e-9)
    assert np.all(np.diff(p.x_m) > 0)
    assert p.x_m[-1] == pytest.approx(495.0, abs=1e-6)


def test_thalweg_continues_straight_over_a_flat_runout():
    x, y = _xy()
    z = np.where(x < 200.0, (200.0 - x) * 0.6, 0.0) + 0.002 * y**2   # slope, then flat valley
    rel = np.zeros(GRID.shape)
    rel[9:11, 2:4] = 1.0
    p = thalweg(z, GRID, rel)
    assert p.x_m[-1] > 480.0          # reached the eastern edge over the flat part
    assert abs(p.y_m[-1]) < 10.0      # in the valley's axis


def test_runout_is_the_farthest_projected_cell_above_the_threshold():
    x, y = _xy()
    z = 1000.0 - 0.5 * x
    ppr = np.where((x < 333.0) & (np.abs(y) < 30.0), 5.0, 0.0)
    ppr[10, 40] = 0.9                 # below 1 kPa: does not count (x = 405 m)
    path = Path2D(np.array([0.0, 500.0]), np.array([0.0, 0.0]), "line")
    r = runout(ppr, z, GRID, path, threshold_kPa=1.0)
    assert r["runout_m"] == pytest.approx(325.0)       # centre of the last column < 333 m
    assert r["runout_x_m"] == pytest.approx(325.0) and r["runout_y_m"] == 0.0
    assert r["runout_elevation_m"] == pytest.approx(1000.0 - 0.5 * 325.0)
    assert r["lowest_elevation_m"] == pytest.approx(1000.0 - 0.5 * 325.0)
    empty = runout(np.zeros(GRID.shape), z, GRID, path)
    assert empty["runout_m"] is None


def test_front_position_from_travel_times():
    x, _ = _xy()
    tt = np.where(x < 300.0, x / 10.0, np.nan)        # front at 10 m/s up to 300 m
    path = Path2D(np.array([0.0, 500.0]), np.array([0.0, 0.0]), "line")
    s = front_position(tt, GRID, path, np.array([-1.0, 0.5, 10.0, 20.4, 100.0]))
    assert np.isnan(s[0])
    np.testing.assert_allclose(s[1:], [5.0, 95.0, 195.0, 295.0])


def test_read_path_line(tmp_path):
    f = tmp_path / "p.geojson"
    f.write_text(json.dumps({"type": "FeatureCollection", "features": [{
        "type": "Feature", "properties": {},
        "geometry": {"type": "LineString", "coordinates": [[0, 0, 5], [30, 40, 0]]}}]}))
    p = read_path_line(f)
    assert p.length_m == 50.0


def _result(grid):
    x, y = np.meshgrid(grid.x_centres_m(), grid.y_centres_m())
    reach = (x < 250.0) & (np.abs(y) < 20.0)
    speed = np.where(reach, 20.0, 0.0)
    z2 = np.zeros(grid.shape)
    h_end = np.where(reach, 0.5, 0.0)
    cos = np.full(grid.shape, 0.8)
    t = np.linspace(0.0, 60.0, 7)
    snap = np.stack([h_end, h_end]).astype(np.float32)
    return TerrainResult(
        cell_size_m=grid.cell_size_m, density_kg_m3=300.0, peak_thickness_m=h_end * 2,
        peak_speed_m_s=speed, peak_pressure_kPa=300.0 * speed**2 / 1e3,
        travel_time_s=np.where(reach, x / 20.0, np.nan), final_thickness_m=h_end,
        final_speed_m_s=z2, time_s=t, kinetic_energy_J=np.zeros(7), volume_m3=np.ones(7),
        volume_out_m3=np.linspace(0, 2.0, 7), volume_detrained_m3=np.zeros(7),
        energy_forest_J=2.0e9, energy_bed_J=6.0e9,
        broken_stems_mask=reach & (x < 100.0), detrained_thickness_m=z2,
        released_volume_m3=123.0, mass_balance_rel_error=1e-15, t_stop_s=60.0,
        stop_reason="kinetic_energy", n_steps=5, cell_updates=100, wall_s=0.5,
        cell_updates_per_s=200.0, snapshot_time_s=np.array([0.0, 60.0]),
        snapshot_thickness_m=snap, snapshot_speed_m_s=snap, elevation_m=1000.0 - 0.5 * x,
        cos_theta=cos)


def test_summary_and_files(tmp_path):
    from pillarflow.terrain.case import ForestInputs

    res = _result(GRID)
    path = Path2D(np.array([0.0, 500.0]), np.array([0.0, 0.0]), "line")
    forest = ForestInputs.from_n_d(np.full(GRID.shape, 0.08), np.full(GRID.shape, 0.25))
    doc = summary(res, GRID, path, forest)
    x, y = _xy()
    reach = (x < 250.0) & (np.abs(y) < 20.0)
    assert doc["runout_m"] == pytest.approx(245.0)
    assert doc["affected_area_m2"] == pytest.approx(reach.sum() * 100.0)
    assert doc["max_speed_m_s"] == 20.0 and doc["max_thickness_m"] == 1.0
    # deposit volume: h A_bed with A_bed = dx² / cos θ
    assert doc["deposit_volume_m3"] == pytest.approx(0.5 * reach.sum() * 100.0 / 0.8)
    assert doc["forest_energy_fraction"] == pytest.approx(0.25)
    broken = reach & (x < 100.0)
    # n per map area: 0.08 stems/m² on 100 m² cells = 8 stems a cell
    assert doc["broken_stems_count"] == pytest.approx(8.0 * broken.sum())
    assert doc["volume_out_m3"] == 2.0
    files = write_products(tmp_path, res, GRID, path, doc)
    names = {f.name for f in files}
    for stem in ("peak_thickness_m", "peak_speed_m_s", "peak_pressure_kPa", "travel_time_s"):
        assert f"{stem}.asc" in names and f"{stem}.tif" in names
    back = read_raster(tmp_path / "peak_pressure_kPa.tif")
    assert back.grid.transform == GRID.transform
    np.testing.assert_allclose(back.values, res.peak_pressure_kPa, rtol=1e-6)
    tt = read_raster(tmp_path / "travel_time_s.asc")
    assert tt.nodata_count == np.count_nonzero(~reach)     # never reached: NODATA
    with xr.open_dataset(tmp_path / "terrain_run.nc", engine="h5netcdf") as ds:
        assert ds["snapshot_thickness_m"].shape == (2, *GRID.shape)
        assert ds["volume_out_m3"].values[-1] == 2.0
        assert json.loads(ds.attrs["summary_json"])["runout_m"] == pytest.approx(245.0)
    assert json.loads((tmp_path / "summary.json").read_text())["runout_m"] == pytest.approx(245.0)


def test_runout_within_a_corridor():
    x, y = _xy()
    z = 1000.0 - 0.5 * x
    ppr = np.where((x < 200.0) & (np.abs(y) < 30.0), 5.0, 0.0)
    ppr[0, 45] = 5.0                       # far off the path (y = 95 m), x = 455 m
    path = Path2D(np.array([0.0, 500.0]), np.array([0.0, 0.0]), "line")
    assert runout(ppr, z, GRID, path)["runout_m"] == pytest.approx(455.0)
    assert runout(ppr, z, GRID, path, half_width_m=50.0)["runout_m"] == pytest.approx(195.0)
