"""The real field data bundled with pillarflow (coarsened), and how it was made.

Two input sets of MoT-Voellmy's examples (Norwegian Geotechnical Institute, EUPL 1.2; the
licence is ``data/field/LICENSE-EUPL-1.2.txt`` beside the files):

- ``norway_forest_20m/`` — the forested Norwegian path (EPSG:25833), cropped to the 340 ×
  340 cells of 5 m that hold no zero-elevation cells of the rotated DEM's edge wedges
  (rows and columns 6–345), then coarsened 4 × 4 → 85 × 85 cells of 20 m:
  ``dem.asc`` [m], ``release.asc`` [m], ``stems_per_ha.asc``, ``diameter_cm.asc``
  (NODATA −9999 outside the forest, as in the source), ``nd_per_m.asc`` [1/m];
- ``iseesnow_25m/`` — the ISeeSnow idealised topography, 1000 × 300 cells of 5 m (its
  last column and row dropped) coarsened 5 × 5 → 200 × 60 cells of 25 m: ``dem.asc``,
  ``release.asc`` (1.5 m).

Coarsening is the block mean (:func:`block_mean`): elevations and release thicknesses are
averaged (the release volume is kept exactly), stems/ha and n D are averaged with NODATA
counted as no forest, and the diameter is the mean over the block's forested cells
(NODATA where the block has none). The product n D of the coarse rasters is therefore the
block mean of n D, not the product of the block means (they differ by the covariance of n
and D inside a block).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from .rasters import Grid, Raster, read_raster

DATASETS = {
    "norway_forest_20m": ("dem.asc", "release.asc", "stems_per_ha.asc", "diameter_cm.asc",
                          "nd_per_m.asc"),
    "iseesnow_25m": ("dem.asc", "release.asc"),
}
"""Bundled data sets and their files."""


def field_data_path(dataset: str, name: str = "") -> Path:
    """Path of a bundled data set's folder, or of one of its files."""
    if dataset not in DATASETS:
        raise ParameterError(f"dataset = {dataset!r} is unknown; valid: {', '.join(DATASETS)}")
    if name and name not in DATASETS[dataset]:
        raise ParameterError(f"{dataset} has no file {name!r}; its files: "
                             f"{', '.join(DATASETS[dataset])}")
    base = Path(str(resources.files("pillarflow") / "data" / "field" / dataset))
    return base / name if name else base


def block_mean(values: np.ndarray, k: int, *, nodata_as_zero: bool = False) -> np.ndarray:
    """Mean over k × k blocks (the shape must be a multiple of k).

    NaN cells are left out of the mean (``nodata_as_zero``: counted as 0); a block of NaN
    only gives NaN.
    """
    v = np.asarray(values, float)
    nr, nc = v.shape
    if nr % k or nc % k:
        raise ParameterError(f"shape {v.shape} is not a multiple of the block size {k}")
    if nodata_as_zero:
        v = np.where(np.isnan(v), 0.0, v)
    blocks = v.reshape(nr // k, k, nc // k, k)
    count = np.sum(~np.isnan(blocks), axis=(1, 3))
    total = np.nansum(blocks, axis=(1, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _coarse(r: Raster, rows: slice, cols: slice, k: int, **kw) -> Raster:
    g = r.grid
    v = r.values[rows, cols]
    r0, c0 = rows.start or 0, cols.start or 0
    grid = Grid(v.shape[0] // k, v.shape[1] // k, g.cell_size_m * k,
                g.x_west_m + c0 * g.cell_size_m, g.y_north_m - r0 * g.cell_size_m, g.crs_wkt)
    return Raster(block_mean(v, k, **kw), grid, r.source)


def make_bundled(source_dir: str | Path, out_dir: str | Path) -> list[Path]:
    """Build the bundled data from the source rasters (``shared/data/field`` of the project).

    Writes the files of :data:`DATASETS` under ``out_dir`` and returns their paths.
    """
    src = Path(source_dir)
    out = Path(out_dir)
    written: list[Path] = []
    no = src / "norway_forest"
    rows = cols = slice(6, 346)
    crs = "EPSG:25833"
    target = out / "norway_forest_20m"
    target.mkdir(parents=True, exist_ok=True)
    for name, fname, kw, fmt in (
        ("dem.asc", "dem_5m_sn1.asc", {}, "%.2f"),
        ("release.asc", "rel_sn1.asc", {}, "%.4g"),
        ("stems_per_ha.asc", "treantall_5m_sn1.asc", {"nodata_as_zero": True}, "%.0f"),
        ("diameter_cm.asc", "bhd_5m_sn1.asc", {}, "%.1f"),
        ("nd_per_m.asc", "nD.asc", {"nodata_as_zero": True}, "%.4f"),
    ):
        r = read_raster(no / fname)
        r = Raster(r.values, Grid(*r.grid.shape, r.grid.cell_size_m, r.grid.x_west_m,
                                  r.grid.y_north_m, crs), r.source)
        c = _coarse(r, rows, cols, 4, **kw)
        written.append(_write(target / name, c, fmt))
    iss = src / "iseesnow_idealized"
    target = out / "iseesnow_25m"
    target.mkdir(parents=True, exist_ok=True)
    for name, fname, fmt in (("dem.asc", "DEM_IdealizedTopo.asc", "%.2f"),
                             ("release.asc", "release1HSField5m.asc", "%.4g")):
        r = read_raster(iss / fname)
        c = _coarse(r, slice(0, 300), slice(0, 1000), 5)
        written.append(_write(target / name, c, fmt))
    return written


def _write(path: Path, r: Raster, fmt: str) -> Path:
    """ESRI ASCII with a compact number format (the bundled files stay small)."""
    g = r.grid
    x0, y0 = g.x_south_west_m
    v = np.where(np.isnan(r.values), -9999.0, r.values)
    with path.open("w", encoding="ascii") as fh:
        fh.write(f"ncols {g.ncols}\nnrows {g.nrows}\nxllcorner {x0!r}\nyllcorner {y0!r}\n"
                 f"cellsize {g.cell_size_m!r}\nNODATA_value -9999\n")
        for row in v:
            fh.write(" ".join("-9999" if x == -9999.0 else (fmt % x) for x in row) + "\n")
    if g.crs_wkt:
        from rasterio.crs import CRS

        path.with_suffix(".prj").write_text(CRS.from_user_input(g.crs_wkt).to_wkt() + "\n")
    return path


