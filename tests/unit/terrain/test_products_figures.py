"""Terrain maps and products an engineer reads (issue #21): what each figure must show.

Checked on the figure objects (legend entries, axis labels, artists, colours) and on the
files (GeoTIFF band description and unit read back through rasterio), plus the front
position against the runout on a small synthetic result and on a real (coarse) demo run.
"""

from __future__ import annotations

import io
import json
from contextlib import redirect_stderr, redirect_stdout

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from pillarflow.terrain.maps import field_map, front_figure
from pillarflow.terrain.products import Path2D, front_position, runout, runout_cells
from pillarflow.terrain.rasters import Grid, write_raster

GRID = Grid(20, 50, 10.0, 0.0, 100.0, None)
PATH = Path2D(np.array([0.0, 500.0]), np.array([0.0, 0.0]), "line")


def _xy(grid=GRID):
    return np.meshgrid(grid.x_centres_m(), grid.y_centres_m())


def test_front_ignores_thin_film_below_the_runout_threshold():
    x, y = _xy()
    # a flow at 10 m/s that reaches 300 m with pressure, and a thin film that runs on to
    # 450 m below the 1 kPa threshold (0.2 kPa): the case of the 1490 -> 1860 m jump
    tt = np.where(x < 450.0, x / 10.0, np.nan)
    ppr = np.where(x < 300.0, 50.0, np.where(x < 450.0, 0.2, 0.0))
    z = 1000.0 - 0.5 * x
    ro = runout(ppr, z, GRID, PATH)["runout_m"]
    assert ro == pytest.approx(295.0)               # last cell centre above 1 kPa
    t = np.linspace(0.0, 60.0, 121)
    counted = runout_cells(ppr, GRID, PATH, 1.0)
    s = front_position(tt, GRID, PATH, t, counted)
    assert np.nanmax(s) == pytest.approx(ro)        # ends on the runout, never beyond
    assert np.all(np.diff(s[np.isfinite(s)]) >= 0)  # and never goes back
    # the old definition (every reached cell) passes the runout by the film's 150 m
    assert np.nanmax(front_position(tt, GRID, PATH, t)) == pytest.approx(445.0)


def test_front_uses_the_runout_corridor():
    x, y = _xy()
    tt = np.where(x < 400.0, x / 10.0, np.nan)
    # pressure far off the path (|y| > 60 m) beyond 300 m: outside a 30 m corridor
    ppr = np.where((x < 300.0) | (np.abs(y) > 60.0), 50.0, 0.0) * np.isfinite(tt)
    z = np.zeros(GRID.shape)
    ro = runout(ppr, z, GRID, PATH, 1.0, half_width_m=30.0)["runout_m"]
    s = front_position(tt, GRID, PATH, np.array([100.0]),
                       runout_cells(ppr, GRID, PATH, 1.0, half_width_m=30.0))
    assert ro == pytest.approx(295.0) and s[0] == pytest.approx(ro)


def _labels(fig):
    texts = []
    for leg in fig.legends + [ax.get_legend() for ax in fig.axes if ax.get_legend()]:
        texts += [t.get_text() for t in leg.get_texts()]
    return texts


def test_pressure_map_legend_furniture_and_contrasting_low_end():
    x, y = _xy()
    ppr = np.where(x < 300.0, np.clip(400.0 - x, 0.5, None), 0.0)  # 0.5 .. 400 kPa
    forest = (x > 150.0) & (x < 250.0)
    release = x < 30.0
    fig = field_map("peak_pressure_kPa", ppr, 1000.0 - 0.5 * x, GRID, forest_mask=forest,
                    path_xy=(PATH.x_m, PATH.y_m), runout_xy=(295.0, 0.0),
                    affected_mask=ppr > 1.0, release_mask=release, threshold_kPa=1.0)
    fig.canvas.draw()
    labels = _labels(fig)
    for want in ("path", "forest", "release", "runout (1 kPa)", "peak pressure > 1 kPa"):
        assert want in labels, labels
    ax = fig.axes[0]
    assert ax.get_xlabel() == "easting x (m), local coordinates (no CRS)"
    assert ax.get_ylabel() == "northing y (m)"
    assert ax.xaxis.get_offset_text().get_text() == ""
    assert ax.yaxis.get_offset_text().get_text() == ""
    gids = {a.get_gid() for a in ax.get_children()}
    assert {"scale_bar", "north_arrow"} <= gids
    # the flow layer: cells at or below the threshold clear, the lowest class a saturated
    # colour far from the grey hillshade and from the forest's green
    im = [a for a in ax.images if np.ma.isMaskedArray(a.get_array())][-1]
    arr = im.get_array()
    assert arr.mask[ppr <= 1.0].all() and not arr.mask[ppr > 1.0].any()
    low = np.array(im.cmap(0)[:3])
    assert low.max() - low.min() > 0.3                       # not a grey
    assert np.linalg.norm(low - np.array(to_rgb("#1b5e20"))) > 0.3
    # the colour bar's classes start at the threshold
    cb_ticks = fig.axes[1].get_yticks()
    assert cb_ticks[0] == pytest.approx(1.0)


def test_travel_time_map_shows_the_release():
    x, _ = _xy()
    tt = np.where(x < 300.0, np.maximum(x - 30.0, 0.0) / 10.0, np.nan)   # t = 0 for x < 30
    fig = field_map("travel_time_s", tt, np.zeros(GRID.shape), GRID,
                    release_mask=np.isfinite(tt) & (tt <= 0))
    im = [a for a in fig.axes[0].images if np.ma.isMaskedArray(a.get_array())][-1]
    assert not im.get_array().mask[x < 30.0].any()            # release drawn (t = 0)
    assert im.get_array().mask[x >= 300.0].all()


def test_map_names_the_crs():
    g = Grid(20, 50, 10.0, 500000.0, 6800000.0, "EPSG:25833")
    fig = field_map("peak_speed_m_s", np.ones(g.shape), np.zeros(g.shape), g)
    fig.canvas.draw()
    ax = fig.axes[0]
    assert "EPSG:25833" in ax.get_xlabel()
    assert ax.xaxis.get_offset_text().get_text() == ""
    # plain tick labels (6 800 000, not 1e6 offsets)
    assert any("6800" in t.get_text() for t in ax.get_yticklabels())


def test_front_figure_keys_and_units():
    fig = front_figure(np.array([0.0, 10.0]), np.array([10.0, 100.0]), 100.0, 1.0)
    assert _labels(fig) == ["front (cells reached, peak pressure > 1 kPa)",
                            "runout (1 kPa) = 100 m"]
    assert fig.axes[0].get_xlabel() == "time t (s)"


def test_geotiff_band_description_and_unit(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    g = Grid(4, 5, 10.0, 0.0, 40.0, "EPSG:25833")
    p = write_raster(tmp_path / "p.tif", np.ones(g.shape), g,
                     description="peak pressure rho |u|^2", units="kPa")
    with rasterio.open(p) as src:
        assert src.descriptions == ("peak pressure rho |u|^2",)
        assert src.units == ("kPa",)
        assert src.tags(1)["units"] == "kPa"


@pytest.fixture(scope="module")
def demo_out(tmp_path_factory):
    from pillarflow.cli import main

    out = tmp_path_factory.mktemp("demo_fig") / "run"
    so, se = io.StringIO(), io.StringIO()
    with redirect_stdout(so), redirect_stderr(se):
        code = main(["simulate", "terrain", "--demo", "--demo-cell-size-m", "20",
                     "--out", str(out), "--json"])
    assert code == 0, se.getvalue()
    return out, json.loads(so.getvalue())


def test_demo_front_never_passes_the_runout(demo_out):
    out, doc = demo_out
    rows = np.genfromtxt(out / "front_position.csv", delimiter=",", names=True)
    s = rows["front_s_m"][np.isfinite(rows["front_s_m"])]
    ro = doc["runout_m"]
    assert s.max() <= ro * (1 + 1e-5)                 # the CSV holds 6 digits
    assert s[-1] == pytest.approx(ro, abs=doc["grid"]["cell_size_m"])


def test_demo_geotiffs_carry_description_and_unit(demo_out):
    rasterio = pytest.importorskip("rasterio")
    out, _ = demo_out
    want = {"peak_thickness_m": "m", "peak_speed_m_s": "m s-1", "peak_pressure_kPa": "kPa",
            "travel_time_s": "s", "final_thickness_m": "m"}
    for name, unit in want.items():
        with rasterio.open(out / f"{name}.tif") as src:
            assert src.descriptions[0], name
            assert src.units == (unit,), name
            assert src.tags(1).get("units") == unit, name
