"""Raster input/output of the terrain solver (pillarflow.terrain.rasters)."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
import rasterio
from rasterio.crs import CRS
from rasterio.transform import from_origin

from pillarflow.errors import DataFormatError, ParameterError, PillarflowWarning
from pillarflow.terrain.rasters import (
    Grid,
    Raster,
    fill_nodata_as_zero,
    rasterize_polygons,
    read_raster,
    require_same_grid,
    resample_to,
    write_raster,
)


def _asc(path, values, *, x0=1000.0, y0=2000.0, cell=5.0, centre=False, nodata=-9999,
         header_case=str.lower):
    nr, nc = values.shape
    kx, ky = ("xllcenter", "yllcenter") if centre else ("xllcorner", "yllcorner")
    off = cell / 2 if centre else 0.0
    lines = [f"{header_case('ncols')} {nc}", f"{header_case('nrows')} {nr}",
             f"{kx} {x0 + off}", f"{ky} {y0 + off}", f"cellsize {cell}"]
    if nodata is not None:
        lines.append(f"NODATA_value {nodata}")
    body = "\n".join(" ".join(repr(float(v)) for v in row) for row in values)
    path.write_text("\n".join(lines) + "\n" + body + "\n")
    return path


def test_ascii_reader_is_exact_and_keeps_the_geometry(tmp_path):
    z = 1500.0 + np.arange(12, dtype=float).reshape(3, 4) * 0.123457
    p = _asc(tmp_path / "dem.asc", z)
    r = read_raster(p, "--dem")
    assert np.array_equal(r.values, z)  # float64, bit for bit (GDAL's AAIGrid: float32)
    assert r.grid == Grid(3, 4, 5.0, 1000.0, 2015.0, None)
    # rasterio's reading of the same file gives the same transform
    with rasterio.open(p) as src:
        assert tuple(src.transform)[:6] == tuple(r.grid.transform)[:6]


def test_xllcenter_header_is_half_a_cell_from_the_corner(tmp_path):
    z = np.ones((2, 3))
    a = read_raster(_asc(tmp_path / "a.asc", z, centre=True, header_case=str.upper))
    b = read_raster(_asc(tmp_path / "b.asc", z, centre=False))
    assert a.grid == b.grid


def test_nodata_becomes_nan(tmp_path):
    z = np.array([[1.0, -9999.0], [2.0, 3.0]])
    r = read_raster(_asc(tmp_path / "n.asc", z))
    assert r.nodata_count == 1 and np.isnan(r.values[0, 1])


@pytest.mark.parametrize("text, needle", [
    ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n", "3 values"),
    ("ncols 2\nnrows 2\nxllcorner 0\ncellsize 1\n1 2 3 4\n", "yllcorner"),
    ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 x 4\n", "not a number"),
])
def test_malformed_ascii_grids_are_refused(tmp_path, text, needle):
    p = tmp_path / "bad.asc"
    p.write_text(text)
    with pytest.raises(DataFormatError, match=needle):
        read_raster(p, "--dem")


def test_missing_file_named():
    with pytest.raises(DataFormatError, match="--dem.*no such file"):
        read_raster("/nonexistent/dem.asc", "--dem")


def test_geotiff_round_trip_keeps_crs_and_transform(tmp_path):
    crs = CRS.from_epsg(25833)
    grid = Grid(4, 5, 5.0, 41458.0, 6938342.0, crs.to_wkt())
    values = np.arange(20, dtype=float).reshape(4, 5)
    values[1, 1] = np.nan
    p = write_raster(tmp_path / "x.tif", values, grid)
    with rasterio.open(p) as src:
        assert src.crs == crs
        assert src.transform == from_origin(41458.0, 6938342.0, 5.0, 5.0)
        assert src.nodata == -9999.0
    back = read_raster(p)
    assert back.grid.shape == grid.shape and back.grid.transform == grid.transform
    assert CRS.from_wkt(back.grid.crs_wkt) == crs
    assert np.isnan(back.values[1, 1])
    np.testing.assert_array_equal(np.nan_to_num(back.values, nan=-1),
                                  np.nan_to_num(values, nan=-1))


def test_ascii_writer_round_trip_and_prj(tmp_path):
    crs = CRS.from_epsg(25833).to_wkt()
    grid = Grid(3, 2, 10.0, 0.0, 30.0, crs)
    values = np.array([[0.0, 1.25], [np.nan, 3.5e-3], [1e4, 2.0]])
    p = write_raster(tmp_path / "y.asc", values, grid)
    assert (tmp_path / "y.prj").is_file()
    back = read_raster(p)
    assert back.grid == grid
    np.testing.assert_allclose(np.nan_to_num(back.values, nan=-7),
                               np.nan_to_num(values, nan=-7), rtol=1e-7)
    # GDAL reads what we wrote, with the same geometry
    with rasterio.open(p) as src:
        assert src.transform == grid.transform
        assert src.nodata == -9999.0


def _raster(shape=(4, 5), cell=5.0, x0=0.0, y_north=20.0, crs=None, src="f"):
    return Raster(np.zeros(shape), Grid(*shape, cell, x0, y_north, crs), src)


@pytest.mark.parametrize("other, needle", [
    (_raster(cell=10.0), "cell size 10 m vs 5 m"),
    (_raster(shape=(4, 6)), "size 6 x 4 cells vs 5 x 4"),
    (_raster(x0=5.0), "lower-left corner"),
    (_raster(crs=CRS.from_epsg(32633).to_wkt()), "CRS EPSG:32633 vs EPSG:25833"),
])
def test_grid_mismatch_is_named(other, needle):
    ref = _raster(crs=CRS.from_epsg(25833).to_wkt())
    with pytest.raises(ParameterError, match=needle) as exc:
        require_same_grid(ref, other, "--dem", "--forest-nd-per-m")
    assert "--resample" in str(exc.value) and "--forest-nd-per-m" in str(exc.value)


def test_same_grid_passes_and_missing_crs_is_not_a_mismatch():
    ref = _raster(crs=CRS.from_epsg(25833).to_wkt())
    require_same_grid(ref, _raster(), "--dem", "--release")
    require_same_grid(ref, _raster(crs=CRS.from_epsg(25833).to_wkt()), "--dem", "--release")


def test_resample_of_a_linear_field_is_exact_bilinear():
    # a field linear in x and y is reproduced exactly by bilinear interpolation
    fine = Grid(8, 8, 5.0, 0.0, 40.0, None)
    coarse = Grid(4, 4, 10.0, 0.0, 40.0, None)
    xc, yc = np.meshgrid(coarse.x_centres_m(), coarse.y_centres_m())
    src = Raster(2.0 * xc + 3.0 * yc, coarse, "coarse")
    out = resample_to(src, fine)
    xf, yf = np.meshgrid(fine.x_centres_m(), fine.y_centres_m())
    inner = (slice(2, -2), slice(2, -2))  # cells between coarse centres
    np.testing.assert_allclose(out.values[inner], (2.0 * xf + 3.0 * yf)[inner], rtol=1e-9)


def test_forest_nodata_is_no_forest_and_said_once():
    r = Raster(np.array([[np.nan, 2.0], [np.nan, 1.0]]), Grid(2, 2, 1.0, 0, 2, None), "f")
    with pytest.warns(PillarflowWarning, match="2 NODATA cells") as rec:
        out = fill_nodata_as_zero(r, "--tree-diameter-cm")
    assert len(rec) == 1
    np.testing.assert_array_equal(out.values, [[0.0, 2.0], [0.0, 1.0]])


# --------------------------------------------------------------- polygons

GRID = Grid(10, 10, 10.0, 0.0, 100.0, None)   # x 0..100, y 0..100


def _rect(x0, y0, x1, y1):
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]


def _expected_rect(x0, y0, x1, y1):
    xc, yc = np.meshgrid(GRID.x_centres_m(), GRID.y_centres_m())
    return (xc > x0) & (xc < x1) & (yc > y0) & (yc < y1)


def test_geojson_polygon_release_burns_cells_whose_centre_is_inside(tmp_path):
    p = tmp_path / "rel.geojson"
    p.write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {},
         "geometry": {"type": "Polygon", "coordinates": [_rect(12, 31, 48, 69)]}}]}))
    h = rasterize_polygons(p, GRID, 1.5, "--release")
    np.testing.assert_array_equal(h, np.where(_expected_rect(12, 31, 48, 69), 1.5, 0.0))


def _write_shp(path, rings):
    """A polygon shapefile written from the ESRI specification (one record, one ring)."""
    pts = [p for ring in rings for p in ring]
    parts = np.cumsum([0] + [len(r) for r in rings[:-1]]).tolist()
    xs, ys = [p[0] for p in pts], [p[1] for p in pts]
    box = struct.pack("<4d", min(xs), min(ys), max(xs), max(ys))
    content = (struct.pack("<i", 5) + box + struct.pack("<2i", len(rings), len(pts))
               + struct.pack(f"<{len(parts)}i", *parts)
               + b"".join(struct.pack("<2d", *p) for p in pts))
    record = struct.pack(">2i", 1, len(content) // 2) + content
    length = (100 + len(record)) // 2
    header = (struct.pack(">7i", 9994, 0, 0, 0, 0, 0, length) + struct.pack("<2i", 1000, 5)
              + box + struct.pack("<4d", 0, 0, 0, 0))
    path.write_bytes(header + record)


def test_shapefile_polygon_release(tmp_path):
    p = tmp_path / "rel.shp"
    _write_shp(p, [_rect(21, 11, 79, 39)])
    h = rasterize_polygons(p, GRID, 2.0, "--release")
    np.testing.assert_array_equal(h, np.where(_expected_rect(21, 11, 79, 39), 2.0, 0.0))


def test_polygon_file_without_polygons_is_refused(tmp_path):
    p = tmp_path / "pts.geojson"
    p.write_text(json.dumps({"type": "Point", "coordinates": [1, 2]}))
    with pytest.raises(ParameterError, match="no polygon"):
        rasterize_polygons(p, GRID, 1.0, "--release")


def test_polygon_outside_the_terrain_is_named(tmp_path):
    p = tmp_path / "far.geojson"
    p.write_text(json.dumps({"type": "Polygon", "coordinates": [_rect(500, 500, 600, 600)]}))
    with pytest.raises(ParameterError, match="lies outside the terrain"):
        rasterize_polygons(p, GRID, 1.0, "--release")


def test_a_two_column_grid_with_nan_values_is_not_taken_for_header(tmp_path):
    p = tmp_path / "two.asc"
    p.write_text("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\nnan nan\n1 2\n")
    r = read_raster(p)
    assert r.nodata_count == 2 and r.values[1, 1] == 2.0
