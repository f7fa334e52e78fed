"""``design map``'s summary and figure as a reader sees them (issue 21): the areas add up,
the cells outside θ1 < θ < θ2 are explained in a legend, the rasters carry their units."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pillarflow.terrain.design_map import design_map, write_design_map
from pillarflow.terrain.rasters import Grid

GRID = Grid(12, 30, 10.0, 0.0, 120.0, "EPSG:25833")


def _terrain():
    """Slopes 15° -> 45° from east to west along x, a forest on the middle third."""
    x = GRID.x_centres_m()
    theta = np.radians(np.linspace(45.0, 15.0, GRID.ncols))
    dz = np.tan(theta) * GRID.cell_size_m
    z = np.cumsum(dz[::-1])[::-1][None, :] + np.zeros(GRID.shape)
    n = np.where((x > 100) & (x < 200), 0.5, 0.0)[None, :] + np.zeros(GRID.shape)
    return z, n, np.where(n > 0, 0.25, 0.0)


def test_areas_partition_the_map_and_the_forest():
    z, n, d = _terrain()
    s = design_map(z, GRID, n, d, h_m=1.0, target_ratio=0.5).summary()
    assert s["below_theta1_area_m2"] > 0 and s["above_theta2_area_m2"] > 0
    assert s["area_m2"] == pytest.approx(GRID.nrows * GRID.ncols * 100.0)
    assert s["area_m2"] == pytest.approx(s["below_theta1_area_m2"] + s["steady_area_m2"]
                                         + s["above_theta2_area_m2"])
    assert s["steady_area_m2"] == pytest.approx(s["meets_target_area_m2"]
                                                + s["short_of_target_area_m2"])
    assert s["forest_area_m2"] == pytest.approx(
        s["forest_below_theta1_area_m2"] + s["forest_meets_target_area_m2"]
        + s["short_of_target_forest_area_m2"] + s["forest_above_theta2_area_m2"])
    assert "area_m2 = below_theta1_area_m2 + steady_area_m2" in s["area_partition"]


def test_summary_text_adds_up():
    z, n, d = _terrain()
    dm = design_map(z, GRID, n, d, h_m=1.0, target_ratio=0.5)
    text = dm.summary_text()
    s = dm.summary()
    # every "total = a + b + ..." clause of the text sums within the printed rounding
    import re

    for clause in text.split(";"):
        nums = [float(v) for v in re.findall(r"([\d.]+(?:e-?\d+)?) km²", clause)]
        if len(nums) >= 3 and "=" in clause:
            assert sum(nums[1:]) == pytest.approx(nums[0], rel=0.02, abs=2e-4), clause
    assert "flows stop without forest" in text and "forest cannot hold" in text
    assert f"{s['area_m2'] / 1e6:.3g} km²" in text


def test_figure_legend_explains_the_cells_outside_the_steady_range(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    import matplotlib.figure

    z, n, d = _terrain()
    dm = design_map(z, GRID, n, d, h_m=1.0, target_ratio=0.5)
    saved = {}
    orig = matplotlib.figure.Figure.savefig

    def grab(self, *a, **k):
        saved["fig"] = self
        return orig(self, *a, **k)

    matplotlib.figure.Figure.savefig = grab
    try:
        files = write_design_map(tmp_path, dm, z)
    finally:
        matplotlib.figure.Figure.savefig = orig
    fig = saved["fig"]
    texts = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert "θ < θ1 = 22.2°: flows stop without forest" in texts
    assert "θ > θ2 = 36.6°: no steady flow, forest cannot hold" in texts
    assert "forest" in texts and "meets Q/Q0 ≤ 0.5" in texts
    for ax in fig.axes[:2]:
        assert ax.get_xlabel() == "easting x (m), EPSG:25833"
    assert (tmp_path / "design_map.png") in files
    units = {"slope_deg": "degree", "flux_ratio": "1", "required_stems_per_ha": "ha-1",
             "deficit_stems_per_ha": "ha-1"}
    for name, unit in units.items():
        with rasterio.open(tmp_path / f"{name}.tif") as src:
            assert src.units == (unit,) and src.descriptions[0], name
    assert math.isfinite(dm.summary()["area_m2"])
