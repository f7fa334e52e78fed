"""End to end: a terrain ensemble on the demo case; a Saltelli ensemble's Sobol' indices."""

import json

import numpy as np
import pytest

from pillarflow.cli import main
from pillarflow.ensemble import run_ensemble


def test_terrain_ensemble_on_the_demo_case(tmp_path, capsys):
    pytest.importorskip("pillarflow.terrain.solver")
    case = tmp_path / "case.toml"
    case.write_text("demo = true\ndemo_cell_size_m = 40.0\nt_end_s = 150.0\n")
    out = tmp_path / "ens"
    status = main(["ensemble", "--scenario", "terrain", "--case", str(case), "--vary",
                   "mu=0.14:0.2", "--vary", "forest_scale=0:2", "--members", "5",
                   "--workers", "0", "--seed", "3", "--out", str(out), "--json",
                   "--no-report"])
    cap = capsys.readouterr()
    assert status == 0, cap.err
    doc = json.loads(cap.out)
    assert doc["members_done"] == 5 and doc["members_failed"] == 0, doc["failures"]
    r = doc["runout_m"]
    assert 0 < r["p05"] <= r["p50"] <= r["p95"]
    tif = doc["probability_pressure_gt_1kPa_tif"]
    assert tif.endswith("probability_pressure_gt_1kPa.tif")
    assert doc["probability_pressure_gt_1kPa_asc"].endswith(".asc")
    import rasterio

    with rasterio.open(tif) as src:
        p = src.read(1)
    assert np.allclose(p * 5, np.round(p * 5), atol=1e-5)  # counts over 5 members
    assert p.max() == 1.0  # the release area is reached by every member
    areas = np.loadtxt(out / "affected_area_m2_cdf.csv", delimiter=",", skiprows=1)[:, 0]
    assert np.mean(areas) == pytest.approx(p.sum() * 40.0**2, rel=1e-6)  # E[area] = Σ p ΔA


def test_sensitivity_of_the_steady_flux():
    # Q̃ at fixed θ, h depends on h/d strongly and not at all on lambda (a stopping-law
    # parameter the steady flux does not use): its indices must say so
    res = run_ensemble("steady", members=256, seed=1, vary=["h_over_d=5:20", "lambda=1:2"],
                       sensitivity=True, workers=0, progress=None)
    assert res.members == 256 * 4
    s = res.sensitivity["outputs"]["Q_tilde"]
    assert s["ST"]["h_over_d"] > 0.95 and abs(s["ST"]["lambda"]) < 1e-12
    assert s["S1"]["h_over_d"] == pytest.approx(s["ST"]["h_over_d"], abs=0.05)


def test_member_without_changes_is_the_cases_own_run(tmp_path):
    """Issue 22/23: a member is the case's run (order 2, corridor, g, cfl, ...), bitwise."""
    pytest.importorskip("pillarflow.terrain.solver")
    from pillarflow.ensemble.terrain_member import TerrainScenario
    from pillarflow.terrain.case import read_case
    from pillarflow.terrain.pipeline import run_case

    case_file = tmp_path / "case.toml"
    case_file.write_text("demo = true\ndemo_cell_size_m = 40.0\nt_end_s = 60.0\norder = 2\n"
                         "path_half_width_m = 60.0\ng_m_s2 = 5.0\ncfl = 0.4\n"
                         "pressure_threshold_kPa = 2.0\nsnapshot_every_s = 7.0\n")
    run = run_case(read_case(case_file), tmp_path / "run", progress=None, maps=False)
    scen = TerrainScenario.from_case(case_file)
    member = scen.run({})
    # the case's own numbers reached the solver (they were dropped: first order, g = 9.81)
    assert run.result.parameters["order"] == 2 and run.result.parameters["g_m_s2"] == 5.0
    for name in ("peak_pressure_kPa", "peak_thickness_m"):
        np.testing.assert_array_equal(member.fields[name],
                                      np.asarray(getattr(run.result, name), np.float32))
    for key in ("runout_m", "affected_area_m2", "max_speed_m_s", "t_stop_s",
                "deposit_volume_m3", "mass_balance_rel_error"):
        assert member.scalars[key] == run.summary[key], key
    # a member's change does change the run (the comparison can fail)
    other = scen.run({"mu": 0.3})
    assert not np.array_equal(other.fields["peak_pressure_kPa"],
                              member.fields["peak_pressure_kPa"])


def test_member_is_the_cases_run_with_rasters_forest_breakage_detrainment_outside(tmp_path):
    """The same with μ/ξ rasters, a forest with breakage and detrainment, and a DEM whose
    NODATA frame is outside the domain (masked the same way in both)."""
    pytest.importorskip("pillarflow.terrain.solver")
    from pillarflow.ensemble.terrain_member import TerrainScenario
    from pillarflow.terrain.case import read_case
    from pillarflow.terrain.demo import demo_forest, demo_inputs
    from pillarflow.terrain.pipeline import run_case
    from pillarflow.terrain.rasters import write_raster

    dem, rel = demo_inputs(40.0)
    z = dem.values.copy()
    z[:, -1] = np.nan                                   # the outlet column: outside
    write_raster(tmp_path / "dem.asc", z, dem.grid)
    write_raster(tmp_path / "rel.asc", rel.values, rel.grid)
    n, d = demo_forest(dem.grid)
    write_raster(tmp_path / "n.asc", n * 1e4, dem.grid)
    write_raster(tmp_path / "d.asc", d, dem.grid)
    ramp = np.linspace(0.14, 0.22, z.shape[1])[None, :] + np.zeros(z.shape)
    write_raster(tmp_path / "mu.asc", ramp, dem.grid)
    write_raster(tmp_path / "xi.asc", np.full(z.shape, 2500.0), dem.grid)
    case_file = tmp_path / "case.toml"
    case_file.write_text(
        'dem = "dem.asc"\nrelease = "rel.asc"\ndem_nodata_outside = true\n'
        'forest_stems_per_ha = "n.asc"\ntree_diameter_m = "d.asc"\n'
        'mu_raster = "mu.asc"\nxi_raster = "xi.asc"\nt_end_s = 60.0\n'
        "breakage_modulus_of_rupture_pa = 2e6\ndetrainment_k_pa = 2.0\n")
    run = run_case(read_case(case_file), tmp_path / "run", progress=None, maps=False)
    member = TerrainScenario.from_case(case_file).run({})
    for name in ("peak_pressure_kPa", "peak_thickness_m"):
        np.testing.assert_array_equal(member.fields[name],
                                      np.asarray(getattr(run.result, name), np.float32))
    assert np.all(run.result.peak_thickness_m[:, -1] == 0)      # masked in both
    for key in ("runout_m", "affected_area_m2", "max_speed_m_s", "t_stop_s",
                "deposit_volume_m3"):
        assert member.scalars[key] == run.summary[key], key
