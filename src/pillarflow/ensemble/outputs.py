"""Files an ensemble writes: probability rasters, the NetCDF of maps, distributions, tables.

* ``probability_<label>.tif`` (GeoTIFF) and ``.asc`` (ESRI ASCII grid), written through
  rasterio: the fraction of done members whose field exceeds the threshold in each cell;
  ``probability_<label>_se.tif`` its Monte-Carlo standard error;
* ``ensemble_maps.nc``: every map with the member axis summarised — probability and
  standard error per threshold, mean, standard deviation, maximum and the p05/p50/p95
  quantiles per field — with units and the member count in the attributes;
* ``<scalar>_cdf.csv``: the sorted values of a scalar (runout, affected area, Q̃) with their
  empirical CDF F = k/n; ``distributions.png``: histograms and CDFs;
* ``members.csv``: one row per member (index, status, inputs, outputs, error);
  ``failures.json``: the failed members with their inputs and errors.

Every file is written to a temporary name and renamed into place (``pillarflow._fs``).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from .._fs import atomic_path, atomic_write_text
from .._jsonio import write_json
from .members import FieldGrid

NODATA = -9999.0


def _north_up(values: np.ndarray, grid: FieldGrid) -> tuple[np.ndarray, Any]:
    from rasterio.transform import Affine

    v = np.asarray(values, dtype=np.float32)
    if grid.dy_m > 0:  # rows run north: flip to the north-up order of raster files
        top = grid.y0_m + grid.ny * grid.dy_m
        return v[::-1], Affine(grid.dx_m, 0.0, grid.x0_m, 0.0, -grid.dy_m, top)
    return v, Affine(grid.dx_m, 0.0, grid.x0_m, 0.0, grid.dy_m, grid.y0_m)


def write_raster(path: Path, values: np.ndarray, grid: FieldGrid, *,
                 description: str | None = None, units: str | None = None) -> Path:
    """Write one band (GeoTIFF for ``.tif``, ESRI ASCII grid for ``.asc``), atomically.

    The GeoTIFF band gets ``description`` and ``units`` (band unit type and ``units`` tag)
    when given; an ESRI ASCII grid has no place for them.
    """
    import rasterio

    v, transform = _north_up(values, grid)
    v = np.where(np.isfinite(v), v, NODATA).astype(np.float32)
    driver = "AAIGrid" if path.suffix.lower() == ".asc" else "GTiff"
    if driver == "AAIGrid" and abs(abs(grid.dx_m) - abs(grid.dy_m)) > 1e-9 * abs(grid.dx_m):
        return path  # ESRI grids need square cells; the GeoTIFF and NetCDF carry the map
    with atomic_path(path) as tmp:
        with rasterio.open(tmp, "w", driver=driver, height=v.shape[0], width=v.shape[1],
                           count=1, dtype="float32", transform=transform, nodata=NODATA,
                           crs=grid.crs) as dst:
            dst.write(v, 1)
            if driver == "GTiff":
                if description:
                    dst.set_band_description(1, description)
                if units:
                    dst.set_band_unit(1, units)
                    dst.update_tags(1, units=units)
        for extra in tmp.parent.glob(tmp.name + ".aux.xml"):
            extra.unlink()
        prj = tmp.with_suffix(".prj")
        if prj.exists():
            prj.rename(path.with_suffix(".prj"))
    return path


def write_maps_netcdf(path: Path, maps: dict[str, tuple[np.ndarray, dict[str, str]]],
                      grid: FieldGrid, attrs: dict[str, Any]) -> Path:
    """All maps in one NetCDF (via xarray), coordinates ``y_m``, ``x_m``."""
    import xarray as xr

    ds = xr.Dataset({k: (("y_m", "x_m"), np.asarray(v, dtype=np.float64), a)
                     for k, (v, a) in maps.items()},
                    coords={"x_m": grid.x_m, "y_m": grid.y_m})
    ds.attrs.update({k: (v if isinstance(v, (int, float, str)) else str(v))
                     for k, v in attrs.items()})
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf")
    return path


def write_cdf_csv(path: Path, name: str, values: list[float]) -> Path:
    """Sorted finite values and their empirical CDF F_k = k/n (k = 1..n)."""
    v = np.sort(np.asarray(values, dtype=float)[np.isfinite(values)])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([name, "cdf"])
    n = v.size
    for k, x in enumerate(v, 1):
        w.writerow([repr(float(x)), repr(k / n)])
    return atomic_write_text(path, buf.getvalue())


def write_members_csv(path: Path, rows: list[dict[str, Any]], input_names: list[str],
                      scalar_names: list[str]) -> Path:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["index", "status", *input_names, *scalar_names, "error"])
    for r in rows:
        w.writerow([r["index"], r["status"], *[r["inputs"].get(k, "") for k in input_names],
                    *["" if r["scalars"].get(k) is None else repr(float(r["scalars"][k]))
                      for k in scalar_names], r.get("error") or ""])
    return atomic_write_text(path, buf.getvalue())


def distributions_figure(path: Path, values: dict[str, list[float]]) -> Path | None:
    """Histogram (top) and empirical CDF (bottom) of each scalar, saved as PNG."""
    import matplotlib.pyplot as plt

    fig = distributions_fig(values)
    if fig is None:
        return None
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return path


def distributions_fig(values: dict[str, list[float]]) -> Any:
    """The figure of :func:`distributions_figure` (None when no scalar is finite)."""
    import matplotlib
    from matplotlib.ticker import MaxNLocator

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..viz.labels import label

    names = [k for k, v in values.items() if np.isfinite(np.asarray(v, float)).any()]
    if not names:
        return None
    fig, axes = plt.subplots(2, len(names), figsize=(3.2 * len(names), 5.5), squeeze=False,
                             layout="constrained")
    for j, k in enumerate(names):
        v = np.asarray(values[k], float)
        v = np.sort(v[np.isfinite(v)])
        span = float(v[-1] - v[0]) if v.size else 0.0
        bins = min(40, max(5, v.size // 5)) if span > 1e-9 * max(abs(float(v[-1])), 1e-300) \
            else 1  # a constant output: one bar
        axes[0, j].hist(v, bins=bins, color="#4477aa")
        axes[0, j].set_title(label(k), fontsize=9)
        axes[0, j].set_xlabel(label(k), fontsize=8)
        axes[0, j].set_ylabel("members", fontsize=8)
        axes[1, j].step(v, np.arange(1, v.size + 1) / v.size, where="post", color="#cc6677")
        axes[1, j].set_xlabel(label(k), fontsize=8)
        axes[1, j].set_ylabel("empirical CDF", fontsize=8)
        axes[1, j].set_ylim(0, 1)
        for ax in axes[:, j]:
            ax.ticklabel_format(axis="x", useOffset=False)
            # at most 4 ticks: six-digit labels stay apart
            ax.xaxis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 2.5, 5, 10]))
    return fig


def probability_figure(path: Path, prob: dict[str, np.ndarray], grid: FieldGrid,
                       background: dict[str, Any] | None = None) -> Path:
    """:func:`probability_fig` saved as PNG."""
    import matplotlib.pyplot as plt

    fig = probability_fig(prob, grid, background)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return path


def probability_fig(prob: dict[str, np.ndarray], grid: FieldGrid,
                    background: dict[str, Any] | None = None) -> Any:
    """Probability maps (colour 0–1; with a background, cells no member reached are clear).

    ``background`` (a terrain scenario's :meth:`map_background`: ``elevation_m``, its
    ``grid``, ``forest_mask``, ``path_xy``) puts each map on the terrain's hillshade with
    contours, the forest (hatched outline), the path, scale bar, north arrow and CRS, as the
    maps of one terrain run.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..viz.labels import probability_title

    aspect = grid.ny / max(grid.nx, 1)
    n = len(prob)
    if aspect < 0.6:   # wide maps one above the other, each the figure's width
        fig, axes = plt.subplots(n, 1, squeeze=False, layout="constrained",
                                 figsize=(8.0, n * float(np.clip(7.0 * aspect + 0.9, 1.8, 5))
                                          + 0.5))
        axes = axes.T
    else:
        width = 4.6 if background is not None else 4.2
        fig, axes = plt.subplots(1, n, squeeze=False, layout="constrained",
                                 figsize=(width * n, float(np.clip(width * aspect + 1.4, 2.8,
                                                                   7.0))))
    y1 = grid.y0_m + grid.ny * grid.dy_m
    ext = [grid.x0_m, grid.x0_m + grid.nx * grid.dx_m, min(grid.y0_m, y1), max(grid.y0_m, y1)]
    origin = "upper" if grid.dy_m < 0 else "lower"
    legend: list[Any] = []
    for ax, (lab, p) in zip(axes[0], prob.items(), strict=True):
        p = np.asarray(p, float)
        if background is not None:
            from ..terrain.maps import base_map, forest_overlay

            base_map(ax, background["elevation_m"], background["grid"],
                     path_xy=background.get("path_xy"))
            shown = np.ma.masked_where(~np.isfinite(p) | (p <= 0), p)
        else:
            shown = np.ma.masked_invalid(p)
        im = ax.imshow(shown, vmin=0, vmax=1, cmap="plasma", extent=ext, origin=origin,
                       interpolation="nearest", alpha=0.9 if background is not None else 1,
                       aspect="equal", zorder=2)
        if background is not None:
            handles = forest_overlay(ax, background["grid"], background.get("forest_mask"))
            h0, _ = ax.get_legend_handles_labels()
            legend = h0 + handles
        else:
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.ticklabel_format(useOffset=False, style="plain")
        ax.set_title(probability_title(lab), fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.9, label="probability")
    if background is not None and legend:
        fig.legend(handles=legend, loc="outside lower center", ncol=len(legend), fontsize=8,
                   frameon=False)
    return fig


__all__ = ["distributions_fig", "distributions_figure", "probability_fig", "probability_figure",
           "write_cdf_csv", "write_json", "write_maps_netcdf", "write_members_csv",
           "write_raster"]
