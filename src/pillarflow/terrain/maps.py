"""PNG maps of a terrain run: hillshade, contours, forest outline, path and peak fields.

Each function takes arrays and a :class:`~pillarflow.terrain.rasters.Grid` and returns a
matplotlib Figure (Agg, no display); :func:`write_maps` saves the set as PNG. The hillshade
is matplotlib's :class:`~matplotlib.colors.LightSource` (sun from the north-west, 45°
above the horizon, the cartographic convention); contours every 10, 20, 50 or 100 m so
that about 15–30 lines cross the map.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .rasters import Grid

FIELDS = {
    "peak_thickness_m": ("peak thickness h [m]", "Blues"),
    "peak_speed_m_s": ("peak speed |u| [m/s]", "viridis"),
    "peak_pressure_kPa": ("peak pressure ρ|u|² [kPa]", "inferno_r"),
    "travel_time_s": ("travel time [s]", "plasma"),
}


def _extent(grid: Grid) -> list[float]:
    x0, y0 = grid.x_south_west_m
    return [x0, x0 + grid.ncols * grid.cell_size_m, y0, grid.y_north_m]


def _contour_step(z: np.ndarray) -> float:
    span = float(np.nanmax(z) - np.nanmin(z))
    for step in (10.0, 20.0, 50.0, 100.0, 200.0):
        if span / step <= 30:
            return step
    return 500.0


def base_map(ax: Any, elevation_m: np.ndarray, grid: Grid, *, forest_mask: np.ndarray | None
             = None, path_xy: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """Hillshade, contours, the forest's outline and the path on ``ax``."""
    from matplotlib.colors import LightSource

    z = np.asarray(elevation_m, float)
    ls = LightSource(azdeg=315, altdeg=45)
    shade = ls.hillshade(z, vert_exag=1.0, dx=grid.cell_size_m, dy=grid.cell_size_m)
    ext = _extent(grid)
    ax.imshow(shade, cmap="gray", extent=ext, origin="upper", vmin=0, vmax=1)
    x = grid.x_centres_m()
    y = grid.y_centres_m()
    step = _contour_step(z)
    levels = np.arange(np.floor(z.min() / step) * step, z.max() + step, step)
    if len(levels) > 1:
        cs = ax.contour(x, y, z, levels=levels, colors="0.35", linewidths=0.5)
        ax.clabel(cs, levels=levels[::5], fontsize=6, fmt="%g")
    if forest_mask is not None and np.any(forest_mask):
        fm = np.asarray(forest_mask, float)
        ax.contourf(x, y, fm, levels=[0.5, 1.5], colors=["#2e7d32"], alpha=0.25)
        ax.contour(x, y, fm, levels=[0.5], colors=["#1b5e20"], linewidths=1.0)
    if path_xy is not None:
        ax.plot(path_xy[0], path_xy[1], color="#d32f2f", lw=1.0, ls="--", label="path")
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.ticklabel_format(useOffset=False, style="plain")


def field_map(name: str, values: np.ndarray, elevation_m: np.ndarray, grid: Grid, *,
              forest_mask: np.ndarray | None = None,
              path_xy: tuple[np.ndarray, np.ndarray] | None = None,
              runout_xy: tuple[float, float] | None = None, title: str = "",
              broken_mask: np.ndarray | None = None) -> Any:
    """One field over the base map (cells where it is 0 or NaN are left clear); cells whose
    stems broke are hatched."""
    from matplotlib.figure import Figure

    label, cmap = FIELDS.get(name, (name, "viridis"))
    aspect = grid.nrows / grid.ncols
    fig = Figure(figsize=(8.0, float(np.clip(6.2 * aspect + 1.3, 3.0, 8.0))), dpi=110)
    ax = fig.add_subplot()
    base_map(ax, elevation_m, grid, forest_mask=forest_mask, path_xy=path_xy)
    v = np.asarray(values, float)
    shown = np.ma.masked_where(~np.isfinite(v) | (v <= 0), v)
    if shown.count():
        im = ax.imshow(shown, cmap=cmap, extent=_extent(grid), origin="upper", alpha=0.85,
                       interpolation="nearest")
        fig.colorbar(im, ax=ax, label=label, shrink=0.9, fraction=0.04, pad=0.02)
    if broken_mask is not None and np.any(broken_mask):
        ax.contourf(grid.x_centres_m(), grid.y_centres_m(), np.asarray(broken_mask, float),
                    levels=[0.5, 1.5], colors="none", hatches=["xxx"])
        ax.contour(grid.x_centres_m(), grid.y_centres_m(), np.asarray(broken_mask, float),
                   levels=[0.5], colors=["#6d4c41"], linewidths=0.8)
    if runout_xy is not None and None not in runout_xy:
        ax.plot(*runout_xy, marker="x", color="#d32f2f", ms=9, mew=2, ls="none",
                label="runout (1 kPa)")
    if path_xy is not None or runout_xy is not None:
        ax.legend(loc="lower left", fontsize=7)
    ax.set_title(title or label, fontsize=10)
    fig.tight_layout()
    return fig


def front_figure(time_s: np.ndarray, front_s_m: np.ndarray, runout_m: float | None) -> Any:
    """Front position along the path against time."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0, 3.6), dpi=110)
    ax = fig.add_subplot()
    ax.plot(time_s, front_s_m, color="#1565c0")
    if runout_m is not None:
        ax.axhline(runout_m, color="#d32f2f", ls="--", lw=0.8, label="runout (1 kPa)")
        ax.legend(fontsize=8)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("front position along the path s [m]")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def profile_figure(result: Any, grid: Grid, path: Any, threshold_kPa: float,
                   runout_m: float | None) -> Any:
    """Along the path (AIMEC's long profile): the terrain, and the largest peak pressure and
    thickness of the cells whose nearest path point falls in each cell-wide bin of s."""
    from matplotlib.figure import Figure

    from .products import elevation_at

    s_path = np.linspace(0.0, path.length_m, max(2, int(path.length_m / grid.cell_size_m)))
    z = [elevation_at(result.elevation_m, grid, *path.point_at(float(v))) for v in s_path]
    ppr = np.asarray(result.peak_pressure_kPa)
    pft = np.asarray(result.peak_thickness_m)
    wet = pft > 0
    fig = Figure(figsize=(7.0, 4.2), dpi=110)
    ax = fig.add_subplot()
    ax.plot(s_path, z, color="0.3", label="terrain")
    ax.set_xlabel("distance along the path s [m]")
    ax.set_ylabel("elevation [m]")
    if wet.any():
        x, y = np.meshgrid(grid.x_centres_m(), grid.y_centres_m())
        s_cell, _ = path.project(x[wet], y[wet])
        edges = np.arange(0.0, path.length_m + grid.cell_size_m, grid.cell_size_m)
        k = np.clip(np.digitize(s_cell, edges) - 1, 0, len(edges) - 2)
        p_max = np.zeros(len(edges) - 1)
        h_max = np.zeros(len(edges) - 1)
        np.maximum.at(p_max, k, ppr[wet])
        np.maximum.at(h_max, k, pft[wet])
        mid = 0.5 * (edges[1:] + edges[:-1])
        ax2 = ax.twinx()
        ax2.plot(mid, p_max, color="#c62828", label="max peak pressure [kPa]")
        ax2.plot(mid, h_max * 10, color="#1565c0", ls="--", label="max peak thickness × 10 [m]")
        ax2.axhline(threshold_kPa, color="#c62828", lw=0.6, ls=":")
        ax2.set_ylabel("kPa / (10 × m)")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper right")
    if runout_m is not None:
        ax.axvline(runout_m, color="#d32f2f", ls="--", lw=0.8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def budget_figure(result: Any) -> Any:
    """Volume on the grid, out of it, detrained, and the kinetic energy against time."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0, 3.6), dpi=110)
    ax = fig.add_subplot()
    t = np.asarray(result.time_s)
    ax.plot(t, result.volume_m3, label="on the grid")
    ax.plot(t, result.volume_out_m3, label="out of the grid")
    if np.any(np.asarray(result.volume_detrained_m3) > 0):
        ax.plot(t, result.volume_detrained_m3, label="detrained")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("volume [m³]")
    ax2 = ax.twinx()
    ax2.plot(t, np.asarray(result.kinetic_energy_J) / 1e6, color="0.4", ls=":",
             label="kinetic energy")
    ax2.set_ylabel("kinetic energy [MJ]")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="center right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def write_maps(out: Path, result: Any, grid: Grid, *, forest_mask: np.ndarray | None,
               path_xy: tuple[np.ndarray, np.ndarray], summary_doc: dict[str, Any],
               front: dict[str, np.ndarray], path: Any = None) -> dict[str, Path]:
    """Save the maps and plots of a run as PNG in ``out``; returns name → file."""
    out = Path(out)
    files: dict[str, Path] = {}
    runout_xy = (summary_doc.get("runout_x_m"), summary_doc.get("runout_y_m"))
    for name in FIELDS:
        fig = field_map(name, getattr(result, name), result.elevation_m, grid,
                        forest_mask=forest_mask, path_xy=path_xy, runout_xy=runout_xy,
                        broken_mask=getattr(result, "broken_stems_mask", None))
        files[name] = out / f"map_{name}.png"
        fig.savefig(files[name])
    fig = front_figure(front["time_s"], front["front_s_m"], summary_doc.get("runout_m"))
    files["front_position"] = out / "front_position.png"
    fig.savefig(files["front_position"])
    if path is not None:
        fig = profile_figure(result, grid, path, summary_doc.get("pressure_threshold_kPa", 1.0),
                             summary_doc.get("runout_m"))
        files["path_profile"] = out / "path_profile.png"
        fig.savefig(files["path_profile"])
    fig = budget_figure(result)
    files["mass_budget"] = out / "mass_budget.png"
    fig.savefig(files["mass_budget"])
    return files
