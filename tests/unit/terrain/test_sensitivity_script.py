"""benchmarks/terrain_sensitivity.py: the refined Norwegian inputs and the table's arithmetic.

The runs themselves are a benchmark (minutes); here: the refinement keeps the released
volume and the stem count of the 20 m inputs exactly and the terrain within its own range,
and the table's changes are against the finest grid of the same order.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from pillarflow.terrain.bundled import field_data_path
from pillarflow.terrain.rasters import read_raster

SCRIPT = Path(__file__).resolve().parents[3] / "benchmarks" / "terrain_sensitivity.py"


@pytest.fixture(scope="module")
def sens():
    spec = importlib.util.spec_from_file_location("terrain_sensitivity", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _total(path: Path) -> float:
    r = read_raster(path)
    return float(np.nansum(r.values) * r.grid.cell_area_m2)


def test_refined_inputs_keep_volume_stems_and_terrain(sens, tmp_path):
    base = field_data_path("norway_forest_20m")
    fine = sens.refine_norway(2, tmp_path)
    for key, name in (("release", "release.asc"), ("stems", "stems_per_ha.asc")):
        assert _total(fine[key]) == pytest.approx(_total(base / name), rel=1e-6)
    z20 = read_raster(base / "dem.asc")
    z10 = read_raster(fine["dem"])
    assert z10.grid.cell_size_m == 10.0 and z10.grid.shape == (170, 170)
    assert (z10.grid.x_west_m, z10.grid.y_north_m) == (z20.grid.x_west_m, z20.grid.y_north_m)
    assert np.isfinite(z10.values).all()
    assert z10.values.min() >= z20.values.min() - 1e-6
    assert z10.values.max() <= z20.values.max() + 1e-6
    # bilinear by hand: the south-east 10 m cell of the 20 m cell (i, j) lies a quarter
    # cell from its centre towards (i+1, j+1): weights 9, 3, 3, 1 over 16
    z = z20.values
    want = (9 * z[:-1, :-1] + 3 * z[1:, :-1] + 3 * z[:-1, 1:] + z[1:, 1:]) / 16.0
    got = z10.values[1:-1:2, 1:-1:2]
    np.testing.assert_allclose(got[1:-1, 1:-1], want[1:-1, 1:-1], atol=1e-3)


def test_table_changes_against_the_finest_grid_of_the_same_order(sens):
    def row(dx, order, ro, area):
        return {"case": "c", "cell_size_m": dx, "order": order, "runout_m": ro,
                "affected_area_m2": area, "max_pressure_kPa": 1.0, "max_speed_m_s": 1.0,
                "n_steps": 1, "wall_s": 0.1}

    md = sens.markdown([row(10, 1, 900.0, 2e4), row(10, 2, 990.0, 3e4), row(5, 1, 1000.0, 1e4),
                        row(5, 2, 1000.0, 3e4)])
    lines = md.splitlines()
    assert "| c | 10 | 1 | 900 | -10.0 % | 2.0 | +100.0 % |" in lines[2]
    assert "| c | 10 | 2 | 990 | -1.0 % | 3.0 | +0.0 % |" in lines[3]
    assert "| +0.0 % |" in lines[4]
