"""``pillarflow simulate terrain``: the contract of issue #13 (files, JSON keys, exit 2)."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from pillarflow.cli import main
from pillarflow.terrain.bundled import field_data_path
from pillarflow.terrain.rasters import Grid, read_raster, write_raster

JSON_KEYS = ("runout_m", "runout_elevation_m", "affected_area_m2", "max_speed_m_s",
             "max_thickness_m", "released_volume_m3", "mass_balance_rel_error", "t_stop_s",
             "wall_s", "cell_updates_per_s")
CONTRACT_FILES = [f"{n}.{e}" for n in ("peak_thickness_m", "peak_speed_m_s",
                                       "peak_pressure_kPa") for e in ("asc", "tif")]
NORWAY = field_data_path("norway_forest_20m")
DEMO = ["simulate", "terrain", "--demo", "--demo-cell-size-m", "20", "--t-end-s", "60"]


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    """One real run of the demo (coarse grid), shared by the tests that read its files."""
    out = tmp_path_factory.mktemp("demo") / "run"
    import io
    from contextlib import redirect_stderr, redirect_stdout

    so, se = io.StringIO(), io.StringIO()
    with redirect_stdout(so), redirect_stderr(se):
        code = main([*DEMO, "--out", str(out), "--json"])
    return code, so.getvalue(), se.getvalue(), out


def test_demo_runs_and_prints_one_json_document(demo_run):
    code, stdout, stderr, out = demo_run
    assert code == 0, stderr
    doc = json.loads(stdout)
    for key in JSON_KEYS:
        assert key in doc
    assert doc["runout_m"] > 0 and doc["affected_area_m2"] > 0
    assert doc["mass_balance_rel_error"] < 1e-10
    assert "terrain: t =" in stderr                     # progress on stderr


def test_demo_files_on_the_input_grid(demo_run):
    code, stdout, _, out = demo_run
    assert code == 0
    for name in [*CONTRACT_FILES, "travel_time_s.asc", "travel_time_s.tif", "terrain_run.nc",
                 "case.toml", "report.html", "map_peak_pressure_kPa.png",
                 "front_position.csv"]:
        assert (out / name).is_file(), name
    a = read_raster(out / "peak_pressure_kPa.asc")
    t = read_raster(out / "peak_pressure_kPa.tif")
    assert a.grid.shape == t.grid.shape == (20, 80) and a.grid.cell_size_m == 20.0
    np.testing.assert_allclose(a.values, t.values, rtol=1e-6)
    doc = json.loads(stdout)
    # the JSON's numbers are those of the rasters written
    assert doc["max_speed_m_s"] == pytest.approx(np.max(read_raster(
        out / "peak_speed_m_s.tif").values), rel=1e-6)
    assert doc["affected_area_m2"] == pytest.approx(np.count_nonzero(a.values > 1.0) * 400.0)
    html = (out / "report.html").read_text()
    assert "data:image/png;base64," in html and "runout" in html


def test_case_file_reruns_the_case(demo_run, tmp_path, capsys):
    code, stdout, _, out = demo_run
    assert code == 0
    again = tmp_path / "again"
    assert main(["simulate", "terrain", "--case", str(out / "case.toml"), "--out", str(again),
                 "--no-maps", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    first = json.loads(stdout)
    for key in ("runout_m", "affected_area_m2", "max_speed_m_s", "released_volume_m3"):
        assert doc[key] == first[key]
    assert (again / "case.toml").read_text() == (out / "case.toml").read_text()


def test_existing_nonempty_out_is_refused_and_kept(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main([*DEMO, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--force" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def _grid_files(tmp_path):
    g = Grid(12, 16, 10.0, 0.0, 120.0, None)
    x = g.x_centres_m()[None, :] + np.zeros(g.shape)
    dem = 300.0 - 0.6 * x
    rel = np.zeros(g.shape)
    rel[5:7, 2:4] = 1.0
    p = {"dem": write_raster(tmp_path / "dem.asc", dem, g),
         "rel": write_raster(tmp_path / "rel.asc", rel, g)}
    coarse = Grid(6, 8, 20.0, 0.0, 120.0, None)
    p["coarse"] = write_raster(tmp_path / "coarse.asc", np.full(coarse.shape, 500.0), coarse)
    holes = dem.copy()
    holes[3, 3] = np.nan
    p["holes"] = write_raster(tmp_path / "holes.asc", holes, g)
    p["zero"] = write_raster(tmp_path / "zero.asc", np.zeros(g.shape), g)
    neg = np.full(g.shape, 500.0)
    neg[0, 0] = -1.0
    p["neg"] = write_raster(tmp_path / "neg.asc", neg, g)
    p["cm"] = write_raster(tmp_path / "cm.asc", np.full(g.shape, 30.0), g)
    huge = dem.copy()
    huge[4, 5] = 1e308
    p["huge"] = write_raster(tmp_path / "huge.asc", huge, g)
    p["far"] = tmp_path / "far.geojson"
    p["far"].write_text(json.dumps({"type": "Polygon", "coordinates": [
        [[1e4, 1e4], [1e4 + 50, 1e4], [1e4 + 50, 1e4 + 50], [1e4, 1e4]]]}))
    return {k: str(v) for k, v in p.items()}


BAD = [
    (["--forest-stems-per-ha", "{coarse}", "--tree-diameter-m", "0.2"], "does not lie on the grid"),
    (["--forest-stems-per-ha", "{neg}", "--tree-diameter-m", "0.2"], "negative"),
    (["--forest-stems-per-ha", "500", "--tree-diameter-m", "{cm}"], "--tree-diameter-cm"),
    (["--friction", "voelmy"], "not a friction law"),
    (["--forest-drag", "nope"], "not a drag preset"),
    (["--friction", "mu_i", "--xi-m-s2", "100"], "not a parameter of --friction mu_i"),
    (["--flow-density-kg-m3", "-5"], "flow_density_kg_m3"),
    (["--mu", "-1"], "mu = -1"),
    (["--forest-nd-per-m", "0.02", "--breakage-modulus-of-rupture-pa", "4e7"], "diameters"),
    (["--friction", "coulomb", "--delta-deg", "95"], "delta_deg = 95"),
    # issue 22: accepted before, and ran to NaN, overflow or for ever with exit 0
    (["--friction", "coulomb", "--xi-raster", "{dem}"], "--xi-raster is not a parameter"),
    (["--flow-density-kg-m3", "1e308"], "flow_density_kg_m3 = 1e+308"),
    (["--release-thickness-m", "1e308"], "release_thickness_m"),
    (["--snapshot-every-s", "1e-9"], "snapshot_every_s"),
    (["--mu", "1e308"], "mu = 1e+308"),
    (["--xi-m-s2", "1e-308"], "xi_m_s2 = 1e-308"),
    (["--forest-nd-per-m", "1e308"], "n D reaches"),
    (["--dem", "{huge}"], "beyond 100000 m"),
]


@pytest.mark.parametrize("extra, needle", BAD)
def test_bad_inputs_one_line_exit_2_nothing_written(tmp_path, capsys, extra, needle):
    f = _grid_files(tmp_path)
    out = tmp_path / "out"
    args = ["simulate", "terrain", "--dem", f["dem"], "--release", f["rel"], "--out", str(out)]
    assert main([*args, *[a.format(**f) for a in extra]]) == 2
    err = capsys.readouterr().err
    assert needle in err, err
    assert len(err.strip().splitlines()) == 1, err
    assert not out.exists()


@pytest.mark.parametrize("dem, release, needle", [
    ("holes", "rel", "NODATA/NaN"),
    ("dem", "zero", "releases nothing"),
    ("dem", "far", "lies outside the terrain"),
    ("dem", "coarse", "does not lie on the grid"),
])
def test_bad_terrain_and_release(tmp_path, capsys, dem, release, needle):
    f = _grid_files(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    args = ["simulate", "terrain", "--dem", f[dem], "--release", f[release], "--out", str(out),
            "--force", "--release-thickness-m", "1"]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1, err
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]   # nothing lost or added


def test_unwritable_output_directory(tmp_path, capsys):
    f = _grid_files(tmp_path)
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    for out in (blocker, blocker / "sub", "/proc/pillarflow-terrain-test"):
        assert main(["simulate", "terrain", "--dem", f["dem"], "--release", f["rel"],
                     "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert "--out" in err and len(err.strip().splitlines()) == 1, err
    assert blocker.read_text() == "x"
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        for out in (ro, ro / "sub"):
            assert main(["simulate", "terrain", "--dem", f["dem"], "--release", f["rel"],
                         "--out", str(out)]) == 2
            assert "read-only" in capsys.readouterr().err
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


def test_missing_out_and_missing_inputs(capsys):
    assert main(["simulate", "terrain", "--demo"]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["simulate", "terrain", "--out", "/tmp/never-made-pf"]) == 2
    assert "--dem is required" in capsys.readouterr().err
    assert not os.path.exists("/tmp/never-made-pf")


def test_bundled_norway_case_runs(tmp_path, capsys):
    out = tmp_path / "no"
    args = ["simulate", "terrain", "--dem", str(NORWAY / "dem.asc"),
            "--release", str(NORWAY / "release.asc"),
            "--forest-stems-per-ha", str(NORWAY / "stems_per_ha.asc"),
            "--tree-diameter-cm", str(NORWAY / "diameter_cm.asc"),
            "--forest-drag", "paper", "--friction", "voellmy", "--mu", "0.155",
            "--xi-m-s2", "4000", "--flow-density-kg-m3", "200", "--t-end-s", "30",
            "--out", str(out), "--json", "--no-maps"]
    assert main(args) == 0
    cap = capsys.readouterr()
    doc = json.loads(cap.out)
    assert "NODATA cells read as no forest" in cap.err      # said, on one line
    assert doc["energy_forest_J"] > 0 and doc["forest_cells"] > 0
    tif = read_raster(out / "peak_thickness_m.tif")
    dem = read_raster(NORWAY / "dem.asc")
    assert tif.grid.transform == dem.grid.transform
    from rasterio.crs import CRS

    assert CRS.from_wkt(tif.grid.crs_wkt) == CRS.from_epsg(25833)
    case = (out / "case.toml").read_text()
    assert 'friction = "voellmy"' in case and "xi_m_s2 = 4000.0" in case


def test_resume_after_an_interruption_gives_the_same_result(tmp_path, capsys, monkeypatch):
    import pillarflow.terrain.solver as solver

    full = tmp_path / "full"
    assert main([*DEMO, "--out", str(full), "--no-maps", "--json"]) == 0
    ref = json.loads(capsys.readouterr().out)
    real = solver.run_terrain

    def interrupted(*a, **kw):
        def progress(t_s, t_end_s, ke):
            if t_s > 25.3:      # between snapshots (every 10 s): the schedule matters
                raise KeyboardInterrupt
        return real(*a, **{**kw, "progress": progress})

    part = tmp_path / "part"
    monkeypatch.setattr(solver, "run_terrain", interrupted)
    assert main([*DEMO, "--out", str(part), "--no-maps"]) == 130
    assert (part / "checkpoint.npz").is_file() and (part / "case.toml").is_file()
    monkeypatch.setattr(solver, "run_terrain", real)
    capsys.readouterr()
    assert main(["simulate", "terrain", "--resume", "--out", str(part), "--no-maps",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("runout_m", "affected_area_m2", "max_speed_m_s", "t_stop_s"):
        assert doc[key] == ref[key]
    np.testing.assert_array_equal(read_raster(part / "peak_pressure_kPa.asc").values,
                                  read_raster(full / "peak_pressure_kPa.asc").values)
    assert not (part / "checkpoint.npz").exists()
    # the NetCDF too: the snapshot schedule is the killed run's, restored from the
    # checkpoint (it was recomputed from the last snapshot's time: 23 of 81 times differed)
    import xarray as xr

    with xr.open_dataset(part / "terrain_run.nc") as a, \
            xr.open_dataset(full / "terrain_run.nc") as b:
        assert a.sizes == b.sizes
        for name in a.data_vars:
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
        for name in a.coords:
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_resume_of_a_finished_run_needs_force(demo_run, capsys):
    code, _, _, out = demo_run
    assert code == 0
    before = (out / "peak_pressure_kPa.asc").read_text()
    assert main(["simulate", "terrain", "--resume", "--out", str(out), "--no-maps"]) == 2
    err = capsys.readouterr().err
    assert "no checkpoint" in err and "--force" in err and len(err.strip().splitlines()) == 1
    assert (out / "peak_pressure_kPa.asc").read_text() == before


def test_nodata_frame_of_the_dem_is_outside_the_domain(tmp_path, capsys):
    f = _grid_files(tmp_path)
    dem = read_raster(f["dem"])
    v = dem.values.copy()
    v[:, -2:] = np.nan                    # the eastern (downhill) edge is NODATA
    clipped = write_raster(tmp_path / "clipped.asc", v, dem.grid)
    out = tmp_path / "o"
    base = ["simulate", "terrain", "--dem", str(clipped), "--release", f["rel"],
            "--t-end-s", "40", "--out", str(out), "--json", "--no-maps"]
    assert main(base) == 2                    # NaN in the terrain: an error by default
    assert "--dem-nodata-outside" in capsys.readouterr().err and not out.exists()
    assert main([*base, "--dem-nodata-outside"]) == 0
    cap = capsys.readouterr()
    assert "24 NODATA cells outside the domain" in cap.err
    peak = read_raster(out / "peak_thickness_m.asc")
    assert np.all(np.isnan(peak.values[:, -2:])) and np.all(np.isfinite(peak.values[:, :-2]))
    doc = json.loads(cap.out)
    assert doc["mass_balance_rel_error"] < 1e-10


@pytest.mark.parametrize("forest", [
    ["--forest-mask", "{mask}", "--stems-per-ha", "800", "--tree-diameter-m", "0.25"],
    ["--forest-nd-per-m", "0.02"],
    ["--forest-stems-per-m2", "0.08", "--tree-diameter-cm", "25"],
])
def test_forest_inputs_and_a_polygon_release(tmp_path, capsys, forest):
    f = _grid_files(tmp_path)
    g = read_raster(f["dem"]).grid
    mask = np.zeros(g.shape)
    mask[:, 8:12] = 1.0
    f["mask"] = str(write_raster(tmp_path / "mask.asc", mask, g))
    poly = tmp_path / "rel.geojson"
    poly.write_text(json.dumps({"type": "Feature", "properties": {}, "geometry": {
        "type": "Polygon", "coordinates": [[[10, 40], [40, 40], [40, 70], [10, 70], [10, 40]]]}}))
    out = tmp_path / "o"
    assert main(["simulate", "terrain", "--dem", f["dem"], "--release", str(poly),
                 "--release-thickness-m", "1.5", *[a.format(**f) for a in forest],
                 "--t-end-s", "20", "--out", str(out), "--json", "--no-maps"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["forest_cells"] > 0
    # three by three cells of 10 m, 1.5 m thick, on a 31° slope (A_bed = dx²/cos θ)
    cos = 1.0 / math.sqrt(1.0 + 0.6**2)
    assert doc["released_volume_m3"] == pytest.approx(9 * 100.0 * 1.5 / cos, rel=1e-9)


def test_order_two_from_the_command_line_and_the_case_file(demo_run, tmp_path, capsys):
    """--order 2 reaches the solver (another result than order 1, mass still to round-off),
    is recorded in case.toml and re-runs from it; a third order is refused."""
    code, stdout, _, out = demo_run
    assert code == 0 and "order = 1" in (out / "case.toml").read_text()
    two = tmp_path / "two"
    assert main([*DEMO, "--order", "2", "--out", str(two), "--no-maps", "--json"]) == 0
    doc2 = json.loads(capsys.readouterr().out)
    doc1 = json.loads(stdout)
    assert doc2["max_speed_m_s"] != doc1["max_speed_m_s"]
    assert abs(doc2["mass_balance_rel_error"]) < 1e-12
    assert "order = 2" in (two / "case.toml").read_text()
    again = tmp_path / "again"
    assert main(["simulate", "terrain", "--case", str(two / "case.toml"), "--out", str(again),
                 "--no-maps", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["max_speed_m_s"] == doc2["max_speed_m_s"]
    with pytest.raises(SystemExit) as exc:  # an argparse refusal: one line, exit 2
        main([*DEMO, "--order", "3", "--out", str(tmp_path / "three")])
    assert exc.value.code == 2 and not (tmp_path / "three").exists()
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


@pytest.mark.parametrize("line, needle", [
    ('dem_nodata_outside = "false"', "dem_nodata_outside = 'false' is text"),
    ('demo = "yes"', "demo = 'yes' is text"),
    ('flow_density_kg_m3 = "200"', "flow_density_kg_m3 = '200' is text"),
    ("dem = 3", "dem = 3 is a number"),
    ("order = 2.0", "order = 2.0 is a number; order must be an integer"),
    ("g_m_s2 = 1e-300", "g_m_s2 = 1e-300 is out of range"),
    ("g_m_s2 = 1e300", "g_m_s2 = 1e+300 is out of range"),
    ("snapshot_every_s = 1e-9", "snapshot_every_s"),
    ('[friction_params]\nmu = "0.155"', "friction_params.mu = '0.155' is text"),
    ("[friction_params]\nmu = true", "friction_params.mu = True is a boolean"),
])
def test_case_file_types_and_ranges_are_strict(tmp_path, capsys, line, needle):
    f = _grid_files(tmp_path)
    case = tmp_path / "case.toml"
    head = "" if line.startswith(("dem =", "demo")) else (
        f"dem = {json.dumps(f['dem'])}\nrelease = {json.dumps(f['rel'])}\n")
    case.write_text(head + line + "\n")
    out = tmp_path / "out"
    assert main(["simulate", "terrain", "--case", str(case), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


# --- issue 22: --force replaces only the files the run writes ------------------------------

def test_force_never_writes_through_a_link_over_an_input_or_into_another_run(tmp_path, capsys):
    f = _grid_files(tmp_path)
    args = ["simulate", "terrain", "--dem", f["dem"], "--release", f["rel"], "--force",
            "--no-maps"]
    target = tmp_path / "target"
    target.mkdir()
    (target / "peak_pressure_kPa.asc").write_text("mine")
    link = tmp_path / "link"
    link.symlink_to(target)
    assert main([*args, "--out", str(link)]) == 2
    err = capsys.readouterr().err
    assert "symbolic link" in err and len(err.strip().splitlines()) == 1
    assert (target / "peak_pressure_kPa.asc").read_text() == "mine"
    # an input that is a file the run writes
    out = tmp_path / "out"
    out.mkdir()
    rel = out / "final_thickness_m.asc"
    rel.write_bytes(open(f["rel"], "rb").read())
    before = rel.read_bytes()
    assert main(["simulate", "terrain", "--dem", f["dem"], "--release", str(rel), "--force",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "a file the run writes" in err and rel.read_bytes() == before
    # a directory named like an output: refused before the work, nothing written
    (out / "summary.json").mkdir()
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "summary.json" in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in out.iterdir()) == ["final_thickness_m.asc", "summary.json"]
    # another kind of run
    rep = tmp_path / "rep"
    rep.mkdir()
    (rep / "pillarflow_reproduce.json").write_text("{}")
    assert main([*args, "--out", str(rep)]) == 2
    assert "pillarflow reproduce" in capsys.readouterr().err
    assert sorted(p.name for p in rep.iterdir()) == ["pillarflow_reproduce.json"]


def test_design_map_refusals_before_work(tmp_path, capsys):
    f = _grid_files(tmp_path)
    base = ["design", "map", "--dem", f["dem"], "--forest-stems-per-ha", "500",
            "--tree-diameter-m", "0.3", "--target-ratio", "0.667"]
    for extra, needle in ((["--h-m", "1e-308"], "--h-m = 1e-308"),
                          (["--h-m", "1e308"], "--h-m = 1e+308"),
                          (["--h-m", "1", "--beta", "0"], "--beta = 0")):
        assert main([*base, *extra, "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert needle in err and len(err.strip().splitlines()) == 1, err
    one = tmp_path / "one.asc"
    one.write_text("ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 10\n"
                   "NODATA_value -9999\n100\n")
    assert main(["design", "map", "--dem", str(one), "--forest-stems-per-ha", "500",
                 "--tree-diameter-m", "0.3", "--target-ratio", "0.667", "--h-m", "1",
                 "--out", str(tmp_path / "o")]) == 2
    assert "2 x 2" in capsys.readouterr().err
    # --force over its own DEM inside --out: refused, the DEM kept
    out = tmp_path / "dm"
    out.mkdir()
    dem = out / "slope_deg.asc"
    dem.write_bytes(open(f["dem"], "rb").read())
    before = dem.read_bytes()
    assert main(["design", "map", "--dem", str(dem), "--forest-stems-per-ha", "500",
                 "--tree-diameter-m", "0.3", "--target-ratio", "0.667", "--h-m", "1",
                 "--out", str(out), "--force", "--no-maps"]) == 2
    assert "a file the run writes" in capsys.readouterr().err and dem.read_bytes() == before


def _ascii(path, header, values="1 2 3 4"):
    path.write_text(header + values + "\n")
    return str(path)


@pytest.mark.parametrize("header, needle", [
    ("ncols 2\nnrows 2\nxllcorner nan\nyllcorner 0\ncellsize 10\n", "xllcorner = nan"),
    ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 10\ncellsize 20\n", "twice"),
    ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner 0\n", "lacks 'cellsize' or 'dx'"),
    ("ncols 2\nnrows 2\nxllcorner 0\nyllcorner inf\ncellsize 10\n", "yllcorner = inf"),
])
def test_esri_headers_refused_naming_the_cause(tmp_path, capsys, header, needle):
    f = _grid_files(tmp_path)
    bad = _ascii(tmp_path / "bad.asc", header)
    assert main(["simulate", "terrain", "--dem", bad, "--release", f["rel"], "--out",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1, err


def test_two_band_geotiff_and_directory_and_fifo_dem_refused(tmp_path, capsys):
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import from_origin

    f = _grid_files(tmp_path)
    tif = tmp_path / "two.tif"
    with rasterio.open(tif, "w", driver="GTiff", height=12, width=16, count=2,
                       dtype="float64", transform=from_origin(0, 120, 10, 10)) as dst:
        dst.write(np.ones((2, 12, 16)))
    d = tmp_path / "adir.asc"
    d.mkdir()
    fifo = tmp_path / "pipe.asc"
    os.mkfifo(fifo)
    for path, needle in ((tif, "2 bands"), (d, "a directory"), (fifo, "FIFO")):
        assert main(["simulate", "terrain", "--dem", str(path), "--release", f["rel"],
                     "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert needle in err and len(err.strip().splitlines()) == 1, err
