"""The ensemble report's figures as an engineer reads them (issue 21): names for people,
p05 and p95 told apart, log-axis labels that do not overlap, labelled histograms, and
probability maps on the terrain with plain (no offset) coordinates."""

from __future__ import annotations

import types

import numpy as np
import pytest
from matplotlib.colors import to_rgb

from pillarflow.ensemble.members import FieldGrid
from pillarflow.ensemble.outputs import distributions_fig, probability_fig
from pillarflow.ensemble.report import convergence_figure, history_figure, inputs_figure
from pillarflow.terrain.rasters import Grid
from pillarflow.viz.labels import label, probability_title


@pytest.mark.parametrize(("name", "text"), [
    ("runout_m", "Runout (m)"), ("affected_area_m2", "Affected area (m²)"),
    ("max_pressure_kPa", "Max pressure (kPa)"), ("xi_m_s2", "Voellmy ξ (m/s²)"),
    ("area_pressure_gt_30kPa_m2", "Area with pressure > 30 kPa (m²)"),
    ("some_length_m", "Some length (m)"), ("friction_angle_deg", "Friction angle (°)"),
])
def test_names_for_people(name, text):
    assert label(name) == text


def test_probability_titles():
    assert probability_title("pressure_gt_1kPa") == "P(peak pressure > 1 kPa)"
    assert probability_title("thickness_gt_50cm") == "P(peak thickness > 50 cm)"


def _overlap(boxes):
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            if boxes[i].overlaps(boxes[j]):
                return True
    return False


def test_convergence_quantiles_apart_labelled_and_ticks_clear():
    rng = np.random.default_rng(0)
    result = types.SimpleNamespace(values={"runout_m": list(900 + 50 * rng.standard_normal(500)),
                                           "affected_area_m2": list(1.4e5 + 1e4 * rng.random(500))})
    fig = convergence_figure(result, ["runout_m", "affected_area_m2"])
    fig.canvas.draw()
    ax = fig.axes[0]
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    assert {"p05", "p50", "p95"} <= set(lines)
    c05, c95 = (np.array(to_rgb(lines[q].get_color())) for q in ("p05", "p95"))
    assert np.linalg.norm(c05 - c95) > 0.3
    assert lines["p05"].get_linestyle() != lines["p95"].get_linestyle()
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {"p05", "p50", "p95", "mean ± 2 s.e."} <= set(legend)
    assert ax.get_title() == "Runout (m)" and fig.axes[1].get_title() == "Affected area (m²)"
    for a in fig.axes:
        assert a.get_xlabel() == "members N"
        assert a.yaxis.get_offset_text().get_text() == ""
        shown = [t for t in a.get_xticklabels(which="both")
                 if t.get_text() and t.get_visible()]
        assert len(shown) >= 2
        boxes = [t.get_window_extent() for t in shown]
        assert not _overlap(boxes), [t.get_text() for t in shown]


def test_history_ticks_clear_and_names():
    hist = [{"n": n, "expected_area_pressure_gt_1kPa_m2": 1e5 + n,
             "max_change_pressure_gt_1kPa": 0.1 / n, "max_se_pressure_gt_1kPa": 0.5 / n**0.5}
            for n in range(2, 400, 7)]
    fig = history_figure(hist)
    fig.canvas.draw()
    for a in fig.axes:
        shown = [t for t in a.get_xticklabels(which="both") if t.get_text()]
        assert not _overlap([t.get_window_extent() for t in shown])
    assert "P(peak pressure > 1 kPa)" in [t.get_text() for t in
                                          fig.axes[0].get_legend().get_texts()]


def test_inputs_and_distributions_have_axis_labels():
    rng = np.random.default_rng(1)
    fig = inputs_figure({"release_scale": rng.random(50), "forest_scale": rng.random(50)})
    for a in fig.axes:
        assert a.get_xlabel() and a.get_ylabel() == "members"
    assert fig.axes[0].get_xlabel() == "Release scale"
    fig = distributions_fig({"runout_m": list(900 + rng.random(50)),
                             "max_pressure_kPa": list(300 + rng.random(50)),
                             "affected_area_m2": list(6e4 + 5e4 * rng.random(50))})
    fig.canvas.draw()
    for a in fig.axes:
        shown = [t for t in a.get_xticklabels() if t.get_text()]
        assert not _overlap([t.get_window_extent() for t in shown]), [t.get_text()
                                                                      for t in shown]
        assert a.get_xlabel() in ("Runout (m)", "Max pressure (kPa)", "Affected area (m²)")
        assert a.get_ylabel() in ("members", "empirical CDF")
        assert a.xaxis.get_offset_text().get_text() == ""   # 900.2, not +9e2 offsets


def test_probability_maps_on_the_terrain_plain_axes():
    g = Grid(20, 30, 10.0, 500000.0, 6800200.0, "EPSG:25833")
    fg = FieldGrid(nx=30, ny=20, x0_m=500000.0, y0_m=6800200.0, dx_m=10.0, dy_m=-10.0,
                   crs="EPSG:25833")
    x, _ = np.meshgrid(g.x_centres_m(), g.y_centres_m())
    p = np.clip((500200.0 - x) / 200.0, 0, 1)
    forest = (x > 500100) & (x < 500150)
    bg = {"elevation_m": 1000.0 - 0.3 * (x - 500000.0), "grid": g, "forest_mask": forest,
          "path_xy": (np.array([500000.0, 500300.0]), np.array([6800100.0, 6800100.0]))}
    fig = probability_fig({"pressure_gt_1kPa": p, "pressure_gt_30kPa": p ** 2}, fg, bg)
    fig.canvas.draw()
    maps = [a for a in fig.axes if a.get_title().startswith("P(")]
    assert [a.get_title() for a in maps] == ["P(peak pressure > 1 kPa)",
                                            "P(peak pressure > 30 kPa)"]
    for a in maps:
        assert len(a.images) >= 2                        # hillshade under the map
        assert "EPSG:25833" in a.get_xlabel()
        assert a.xaxis.get_offset_text().get_text() == ""
        assert a.yaxis.get_offset_text().get_text() == ""
        assert {"scale_bar", "north_arrow"} <= {c.get_gid() for c in a.get_children()}
        assert any(ln.get_label() == "path" for ln in a.get_lines())
    legend = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert "forest" in legend and "path" in legend
    # without a background (the steady and lab scenarios): still plain axes
    fig = probability_fig({"h_gt_1d": p}, fg)
    fig.canvas.draw()
    a = fig.axes[0]
    assert a.xaxis.get_offset_text().get_text() == "" and a.get_xlabel() == "x (m)"


def test_probability_geotiff_carries_description_and_unit(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    from pillarflow.ensemble.outputs import write_raster

    fg = FieldGrid(nx=4, ny=3, x0_m=0.0, y0_m=30.0, dx_m=10.0, dy_m=-10.0, crs="EPSG:25833")
    p = write_raster(tmp_path / "p.tif", np.full((3, 4), 0.5), fg,
                     description="P(peak_pressure_kPa > 1)", units="1")
    with rasterio.open(p) as src:
        assert src.descriptions == ("P(peak_pressure_kPa > 1)",)
        assert src.units == ("1",) and src.tags(1)["units"] == "1"
    a = write_raster(tmp_path / "p.asc", np.full((3, 4), 0.5), fg, description="x", units="1")
    assert a.exists()                      # ASCII grids: written, the metadata has no place
