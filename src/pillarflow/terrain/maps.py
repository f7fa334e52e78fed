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
    "peak_thickness_m": ("peak thickness h (m)", "thickness"),
    "peak_speed_m_s": ("peak speed |u| (m/s)", "speed"),
    "peak_pressure_kPa": ("peak pressure ρ|u|² (kPa)", "pressure"),
    "travel_time_s": ("travel time: first arrival (s)", "time"),
}
"""Field name → (colour-bar label, colour scale kind)."""

THICKNESS_SHOWN_M = 0.01
"""Peak thickness below which the thickness map leaves a cell clear [m] (1 cm)."""

FOREST_COLOUR = "#1b5e20"
PRESSURE_CLASSES_KPA = (1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0)
"""Class bounds of the pressure map [kPa]: a 1–3–10 series (3 and 30 kPa are the usual
hazard-zoning limits); the lowest class starts at the run's pressure threshold."""


def _extent(grid: Grid) -> list[float]:
    x0, y0 = grid.x_south_west_m
    return [x0, x0 + grid.ncols * grid.cell_size_m, y0, grid.y_north_m]


def _contour_step(z: np.ndarray) -> float:
    span = float(np.nanmax(z) - np.nanmin(z))
    for step in (10.0, 20.0, 50.0, 100.0, 200.0):
        if span / step <= 30:
            return step
    return 500.0


def crs_label(grid: Grid) -> str:
    """Short name of the grid's CRS (``EPSG:25833``), or a note that it has none."""
    if not grid.crs_wkt:
        return "local coordinates (no CRS)"
    from .rasters import _crs_name

    return _crs_name(grid.crs_wkt)


def _nice_length(target_m: float) -> float:
    """The largest 1-2-5 × 10^k length not above ``target_m``."""
    k = 10.0 ** np.floor(np.log10(target_m))
    for f in (5.0, 2.0, 1.0):
        if f * k <= target_m:
            return float(f * k)
    return float(k)


def map_furniture(ax: Any, grid: Grid) -> None:
    """Scale bar (lower right), north arrow (upper right) and the CRS name (axis labels).

    The grids are north-up (row 0 north, no rotation), so north is the +y direction.
    """
    from matplotlib.font_manager import FontProperties
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    width = grid.ncols * grid.cell_size_m
    length = _nice_length(0.2 * width)
    label = f"{length / 1000:g} km" if length >= 1000 else f"{length:g} m"
    bar = AnchoredSizeBar(ax.transData, length, label, "lower right", pad=0.4, sep=3,
                          color="black", frameon=True, size_vertical=0.012 * width,
                          fontproperties=FontProperties(size=7))
    bar.patch.set_alpha(0.75)
    bar.set_gid("scale_bar")
    ax.add_artist(bar)
    ax.annotate("N", xy=(0.96, 0.97), xytext=(0.96, 0.75), xycoords="axes fraction",
                ha="center", va="center", fontsize=9, fontweight="bold",
                arrowprops=dict(arrowstyle="-|>,head_width=0.4,head_length=0.8",
                                color="black", lw=1.6),
                bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.75),
                gid="north_arrow")
    crs = crs_label(grid)
    ax.set_xlabel(f"easting x (m), {crs}")
    ax.set_ylabel("northing y (m)")


def base_map(ax: Any, elevation_m: np.ndarray, grid: Grid, *, forest_mask: np.ndarray | None
             = None, path_xy: tuple[np.ndarray, np.ndarray] | None = None) -> None:
    """Hillshade, contours, the path, scale bar, north arrow and CRS on ``ax``.

    The forest is not drawn here: :func:`forest_overlay` draws it as a hatched outline
    *above* the field, so the field's colours are not tinted by it.
    """
    from matplotlib.colors import LightSource

    z = np.asarray(elevation_m, float)
    ls = LightSource(azdeg=315, altdeg=45)
    shade = ls.hillshade(z, vert_exag=1.0, dx=grid.cell_size_m, dy=grid.cell_size_m)
    ext = _extent(grid)
    # a light hillshade (0.55–1 grey) so that the colours of the fields stand out on it
    ax.imshow(0.55 + 0.45 * shade, cmap="gray", extent=ext, origin="upper", vmin=0, vmax=1)
    x = grid.x_centres_m()
    y = grid.y_centres_m()
    step = _contour_step(z)
    levels = np.arange(np.floor(z.min() / step) * step, z.max() + step, step)
    if len(levels) > 1:
        cs = ax.contour(x, y, z, levels=levels, colors="0.45", linewidths=0.4)
        ax.clabel(cs, levels=levels[::5], fontsize=6, fmt="%g")
    if path_xy is not None:
        ax.plot(path_xy[0], path_xy[1], color="#d32f2f", lw=1.0, ls="--", label="path",
                zorder=4)
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    ax.ticklabel_format(useOffset=False, style="plain")
    map_furniture(ax, grid)
    if forest_mask is not None:
        forest_overlay(ax, grid, forest_mask)


def forest_overlay(ax: Any, grid: Grid, forest_mask: np.ndarray | None) -> list[Any]:
    """The forest as a dark-green outline with sparse hatching, no fill (legend: "forest")."""
    from matplotlib.patches import Patch

    if forest_mask is None or not np.any(forest_mask):
        return []
    x, y = grid.x_centres_m(), grid.y_centres_m()
    fm = np.asarray(forest_mask, float)
    import matplotlib as mpl

    with mpl.rc_context({"hatch.color": FOREST_COLOUR, "hatch.linewidth": 0.6}):
        ax.contourf(x, y, fm, levels=[0.5, 1.5], colors="none", hatches=["//"], zorder=3)
    ax.contour(x, y, fm, levels=[0.5], colors=[FOREST_COLOUR], linewidths=1.2, zorder=3)
    return [Patch(facecolor="none", edgecolor=FOREST_COLOUR, hatch="//", label="forest")]


def _scale(name: str, values: np.ndarray, threshold_kPa: float) -> tuple[Any, Any, Any]:
    """(masked values, colormap, norm) of a field: low ends that contrast with the map."""
    from matplotlib import colormaps
    from matplotlib.colors import BoundaryNorm, ListedColormap, Normalize

    v = np.asarray(values, float)
    kind = FIELDS.get(name, (name, "speed"))[1]
    if kind == "pressure":
        top = float(np.nanmax(np.where(np.isfinite(v), v, 0.0)))
        bounds = [threshold_kPa, *[b for b in PRESSURE_CLASSES_KPA if b > threshold_kPa]]
        while bounds[-1] < top:
            bounds.append(bounds[-1] * 10.0)
        k = next((i for i, b in enumerate(bounds) if b >= top), len(bounds) - 1)
        bounds = bounds[:max(k, 1) + 1]
        colours = colormaps["plasma"](np.linspace(0.0, 0.92, len(bounds) - 1))
        cmap = ListedColormap(colours)
        return (np.ma.masked_where(~np.isfinite(v) | (v <= threshold_kPa), v), cmap,
                BoundaryNorm(bounds, cmap.N))
    if kind == "thickness":
        cmap = ListedColormap(colormaps["YlGnBu"](np.linspace(0.35, 1.0, 256)))
        shown = np.ma.masked_where(~np.isfinite(v) | (v < THICKNESS_SHOWN_M), v)
    elif kind == "time":
        cmap = colormaps["viridis"]
        shown = np.ma.masked_where(~np.isfinite(v), v)   # t = 0 (the release) is shown
    else:
        cmap = ListedColormap(colormaps["magma_r"](np.linspace(0.15, 0.95, 256)))
        shown = np.ma.masked_where(~np.isfinite(v) | (v <= 0), v)
    lo = float(shown.min()) if shown.count() else 0.0
    hi = float(shown.max()) if shown.count() else 1.0
    if kind in ("time", "thickness"):
        lo = 0.0 if kind == "time" else THICKNESS_SHOWN_M
    return shown, cmap, Normalize(lo, hi if hi > lo else lo + 1.0)


def field_map(name: str, values: np.ndarray, elevation_m: np.ndarray, grid: Grid, *,
              forest_mask: np.ndarray | None = None,
              path_xy: tuple[np.ndarray, np.ndarray] | None = None,
              runout_xy: tuple[float, float] | None = None, title: str = "",
              broken_mask: np.ndarray | None = None,
              affected_mask: np.ndarray | None = None,
              release_mask: np.ndarray | None = None,
              threshold_kPa: float = 1.0) -> Any:
    """One field over the base map, the forest hatched above it.

    Cells below the field's display limit are left clear: pressure at or below
    ``threshold_kPa`` (the runout's threshold; classes 1–3–10–30–100… kPa), thickness
    below :data:`THICKNESS_SHOWN_M`, speed 0; the travel time is drawn wherever the flow
    came, the release (t = 0) included. ``affected_mask`` (peak pressure above the
    threshold) is outlined in black on every map, ``release_mask`` in white-and-black
    dashes; cells whose stems broke are cross-hatched brown.
    """
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    label = FIELDS.get(name, (name, "speed"))[0]
    aspect = grid.nrows / grid.ncols
    fig = Figure(figsize=(8.0, float(np.clip(6.0 * aspect + 1.6, 3.4, 9.0))), dpi=110,
                 layout="constrained")
    ax = fig.add_subplot()
    base_map(ax, elevation_m, grid, path_xy=path_xy)
    shown, cmap, norm = _scale(name, values, threshold_kPa)
    handles: list[Any] = []
    if shown.count():
        im = ax.imshow(shown, cmap=cmap, norm=norm, extent=_extent(grid), origin="upper",
                       alpha=0.9, interpolation="nearest", zorder=2)
        cb = fig.colorbar(im, ax=ax, label=label, shrink=min(0.9, 0.35 + 0.8 * aspect),
                          fraction=0.04, pad=0.02)
        if FIELDS.get(name, ("", ""))[1] == "pressure":
            cb.set_ticks(norm.boundaries)
            cb.set_ticklabels([f"{b:g}" for b in norm.boundaries])
    x, y = grid.x_centres_m(), grid.y_centres_m()
    if affected_mask is not None and np.any(affected_mask):
        ax.contour(x, y, np.asarray(affected_mask, float), levels=[0.5], colors=["black"],
                   linewidths=0.9, zorder=4)
        handles.append(Line2D([], [], color="black", lw=0.9,
                              label=f"peak pressure > {threshold_kPa:g} kPa"))
    if release_mask is not None and np.any(release_mask):
        ax.contour(x, y, np.asarray(release_mask, float), levels=[0.5], colors=["white"],
                   linewidths=1.6, zorder=4)
        ax.contour(x, y, np.asarray(release_mask, float), levels=[0.5], colors=["black"],
                   linewidths=0.8, linestyles="--", zorder=4)
        handles.append(Line2D([], [], color="black", lw=0.8, ls="--", label="release"))
    handles += forest_overlay(ax, grid, forest_mask)
    if broken_mask is not None and np.any(broken_mask):
        ax.contourf(x, y, np.asarray(broken_mask, float), levels=[0.5, 1.5], colors="none",
                    hatches=["xxx"], zorder=3)
        ax.contour(x, y, np.asarray(broken_mask, float), levels=[0.5], colors=["#6d4c41"],
                   linewidths=0.8, zorder=3)
        handles.append(Patch(facecolor="none", edgecolor="#6d4c41", hatch="xxx",
                             label="stems broken"))
    if runout_xy is not None and None not in runout_xy:
        ax.plot(*runout_xy, marker="x", color="#d32f2f", ms=9, mew=2, ls="none",
                label=f"runout ({threshold_kPa:g} kPa)", zorder=5)
    h0, _ = ax.get_legend_handles_labels()
    if h0 or handles:
        # below the map, outside it: a legend inside would hide the release or the runout
        fig.legend(handles=h0 + handles, loc="outside lower center",
                   ncol=min(4, len(h0 + handles)), fontsize=7, frameon=False)
    ax.set_title(title or label, fontsize=10)
    return fig


def front_figure(time_s: np.ndarray, front_s_m: np.ndarray, runout_m: float | None,
                 threshold_kPa: float = 1.0) -> Any:
    """Front position along the path against time.

    The front is the farthest path position of the cells that the flow has reached by t
    *and* whose peak pressure exceeds the runout's threshold (see
    :func:`~pillarflow.terrain.products.front_position`), so it ends at the runout.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0, 3.6), dpi=110)
    ax = fig.add_subplot()
    ax.plot(time_s, front_s_m, color="#1565c0",
            label=f"front (cells reached, peak pressure > {threshold_kPa:g} kPa)")
    if runout_m is not None:
        ax.axhline(runout_m, color="#d32f2f", ls="--", lw=0.8,
                   label=f"runout ({threshold_kPa:g} kPa) = {runout_m:.0f} m")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("front position along the path s (m)")
    ax.set_ylim(bottom=0)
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
    ax.set_xlabel("distance along the path s (m)")
    ax.set_ylabel("elevation (m)")
    if runout_m is not None:
        ax.axvline(runout_m, color="#d32f2f", ls="--", lw=0.8,
                   label=f"runout ({threshold_kPa:g} kPa)")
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
        ax2.plot(mid, p_max, color="#c62828", label="max peak pressure (kPa)")
        ax2.plot(mid, h_max * 10, color="#1565c0", ls="--", label="max peak thickness × 10 (m)")
        ax2.axhline(threshold_kPa, color="#c62828", lw=0.6, ls=":",
                    label=f"threshold {threshold_kPa:g} kPa")
        ax2.set_ylabel("peak pressure (kPa); thickness × 10 (m)")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="upper right")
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
    ax.set_xlabel("time t (s)")
    ax.set_ylabel("volume (m³)")
    ax2 = ax.twinx()
    ax2.plot(t, np.asarray(result.kinetic_energy_J) / 1e6, color="0.4", ls=":",
             label="kinetic energy")
    ax2.set_ylabel("kinetic energy (MJ)")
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
    thr = float(summary_doc.get("pressure_threshold_kPa", 1.0))
    affected = np.asarray(result.peak_pressure_kPa, float) > thr
    tt = np.asarray(result.travel_time_s, float)
    release = np.isfinite(tt) & (tt <= 0.0)       # cells wet at t = 0
    for name in FIELDS:
        fig = field_map(name, getattr(result, name), result.elevation_m, grid,
                        forest_mask=forest_mask, path_xy=path_xy, runout_xy=runout_xy,
                        broken_mask=getattr(result, "broken_stems_mask", None),
                        affected_mask=affected, release_mask=release, threshold_kPa=thr)
        files[name] = out / f"map_{name}.png"
        fig.savefig(files[name])
    fig = front_figure(front["time_s"], front["front_s_m"], summary_doc.get("runout_m"), thr)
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
