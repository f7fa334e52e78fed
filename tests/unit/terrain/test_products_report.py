"""The maps and the self-contained HTML report of a terrain run."""

from __future__ import annotations

import re

import numpy as np

from pillarflow.terrain.maps import field_map, write_maps
from pillarflow.terrain.products import Path2D
from pillarflow.terrain.rasters import Grid
from pillarflow.terrain.report import write_report
from pillarflow.terrain.result import TerrainResult

GRID = Grid(20, 50, 10.0, 0.0, 100.0, None)


def _result(grid):
    x, y = np.meshgrid(grid.x_centres_m(), grid.y_centres_m())
    reach = (x < 250.0) & (np.abs(y) < 20.0)
    f = np.where(reach, 1.0, 0.0)
    z = np.zeros(grid.shape)
    t = np.linspace(0.0, 60.0, 7)
    snap = np.stack([f, f]).astype(np.float32)
    return TerrainResult(
        cell_size_m=grid.cell_size_m, density_kg_m3=300.0, peak_thickness_m=f,
        peak_speed_m_s=20 * f, peak_pressure_kPa=120 * f,
        travel_time_s=np.where(reach, x / 20.0, np.nan), final_thickness_m=0.5 * f,
        final_speed_m_s=z, time_s=t, kinetic_energy_J=np.ones(7), volume_m3=np.ones(7),
        volume_out_m3=np.zeros(7), volume_detrained_m3=np.zeros(7), energy_forest_J=1.0,
        energy_bed_J=3.0, broken_stems_mask=z > 0, detrained_thickness_m=z,
        released_volume_m3=1.0, mass_balance_rel_error=0.0, t_stop_s=60.0,
        stop_reason="kinetic_energy", n_steps=5, cell_updates=100, wall_s=0.5,
        cell_updates_per_s=200.0, snapshot_time_s=np.array([0.0, 60.0]),
        snapshot_thickness_m=snap, snapshot_speed_m_s=snap, elevation_m=1000.0 - 0.5 * x,
        cos_theta=np.full(grid.shape, 0.9))


def test_maps_and_report_are_self_contained(tmp_path):
    res = _result(GRID)
    path = Path2D(np.array([0.0, 500.0]), np.array([0.0, 0.0]), "line")
    forest = np.zeros(GRID.shape, bool)
    forest[:, 20:30] = True
    doc = {"runout_m": 245.0, "runout_x_m": 245.0, "runout_y_m": 0.0, "affected_area_m2": 4e4,
           "pressure_threshold_kPa": 1.0, "grid": {"ncols": 50, "nrows": 20,
                                                   "cell_size_m": 10.0}, "path_source": "line"}
    front = {"time_s": np.linspace(0, 60, 7), "front_s_m": np.linspace(0, 245, 7)}
    figs = write_maps(tmp_path, res, GRID, forest_mask=forest, path_xy=(path.x_m, path.y_m),
                      summary_doc=doc, front=front, path=path)
    for png in figs.values():
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = write_report(tmp_path / "report.html", summary_doc=doc, case_toml="demo = true\n",
                        figures=figs, files=list(figs.values()), notes=["a note"]).read_text()
    assert html.count("data:image/png;base64,") == len(figs)
    # nothing the page loads from elsewhere: no src/href other than embedded data
    assert not re.search(r"(src|href)=['\"](?!data:)", html)
    assert "40\u2009000" in html and "a note" in html and "demo = true" in html


def test_field_map_leaves_dry_cells_clear():
    v = np.zeros(GRID.shape)
    fig = field_map("peak_pressure_kPa", v, np.zeros(GRID.shape), GRID)
    assert len(fig.axes) == 1          # no colour bar when nothing was reached
