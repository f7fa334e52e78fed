"""benchmarks/avaframe_compare.py --order 2 and benchmarks/avaframe_ip_diagnosis.py.

Without AvaFrame: the order is really passed through ``run_case`` (its rasters equal those
of ``run_terrain(order=2)`` called directly, and differ from order 1), a bad ``--grid-dx-m``
is refused with one line and exit 2, the diagnosis script skips cleanly, and the exact
Coulomb-limit mass centre the diagnosis relies on is met by the terrain solver.
"""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

BENCH = Path(__file__).resolve().parents[3] / "benchmarks"


def _load(name: str):
    sys.path.insert(0, str(BENCH))
    try:
        spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(BENCH))
    return mod


@pytest.fixture(scope="module")
def cmp():
    return _load("avaframe_compare")


@pytest.fixture(scope="module")
def diag():
    return _load("avaframe_ip_diagnosis")


def _small_plane(cmp, tmp_path):
    """A 30° plane of 40 x 12 cells of 5 m with a 1 m release of 3 x 4 cells."""
    from pillarflow.terrain.rasters import Grid, write_raster

    grid = Grid(nrows=12, ncols=40, cell_size_m=5.0, x_west_m=-2.5, y_north_m=57.5)
    xx, yy = np.meshgrid(grid.x_centres_m(), grid.y_centres_m())
    dem = write_raster(tmp_path / "dem.asc", 100.0 - math.tan(math.radians(30.0)) * xx, grid)
    rel = np.where((xx > 7.5) & (xx < 22.5) & (yy > 17.5) & (yy < 37.5), 1.0, 0.0)
    paths = {"release": write_raster(tmp_path / "rel.asc", rel, grid)}
    return dem, paths, grid, rel


def test_order_2_reaches_run_terrain_through_run_case(cmp, tmp_path, monkeypatch):
    from pillarflow.terrain import run_terrain
    from pillarflow.transient.friction import VoellmyFriction

    monkeypatch.setitem(cmp.T_END_S, "IP", 4.0)
    dem, paths, grid, rel = _small_plane(cmp, tmp_path)
    z, _ = cmp.read_grid(dem)
    o2 = cmp.run_pillarflow_case(tmp_path, "o2", dem, paths, "IP", None, 2)
    o1 = cmp.run_pillarflow_case(tmp_path, "o1", dem, paths, "IP", None, 1)
    direct = run_terrain(z, 5.0, rel, friction=VoellmyFriction(mu_coulomb=cmp.MU,
                         xi_m_s2=cmp.XI_M_S2), density_kg_m3=cmp.RHO_KG_M3, t_end_s=4.0,
                         ke_stop_fraction=0.01, progress=False, snapshot_every_s=None,
                         order=2)
    # the rasters are written rounded; compare at their precision
    np.testing.assert_allclose(o2["pft"], direct.peak_thickness_m, atol=1e-5)
    assert np.max(np.abs(o1["pft"] - o2["pft"])) > 1e-3
    from pillarflow.terrain import solver as terrain_solver

    assert not hasattr(terrain_solver.run_terrain, "keywords")  # the patch was undone


def test_bad_grid_dx_is_refused_with_one_line():
    res = subprocess.run([sys.executable, str(BENCH / "avaframe_compare.py"), "--stored",
                          "--grid-dx-m", "3"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "--grid-dx-m" in lines[0] and "3.0" in lines[0]


def test_diagnosis_skips_cleanly_without_avaframe(tmp_path):
    res = subprocess.run([sys.executable, str(BENCH / "avaframe_ip_diagnosis.py"),
                          "--avaframe-python", str(tmp_path / "no_python")],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0
    assert res.stdout == ""
    assert "skipped" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_coulomb_mass_centre_formula_and_solver(diag):
    """x_c(t) = x_c0 + ½ g (sin θ − μ cos θ) t² cos θ: the value at 10 s by hand, and the
    terrain solver (order 2, 5 m, Coulomb limit) within 1 % of the travel."""
    a = 9.81 * (0.5 - 0.155 * math.sqrt(3.0) / 2.0)
    assert diag.exact_mass_centre_x_m(0.0) == pytest.approx(72.5)
    assert diag.exact_mass_centre_x_m(10.0) == pytest.approx(72.5 + 50.0 * a * math.sqrt(3) / 2)
    run = diag.pillarflow_case(1e7, 6.0, 2, 5.0)
    travel = diag.exact_mass_centre_x_m(6.0) - 72.5
    assert run["released_mass_kg_t0_field"] == pytest.approx(
        200.0 * 210 * 25.0 / math.cos(math.radians(30.0)), rel=1e-12)
    assert abs(run["at_t"]["x_centre_m"] - diag.exact_mass_centre_x_m(6.0)) < 0.01 * travel
