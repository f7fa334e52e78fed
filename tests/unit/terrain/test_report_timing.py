"""The terrain summary and report give the solver's wall time and the compilation apart
(issue 21: "wall-clock time of the time loop" read 14.0 s cold and 8.6 s warm)."""

from __future__ import annotations

import dataclasses

import numpy as np

from pillarflow.terrain.products import Path2D, summary
from pillarflow.terrain.rasters import Grid
from pillarflow.terrain.report import write_report
from pillarflow.terrain.result import TerrainResult

GRID = Grid(20, 50, 10.0, 0.0, 100.0, None)


def _result() -> TerrainResult:
    x, y = np.meshgrid(GRID.x_centres_m(), GRID.y_centres_m())
    f = np.where((x < 250.0) & (np.abs(y) < 20.0), 1.0, 0.0)
    z = np.zeros(GRID.shape)
    t = np.linspace(0.0, 60.0, 7)
    return TerrainResult(
        cell_size_m=10.0, density_kg_m3=300.0, peak_thickness_m=f, peak_speed_m_s=20 * f,
        peak_pressure_kPa=120 * f, travel_time_s=np.where(f > 0, x / 20.0, np.nan),
        final_thickness_m=0.5 * f, final_speed_m_s=z, time_s=t,
        kinetic_energy_J=np.ones(7), volume_m3=np.ones(7), volume_out_m3=np.zeros(7),
        volume_detrained_m3=np.zeros(7), energy_forest_J=1.0, energy_bed_J=3.0,
        broken_stems_mask=z > 0, detrained_thickness_m=z, released_volume_m3=1.0,
        mass_balance_rel_error=0.0, t_stop_s=60.0, stop_reason="kinetic_energy", n_steps=5,
        cell_updates=100, wall_s=0.5, cell_updates_per_s=200.0,
        snapshot_time_s=np.array([0.0]), snapshot_thickness_m=np.stack([f]).astype("f4"),
        snapshot_speed_m_s=np.stack([f]).astype("f4"), elevation_m=1000.0 - 0.5 * x,
        cos_theta=np.full(GRID.shape, 0.9))


def test_compile_time_reported_apart_from_the_solver_wall(tmp_path):
    res = dataclasses.replace(_result(), compile_s=37.25)
    path = Path2D(np.array([0.0, 500.0]), np.array([0.0, 0.0]), "line")
    doc = summary(res, GRID, path)
    assert doc["wall_s"] == 0.5 and doc["compile_s"] == 37.25
    html = write_report(tmp_path / "report.html", summary_doc=doc, case_toml="",
                        figures={}, files=[], notes=[]).read_text()
    assert "compilation excluded" in html
    row = html[html.index("compiling the numba kernels"):]
    assert "37.25" in row[:300]
