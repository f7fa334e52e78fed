"""Terrain cases: forest inputs, checks of bad inputs, the TOML case file, bundled data."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from pillarflow.errors import DataFormatError, ParameterError, PillarflowWarning
from pillarflow.terrain.bundled import block_mean, field_data_path
from pillarflow.terrain.case import TerrainCase, read_case
from pillarflow.terrain.rasters import Grid, read_raster, write_raster

GRID = Grid(6, 8, 5.0, 100.0, 530.0, None)


def _write(tmp_path, name, values, grid=GRID):
    return str(write_raster(tmp_path / name, np.asarray(values, float), grid))


@pytest.fixture
def files(tmp_path):
    x = np.arange(GRID.ncols)[None, :] * 1.0
    dem = 500.0 - 3.0 * x + np.zeros(GRID.shape)
    rel = np.zeros(GRID.shape)
    rel[2:4, 1:3] = 1.2
    return {"dem": _write(tmp_path, "dem.asc", dem), "release": _write(tmp_path, "rel.asc", rel),
            "tmp": tmp_path}


def test_stems_per_ha_and_diameter_cm_give_nd(files, tmp_path):
    n_ha = np.full(GRID.shape, 800.0)
    d_cm = np.full(GRID.shape, 25.0)
    d_cm[0, :] = np.nan   # NODATA: no forest there
    case = TerrainCase(dem=files["dem"], release=files["release"],
                       forest_stems_per_ha=_write(tmp_path, "n.asc", n_ha),
                       tree_diameter_cm=_write(tmp_path, "d.asc", d_cm))
    with pytest.warns(PillarflowWarning, match="8 NODATA cells read as no forest"):
        inputs = case.load()
    nd = inputs.forest.nd_per_m
    # 800 stems/ha = 0.08 stems/m², D = 0.25 m: nD = 0.02 1/m (hand computation)
    np.testing.assert_allclose(nd[1:], 0.02, rtol=1e-12)
    np.testing.assert_array_equal(nd[0], 0.0)
    np.testing.assert_allclose(inputs.forest.stems_per_m2, 0.08)


def test_numbers_instead_of_rasters_and_per_m2(files):
    case = TerrainCase(dem=files["dem"], release=files["release"], forest_stems_per_m2="0.05",
                       tree_diameter_m=0.3)
    np.testing.assert_allclose(case.load().forest.nd_per_m, 0.015, rtol=1e-12)


def test_nd_directly(files):
    case = TerrainCase(dem=files["dem"], release=files["release"], forest_nd_per_m=0.03)
    np.testing.assert_allclose(case.load().forest_nd_per_m, 0.03)


def test_forest_mask_with_stems_and_diameter(files, tmp_path):
    mask = np.zeros(GRID.shape)
    mask[:, 4:] = 1
    case = TerrainCase(dem=files["dem"], release=files["release"],
                       forest_mask=_write(tmp_path, "m.asc", mask), stems_per_ha=1000.0,
                       tree_diameter_m=0.2)
    nd = case.load().forest.nd_per_m
    np.testing.assert_allclose(nd, np.where(mask > 0, 0.1 * 0.2, 0.0), rtol=1e-12)


def test_mask_with_values_other_than_0_1_is_refused(files, tmp_path):
    case = TerrainCase(dem=files["dem"], release=files["release"],
                       forest_mask=_write(tmp_path, "m.asc", np.full(GRID.shape, 0.5)),
                       stems_per_ha=1000.0, tree_diameter_m=0.2)
    with pytest.raises(ParameterError, match="other than 0 and 1"):
        case.load()


def test_diameter_in_cm_under_the_m_flag_is_refused_with_the_hint(files, tmp_path):
    case = TerrainCase(dem=files["dem"], release=files["release"], forest_stems_per_ha=800.0,
                       tree_diameter_m=_write(tmp_path, "d.asc", np.full(GRID.shape, 25.0)))
    with pytest.raises(ParameterError, match="look like centimetres: use --tree-diameter-cm"):
        case.load()


def test_diameter_in_m_under_the_cm_flag_is_refused_with_the_hint(files, tmp_path):
    case = TerrainCase(dem=files["dem"], release=files["release"], forest_stems_per_ha=800.0,
                       tree_diameter_cm=_write(tmp_path, "d.asc", np.full(GRID.shape, 0.25)))
    with pytest.raises(ParameterError, match="look like metres: use --tree-diameter-m"):
        case.load()


def test_negative_density_is_refused(files, tmp_path):
    n = np.full(GRID.shape, 500.0)
    n[3, 3] = -10.0
    case = TerrainCase(dem=files["dem"], release=files["release"],
                       forest_stems_per_ha=_write(tmp_path, "n.asc", n), tree_diameter_m=0.2)
    with pytest.raises(ParameterError, match="negative values.*-10"):
        case.load()


@pytest.mark.parametrize("kw, needle", [
    ({"forest_stems_per_ha": 800.0}, "needs --tree-diameter-m or --tree-diameter-cm"),
    ({"tree_diameter_m": 0.2}, "needs --forest-stems-per-ha"),
    ({"forest_nd_per_m": 0.02, "forest_stems_per_ha": 20.0}, "alone"),
    ({"forest_mask": "m.asc"}, "needs --stems-per-ha"),
    ({"forest_stems_per_ha": 800.0, "forest_stems_per_m2": 0.08, "tree_diameter_m": 0.2},
     "one of"),
])
def test_conflicting_forest_inputs(files, kw, needle):
    with pytest.raises(ParameterError, match=needle):
        TerrainCase(dem=files["dem"], release=files["release"], **kw).check()


def test_nan_in_the_terrain_is_refused(files, tmp_path):
    dem = read_raster(files["dem"]).values
    dem[2, 5] = np.nan
    case = TerrainCase(dem=_write(tmp_path, "holes.asc", dem), release=files["release"])
    with pytest.raises(ParameterError, match="NODATA/NaN cells inside the domain.*row 2, col"):
        case.load()


def test_empty_release_is_refused(files, tmp_path):
    case = TerrainCase(dem=files["dem"], release=_write(tmp_path, "z.asc", np.zeros(GRID.shape)))
    with pytest.raises(ParameterError, match="releases nothing"):
        case.load()


def test_release_on_another_grid_is_refused_unless_resampled(files, tmp_path):
    other = Grid(6, 8, 5.0, 140.0, 530.0, None)   # shifted by 8 cells: no overlap
    rel = np.ones(other.shape)
    case = TerrainCase(dem=files["dem"], release=_write(tmp_path, "r2.asc", rel, other))
    with pytest.raises(ParameterError, match="does not lie on the grid of --dem"):
        case.load()
    # resampled, the release lies outside the terrain: nothing is released
    with pytest.raises(ParameterError, match="releases nothing"):
        TerrainCase(dem=files["dem"], release=case.release, resample="nearest").load()


def test_release_raster_thickness_override(files):
    case = TerrainCase(dem=files["dem"], release=files["release"], release_thickness_m=2.0)
    h = case.load().release_thickness_m
    assert set(np.unique(h)) == {0.0, 2.0} and np.count_nonzero(h) == 4


def test_case_file_round_trip(files, tmp_path):
    case = TerrainCase(dem=files["dem"], release=files["release"], forest_stems_per_ha=800.0,
                       tree_diameter_cm="25", friction="voellmy",
                       friction_params={"mu": 0.2, "xi_m_s2": 1500.0}, t_end_s=123.5,
                       detrainment_k_pa=5000.0)
    path = tmp_path / "case.toml"
    path.write_text(case.to_toml())
    back = read_case(path)
    assert back == case.with_absolute_paths()
    np.testing.assert_array_equal(back.load().forest.nd_per_m, case.load().forest.nd_per_m)


def test_case_file_relative_paths_and_unknown_keys(files, tmp_path):
    (tmp_path / "c.toml").write_text('dem = "dem.asc"\nrelease = "rel.asc"\n')
    assert read_case(tmp_path / "c.toml").dem == str((tmp_path / "dem.asc").resolve())
    (tmp_path / "bad.toml").write_text('dem = "dem.asc"\nfrictoin = "mu_i"\n')
    with pytest.raises(DataFormatError, match="unknown keys frictoin"):
        read_case(tmp_path / "bad.toml")


def test_demo_case_loads_with_its_forest():
    inputs = TerrainCase(demo=True).load()
    assert inputs.elevation_m.shape == (40, 160)
    assert inputs.forest is not None and inputs.forest.mask.any()
    assert inputs.release_thickness_m.max() == 1.0


# --------------------------------------------------------------- bundled data

def test_block_mean_by_hand():
    v = np.array([[1.0, 2.0, np.nan, np.nan], [3.0, 4.0, np.nan, 8.0]])
    np.testing.assert_array_equal(block_mean(v, 2), [[2.5, 8.0]])
    np.testing.assert_array_equal(block_mean(v, 2, nodata_as_zero=True), [[2.5, 2.0]])


def test_bundled_norway_data_reads_with_its_quirks():
    d = field_data_path("norway_forest_20m")
    dem = read_raster(d / "dem.asc")
    assert dem.grid.shape == (85, 85) and dem.grid.cell_size_m == 20.0
    assert "25833" in dem.grid.crs_wkt or "UTM zone 33N" in dem.grid.crs_wkt
    diam = read_raster(d / "diameter_cm.asc")
    assert diam.nodata_count > 0                      # NODATA outside the forest, as given
    assert 5 < np.nanmedian(diam.values) < 60          # centimetres
    case = TerrainCase(dem=str(d / "dem.asc"), release=str(d / "release.asc"),
                       forest_stems_per_ha=str(d / "stems_per_ha.asc"),
                       tree_diameter_cm=str(d / "diameter_cm.asc"))
    with pytest.warns(PillarflowWarning, match="NODATA cells read as no forest"):
        inputs = case.load()
    nd_file = read_raster(d / "nd_per_m.asc").values
    forest = inputs.forest.nd_per_m > 0
    # the product of the block means agrees with the block mean of n D (source README:
    # "consistent with the two above") within the covariance inside a block
    ratio = np.median(inputs.forest.nd_per_m[forest] / np.maximum(nd_file[forest], 1e-9))
    assert 0.8 < ratio < 1.25
    # the diameter raster in cm is refused under the metre flag
    with pytest.raises(ParameterError, match="centimetres"):
        TerrainCase(dem=case.dem, release=case.release, forest_stems_per_ha=800.0,
                    tree_diameter_m=case.tree_diameter_cm).load()


def test_nd_with_a_diameter_for_breakage(files):
    case = TerrainCase(dem=files["dem"], release=files["release"], forest_nd_per_m=0.02,
                       tree_diameter_cm="30")
    f = case.load().forest
    np.testing.assert_allclose(f.nd_per_m, 0.02)
    np.testing.assert_allclose(f.diameter_m, 0.3)
    assert f.stems_per_m2 is None


def test_friction_rasters_nodata_takes_the_law_value_negative_refused(files, tmp_path):
    mu = np.full(GRID.shape, 0.2)
    mu[0, 0] = np.nan
    inputs = TerrainCase(dem=files["dem"], release=files["release"],
                         mu_raster=_write(tmp_path, "mu.asc", mu)).load()
    assert np.isnan(inputs.mu[0, 0]) and inputs.mu[1, 1] == 0.2
    mu[1, 1] = -0.1
    with pytest.raises(ParameterError, match="--mu-raster.*out of range"):
        TerrainCase(dem=files["dem"], release=files["release"],
                    mu_raster=_write(tmp_path, "mu2.asc", mu)).load()


def test_nodata_reaching_the_edge_is_outside_the_domain(files, tmp_path):
    dem = read_raster(files["dem"]).values
    dem[0, :3] = np.nan          # a clipped corner, connected to the edge
    dem[1, 0] = np.nan
    plain = TerrainCase(dem=_write(tmp_path, "clip.asc", dem), release=files["release"])
    with pytest.raises(ParameterError, match="--dem-nodata-outside"):
        plain.load()                              # by default every NODATA is an error
    case = replace(plain, dem_nodata_outside=True)
    inputs = case.load()
    assert inputs.outside_mask.sum() == 4
    assert any("4 NODATA cells outside the domain" in n for n in inputs.notes)
    # filled with the nearest valid elevation: (0, 0) and (1, 0) take (1, 1)'s or (2, 0)'s
    assert np.all(np.isfinite(inputs.elevation_m))
    assert inputs.elevation_m[0, 2] == dem[1, 2]
    assert inputs.elevation_m[1, 0] in (dem[1, 1], dem[2, 0])
    # a release on the NODATA part is refused
    rel = read_raster(files["release"]).values
    rel[0, 1] = 1.0
    with pytest.raises(ParameterError, match="release"):
        replace(case, release=_write(tmp_path, "r.asc", rel)).load()


def test_zero_elevation_wedge_is_said_and_dem_nodata_reads_it_as_outside(files, tmp_path):
    dem = read_raster(files["dem"]).values
    dem[:, 0] = 0.0                              # a wedge of zeros along the western edge
    path = _write(tmp_path, "wedge.asc", dem)
    plain = TerrainCase(dem=path, release=files["release"]).load()
    assert plain.outside_mask is None and plain.elevation_m[0, 0] == 0.0
    assert any("6 cells of elevation 0 reach the grid's edge" in n for n in plain.notes)
    cut = TerrainCase(dem=path, release=files["release"], dem_nodata=0.0,
                      dem_nodata_outside=True).load()
    assert cut.outside_mask[:, 0].all() and cut.outside_mask.sum() == 6
    np.testing.assert_array_equal(cut.elevation_m[:, 0], dem[:, 1])   # nearest valid cell


SHARED = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "field"


@pytest.mark.skipif(not SHARED.is_dir(), reason="the source rasters (shared/data/field) absent")
def test_bundled_files_keep_the_source_release_volume_and_forest():
    src = read_raster(SHARED / "iseesnow_idealized" / "release1HSField5m.asc").values
    mine = read_raster(field_data_path("iseesnow_25m", "release.asc")).values
    # block means keep the volume: Σ h dx² over the cropped source = Σ h (5 dx)² coarse
    assert mine.sum() * 25.0**2 == pytest.approx(src[:300, :1000].sum() * 5.0**2, rel=1e-6)
    nd = read_raster(SHARED / "norway_forest" / "nD.asc").values[6:346, 6:346]
    nd_mine = read_raster(field_data_path("norway_forest_20m", "nd_per_m.asc")).values
    assert nd_mine.mean() == pytest.approx(nd.mean(), abs=1e-4)   # written to 4 decimals
