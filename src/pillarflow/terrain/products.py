"""Products of a terrain run: the path, the runout, the summary and the output files.

**The path.** Runout is measured along a path, as AvaFrame's AIMEC measures it: either a
line given in the case (a GeoJSON ``LineString``, the avalanche path a hazard engineer
draws) or the thalweg found from the release by steepest descent (a streamline of −∇z, traced in
steps of half a cell) on the terrain smoothed by a Gaussian of σ = 2 cells (so a single
pit or bump of the DEM does not end the descent). It starts at
the release's highest cell; where the descent meets a pit or a flat it continues straight,
in the mean direction of its last 10 steps, to the edge of the grid, so that a runout on
a flat plain is still measured.

**Runout.** Every cell whose peak pressure exceeds the threshold (1 kPa by default,
AIMEC's ``pressureLimit``) is projected onto the path (nearest point of the polyline); its
arc length s from the path's start is its position along the path. ``runout_m`` is the
largest such s, ``runout_x_m``/``runout_y_m`` the path point there and
``runout_elevation_m`` the terrain's elevation at that point. ``lowest_elevation_m`` is
the lowest terrain elevation among the cells above the threshold. A corridor half-width
limits the cells to those that near the path (AIMEC's domain width); by default all count.

**Front against time.** With the travel-time raster T (first arrival), the front at time
t is the largest s over the cells with T ≤ t *that count for the runout*: peak pressure
above the same threshold and inside the same corridor. The front therefore never passes
the runout and ends on it. (Counting every reached cell let a thin film, that arrives
with a pressure below the threshold, make the front jump past the runout.)

**Areas and volumes.** ``affected_area_m2`` is the map (horizontal) area of the cells
above the pressure threshold; volumes are Σ h A_bed with A_bed = dx²/cos θ (bed-normal
thickness over the inclined cell area), as the solver counts them.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataFormatError, ParameterError
from .rasters import Grid, write_raster

RASTER_PRODUCTS = ("peak_thickness_m", "peak_speed_m_s", "peak_pressure_kPa", "travel_time_s",
                   "final_thickness_m")
"""Rasters written by :func:`write_products` as ``NAME.asc`` and ``NAME.tif``."""

SMOOTHING_CELLS = 2.0
"""σ of the Gaussian that smooths the terrain before the steepest descent [cells]."""


@dataclass(frozen=True, slots=True)
class Path2D:
    """A polyline in map coordinates [m], with its arc length s from the start."""

    x_m: np.ndarray
    y_m: np.ndarray
    source: str

    @property
    def s_m(self) -> np.ndarray:
        seg = np.hypot(np.diff(self.x_m), np.diff(self.y_m))
        return np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def length_m(self) -> float:
        return float(self.s_m[-1])

    def project(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc length s [m] of the nearest path point and the distance to it [m]."""
        x = np.asarray(x, dtype=float).ravel()
        y = np.asarray(y, dtype=float).ravel()
        best_d2 = np.full(x.shape, np.inf)
        best_s = np.zeros(x.shape)
        s0 = self.s_m
        for i in range(len(self.x_m) - 1):
            ax, ay = self.x_m[i], self.y_m[i]
            dx, dy = self.x_m[i + 1] - ax, self.y_m[i + 1] - ay
            L2 = dx * dx + dy * dy
            if L2 == 0:
                continue
            t = np.clip(((x - ax) * dx + (y - ay) * dy) / L2, 0.0, 1.0)
            d2 = (x - ax - t * dx) ** 2 + (y - ay - t * dy) ** 2
            better = d2 < best_d2
            best_d2 = np.where(better, d2, best_d2)
            best_s = np.where(better, s0[i] + t * math.sqrt(L2), best_s)
        return best_s, np.sqrt(best_d2)

    def point_at(self, s: float) -> tuple[float, float]:
        return (float(np.interp(s, self.s_m, self.x_m)), float(np.interp(s, self.s_m, self.y_m)))


def thalweg(elevation_m: np.ndarray, grid: Grid, release_thickness_m: np.ndarray) -> Path2D:
    """Steepest-descent path from the release's highest cell (see the module).

    The path follows −∇z of the smoothed terrain (a streamline, traced in steps of half a
    cell with the gradient interpolated bilinearly between cell centres) until the slope
    falls below 0.1 % or the path would climb; it is then continued straight to the edge.

    Parameters
    ----------
    elevation_m : ndarray (nrows, ncols)
        Terrain, row 0 north.
    grid : Grid
        Its grid.
    release_thickness_m : ndarray
        The release; its highest wet cell starts the path.
    """
    from scipy.ndimage import gaussian_filter, map_coordinates

    z = gaussian_filter(np.asarray(elevation_m, float), SMOOTHING_CELLS, mode="nearest")
    nr, nc = z.shape
    wet = np.asarray(release_thickness_m) > 0
    if not np.any(wet):
        raise ParameterError("the release is empty: no path can start from it")
    zr = np.where(wet, elevation_m, -np.inf)
    r0, c0 = np.unravel_index(int(np.argmax(zr)), z.shape)
    # gradient per cell (rows grow southwards, columns eastwards)
    dz_dr, dz_dc = np.gradient(z)
    rows, cols = [float(r0)], [float(c0)]
    r, c = float(r0), float(c0)
    z_prev = z[r0, c0]
    step = 0.5
    for _ in range(8 * (nr + nc)):
        gr, gc, zz = (float(map_coordinates(a, [[r], [c]], order=1, mode="nearest")[0])
                      for a in (dz_dr, dz_dc, z))
        norm = math.hypot(gr, gc)
        if norm * 1.0 / grid.cell_size_m < 1e-3 or zz > z_prev + 1e-9:
            break
        r_new, c_new = r - step * gr / norm, c - step * gc / norm
        if not (0 <= r_new <= nr - 1 and 0 <= c_new <= nc - 1):
            break
        r, c, z_prev = r_new, c_new, zz
        rows.append(r)
        cols.append(c)
    rows_a, cols_a = _extend_to_edge(np.array(rows), np.array(cols), nr, nc)
    x = grid.x_west_m + (cols_a + 0.5) * grid.cell_size_m
    y = grid.y_north_m - (rows_a + 0.5) * grid.cell_size_m
    return Path2D(x, y, "thalweg (steepest descent on the smoothed terrain)")


def _extend_to_edge(rows: np.ndarray, cols: np.ndarray, nr: int, nc: int,
                    ) -> tuple[np.ndarray, np.ndarray]:
    k = min(20, len(rows) - 1)
    if k < 1:
        return rows, cols
    dr, dc = rows[-1] - rows[-1 - k], cols[-1] - cols[-1 - k]
    norm = math.hypot(dr, dc)
    if norm == 0:
        return rows, cols
    dr, dc = dr / norm, dc / norm
    # distance (in cells) to the grid's edge along the direction
    t = []
    for d, p, n in ((dr, rows[-1], nr), (dc, cols[-1], nc)):
        if d > 0:
            t.append((n - 1 - p) / d)
        elif d < 0:
            t.append(-p / d)
    t_edge = min(t) if t else 0.0
    if t_edge <= 0:
        return rows, cols
    ts = np.linspace(0, t_edge, max(2, int(math.ceil(t_edge)) + 1))[1:]
    return (np.concatenate([rows, rows[-1] + ts * dr]),
            np.concatenate([cols, cols[-1] + ts * dc]))


def read_path_line(path: str | Path) -> Path2D:
    """A path drawn by the user: the first ``LineString`` of a GeoJSON file (map coordinates)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise DataFormatError(f"--path-line = {str(path)!r} is not a GeoJSON file ({exc})") \
            from None
    stack: list[Any] = [doc]
    while stack:
        obj = stack.pop(0)
        if not isinstance(obj, dict):
            continue
        if obj.get("type") == "LineString":
            xy = np.asarray(obj["coordinates"], float)[:, :2]
            if len(xy) < 2:
                break
            return Path2D(xy[:, 0], xy[:, 1], f"path line {path.name}")
        stack.extend(obj.get("features", []))
        if "geometry" in obj:
            stack.append(obj["geometry"])
    raise DataFormatError(f"--path-line = {str(path)!r} holds no LineString of 2 or more points")


def _cell_xy(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    return np.meshgrid(grid.x_centres_m(), grid.y_centres_m())


def runout(peak_pressure_kPa: np.ndarray, elevation_m: np.ndarray, grid: Grid, path: Path2D,
           threshold_kPa: float = 1.0, half_width_m: float | None = None,
           ) -> dict[str, float | None]:
    """Runout along ``path`` of the cells whose peak pressure exceeds ``threshold_kPa``.

    ``half_width_m`` limits the cells to a corridor around the path (AIMEC's domain width
    is twice it); None: every cell counts.
    """
    hit = np.asarray(peak_pressure_kPa) > threshold_kPa
    none = {"runout_m": None, "runout_x_m": None, "runout_y_m": None,
            "runout_elevation_m": None, "lowest_elevation_m": None}
    if not np.any(hit):
        return none
    x, y = _cell_xy(grid)
    s, dist = path.project(x[hit], y[hit])
    if half_width_m is not None:
        inside = dist <= half_width_m
        if not np.any(inside):
            return none
        s = s[inside]
        rows, cols = np.nonzero(hit)
        keep = np.zeros_like(hit)
        keep[rows[inside], cols[inside]] = True
        hit = keep
    s_max = float(s.max())
    px, py = path.point_at(s_max)
    return {"runout_m": s_max, "runout_x_m": px, "runout_y_m": py,
            "runout_elevation_m": elevation_at(elevation_m, grid, px, py),
            "lowest_elevation_m": float(np.asarray(elevation_m)[hit].min())}


def elevation_at(elevation_m: np.ndarray, grid: Grid, x: float, y: float) -> float:
    """Bilinear interpolation of the terrain between cell centres at (x, y)."""
    from scipy.ndimage import map_coordinates

    col = (x - grid.x_west_m) / grid.cell_size_m - 0.5
    row = (grid.y_north_m - y) / grid.cell_size_m - 0.5
    return float(map_coordinates(np.asarray(elevation_m, float), [[row], [col]], order=1,
                                 mode="nearest")[0])


def front_position(travel_time_s: np.ndarray, grid: Grid, path: Path2D,
                   times_s: np.ndarray, counted: np.ndarray | None = None) -> np.ndarray:
    """Front position along the path s_front(t) [m] from the travel-time raster (module).

    ``counted`` (bool raster) limits the cells to those that define the runout (peak
    pressure above the threshold, inside the corridor); None: every reached cell.
    NaN before the first counted cell arrives.
    """
    reached = np.isfinite(travel_time_s)
    if counted is not None:
        reached &= np.asarray(counted, bool)
    out = np.full(len(times_s), np.nan)
    if not np.any(reached):
        return out
    x, y = _cell_xy(grid)
    s, _ = path.project(x[reached], y[reached])
    t = np.asarray(travel_time_s)[reached]
    order = np.argsort(t)
    running = np.maximum.accumulate(s[order])
    idx = np.searchsorted(t[order], np.asarray(times_s, float), side="right") - 1
    ok = idx >= 0
    out[ok] = running[idx[ok]]
    return out


def runout_cells(peak_pressure_kPa: np.ndarray, grid: Grid, path: Path2D,
                 threshold_kPa: float = 1.0, half_width_m: float | None = None) -> np.ndarray:
    """The cells :func:`runout` counts: peak pressure above the threshold, in the corridor."""
    hit = np.asarray(peak_pressure_kPa) > threshold_kPa
    if half_width_m is not None and np.any(hit):
        x, y = _cell_xy(grid)
        _, dist = path.project(x[hit], y[hit])
        rows, cols = np.nonzero(hit)
        keep = np.zeros_like(hit)
        inside = dist <= half_width_m
        keep[rows[inside], cols[inside]] = True
        hit = keep
    return hit


def forest_braking(result: Any, forest: Any, grid: Grid) -> dict[str, float | None]:
    """Energy taken by the forest vs the bed, and the stems broken or flooded by detrainment."""
    e_f, e_b = float(result.energy_forest_J), float(result.energy_bed_J)
    total = e_f + e_b
    doc: dict[str, float | None] = {
        "energy_forest_J": e_f, "energy_bed_J": e_b,
        "forest_energy_fraction": e_f / total if total > 0 else None,
    }
    broken = np.asarray(result.broken_stems_mask, bool)
    a_bed = grid.cell_area_m2 / np.asarray(result.cos_theta)
    doc["broken_stems_cells"] = int(broken.sum())
    doc["broken_stems_area_m2"] = float(a_bed[broken].sum())
    n = None if forest is None else forest.stems_per_m2
    # n is per unit map area (as forest maps give it): a cell holds n dx² stems
    doc["broken_stems_count"] = (float(n[broken].sum() * grid.cell_area_m2) if n is not None
                                 else None)
    det = np.asarray(result.detrained_thickness_m)
    doc["detrained_volume_m3"] = float((det * a_bed).sum())
    doc["forest_cells"] = 0 if forest is None else int(forest.mask.sum())
    if n is not None:
        doc["forest_stems_count"] = float(n.sum() * grid.cell_area_m2)
    return doc


ENERGY_BOUND_MIN_THICKNESS_M = 0.1
"""Cells whose peak thickness exceeds this count for ``energy_bound_ratio_max``."""

ENERGY_BOUND_NEAR_M = 30.0
"""Cells less than this below the release top are *near* the release: there a
depth-averaged front may pass the free-fall bound with the pressure energy of the pile (a
dam-break front runs at 2√(g h) against √(2 g h)), and so does the draining tail of the
release, smeared by first-order upwinding over the cells it left (``docs/terrain.md``)."""


def energy_checks(result: Any) -> dict[str, Any]:
    """The energy invariants of a run (issue #19), for the summary.

    ``energy_bound_ratio_max``: the largest peak speed over its cell's frictionless free-fall
    bound √(2 g (z_top − z)), z_top the highest released surface (bed plus release
    thickness, vertically), over the cells whose peak thickness exceeds
    :data:`ENERGY_BOUND_MIN_THICKNESS_M` and that lie below z_top (the bound is 0 above);
    ``energy_bound_cells_above``: how many of those cells exceed their bound;
    ``energy_bound_ratio_max_far`` and ``energy_bound_cells_above_far``: the same over the
    cells more than :data:`ENERGY_BOUND_NEAR_M` below z_top; ``energy_total_J``: kinetic
    plus potential energy (ρ of the run, default 200 kg/m³) at the start and the end
    (``pillarflow.terrain.solver.total_energy_J``). A ratio above 1 is reported in
    ``warnings`` (and as a :class:`~pillarflow.errors.PillarflowWarning`), saying whether
    it is only near the release or also far below it, where it is numerical energy.
    """
    import warnings

    from ..errors import PillarflowWarning

    par = getattr(result, "parameters", {}) or {}
    e = par.get("energy_total_J")
    doc: dict[str, Any] = {
        "energy_total_J": ({"start": float(e[0]), "end": float(e[1])} if e else None)}
    z_top = par.get("release_top_elevation_m")
    keys = ("energy_bound_ratio_max", "energy_bound_cells_above",
            "energy_bound_ratio_max_far", "energy_bound_cells_above_far")
    if z_top is None:
        doc.update(dict.fromkeys(keys))
        return doc
    g = float(par.get("g_m_s2", 9.81))
    z = np.asarray(result.elevation_m, float)
    below = z < z_top
    m = (np.asarray(result.peak_thickness_m) > ENERGY_BOUND_MIN_THICKNESS_M) & below
    bound = np.sqrt(2.0 * g * np.where(below, z_top - z, 1.0))
    ratio = np.where(m, np.asarray(result.peak_speed_m_s) / bound, 0.0)
    far = (z_top - z) > ENERGY_BOUND_NEAR_M
    r_max = float(ratio.max()) if np.any(m) else 0.0
    r_far = float(ratio[far].max()) if np.any(m & far) else 0.0
    n_all = int(np.count_nonzero(ratio > 1.0))
    n_far = int(np.count_nonzero((ratio > 1.0) & far))
    doc.update(zip(keys, (r_max, n_all, r_far, n_far), strict=True))
    if r_max > 1.0:
        where = (f"{n_far} of them more than {ENERGY_BOUND_NEAR_M:g} m below the release "
                 "top, where it is numerical energy: check the peak-speed map there"
                 if n_far else
                 f"all within {ENERGY_BOUND_NEAR_M:g} m below the release top (a "
                 "dam-break front or the release's draining tail)")
        msg = (f"energy_bound_ratio_max = {r_max:.3g}: {n_all} cells faster than a "
               f"frictionless fall from the top of the release, √(2 g (z_top − z)); {where}")
        doc["warnings"] = [msg]
        warnings.warn(msg, PillarflowWarning, stacklevel=2)
    return doc


def summary(result: Any, grid: Grid, path: Path2D, forest: Any = None, *,
            threshold_kPa: float = 1.0, half_width_m: float | None = None) -> dict[str, Any]:
    """The numbers of a run (the ``--json`` document), units in the keys."""
    ppr = np.asarray(result.peak_pressure_kPa)
    doc: dict[str, Any] = {}
    doc.update(runout(ppr, result.elevation_m, grid, path, threshold_kPa, half_width_m))
    doc["affected_area_m2"] = float(np.count_nonzero(ppr > threshold_kPa) * grid.cell_area_m2)
    doc["max_speed_m_s"] = float(np.max(result.peak_speed_m_s))
    doc["max_thickness_m"] = float(np.max(result.peak_thickness_m))
    doc["max_pressure_kPa"] = float(np.max(ppr))
    doc["released_volume_m3"] = float(result.released_volume_m3)
    a_bed = grid.cell_area_m2 / np.asarray(result.cos_theta)
    doc["deposit_volume_m3"] = float(np.sum(np.asarray(result.final_thickness_m) * a_bed))
    doc["volume_out_m3"] = float(result.volume_out_m3[-1]) if len(result.volume_out_m3) else 0.0
    doc["mass_balance_rel_error"] = float(result.mass_balance_rel_error)
    doc["t_stop_s"] = float(result.t_stop_s)
    doc["stop_reason"] = str(result.stop_reason)
    doc["wall_s"] = float(result.wall_s)  # the time loop; compilation is compile_s
    compile_s = getattr(result, "compile_s", None)
    doc["compile_s"] = float(compile_s) if compile_s is not None else None
    doc["cell_updates_per_s"] = float(result.cell_updates_per_s)
    doc["n_steps"] = int(result.n_steps)
    doc["cell_updates"] = int(result.cell_updates)
    doc.update(energy_checks(result))
    doc["pressure_threshold_kPa"] = float(threshold_kPa)
    doc["path_source"] = path.source
    doc["path_length_m"] = path.length_m
    doc["path_half_width_m"] = half_width_m
    doc.update(forest_braking(result, forest, grid))
    doc["grid"] = {k: v for k, v in grid.to_dict().items() if k != "crs_wkt"}
    return doc


def front_table(result: Any, grid: Grid, path: Path2D, n: int = 200, *,
                threshold_kPa: float = 1.0, half_width_m: float | None = None,
                ) -> dict[str, np.ndarray]:
    """Front position along the path on n times from 0 to t_stop (for the CSV and plots),
    counting the cells the runout counts (``threshold_kPa``, ``half_width_m``)."""
    t = np.linspace(0.0, float(result.t_stop_s), n)
    counted = runout_cells(result.peak_pressure_kPa, grid, path, threshold_kPa, half_width_m)
    return {"time_s": t,
            "front_s_m": front_position(result.travel_time_s, grid, path, t, counted)}


def front_options(summary_doc: dict[str, Any]) -> dict[str, Any]:
    """The threshold and corridor of a summary, as keyword arguments of :func:`front_table`."""
    return {"threshold_kPa": float(summary_doc.get("pressure_threshold_kPa", 1.0)),
            "half_width_m": summary_doc.get("path_half_width_m")}


RASTER_META = {
    "peak_thickness_m": ("peak flow thickness, normal to the bed", "m"),
    "peak_speed_m_s": ("peak flow speed |u|", "m s-1"),
    "peak_pressure_kPa": ("peak pressure rho |u|^2", "kPa"),
    "travel_time_s": ("travel time: first arrival of the flow", "s"),
    "final_thickness_m": ("thickness at the end of the run, normal to the bed", "m"),
    "broken_stems": ("cells whose stems broke (1) or not (0)", "1"),
}
"""Band description and unit (UDUNITS) of each raster product."""


# ------------------------------------------------------------------ files

def write_products(out: Path, result: Any, grid: Grid, path: Path2D,
                   summary_doc: dict[str, Any], *,
                   nodata_mask: np.ndarray | None = None) -> list[Path]:
    """Write the rasters (ASCII + GeoTIFF), the NetCDF, the front CSV, the path and summary.

    Cells of ``nodata_mask`` (outside the domain) are written as NODATA.
    """
    out = Path(out)
    written: list[Path] = []
    for name in RASTER_PRODUCTS:
        values = np.asarray(getattr(result, name), float)
        if nodata_mask is not None:
            values = np.where(nodata_mask, np.nan, values)
        desc, units = RASTER_META[name]
        for ext in (".asc", ".tif"):
            written.append(write_raster(out / f"{name}{ext}", values, grid,
                                        description=desc, units=units))
    broken = np.asarray(result.broken_stems_mask, float)
    if broken.any():
        written.append(write_raster(out / "broken_stems.asc", broken, grid))
    written.append(write_netcdf(out / "terrain_run.nc", result, grid, path, summary_doc))
    ft = front_table(result, grid, path, **front_options(summary_doc))
    csv = out / "front_position.csv"
    with csv.open("w") as fh:
        fh.write("time_s,front_s_m\n")
        for t, s in zip(ft["time_s"], ft["front_s_m"], strict=True):
            fh.write(f"{t:.6g},{'' if not np.isfinite(s) else f'{s:.6g}'}\n")
    written.append(csv)
    gj = out / "path.geojson"
    gj.write_text(json.dumps({"type": "Feature", "properties": {"source": path.source},
                              "geometry": {"type": "LineString", "coordinates": [
                                  [float(a), float(b)] for a, b in zip(path.x_m, path.y_m,
                                                                       strict=True)]}}))
    written.append(gj)
    from .._jsonio import to_jsonable

    sj = out / "summary.json"
    sj.write_text(json.dumps(to_jsonable(summary_doc), indent=2, allow_nan=False) + "\n")
    written.append(sj)
    return written


def write_netcdf(path: Path, result: Any, grid: Grid, track: Path2D,
                 summary_doc: dict[str, Any]) -> Path:
    """Snapshots, peak fields and the mass budget as NetCDF (xarray, h5netcdf engine)."""
    import xarray as xr

    y = grid.y_centres_m()
    x = grid.x_centres_m()
    field = ("y_m", "x_m")
    data = {
        "elevation_m": (field, np.asarray(result.elevation_m), {"units": "m"}),
        "peak_thickness_m": (field, result.peak_thickness_m,
                             {"units": "m", "long_name": "peak thickness, normal to the bed"}),
        "peak_speed_m_s": (field, result.peak_speed_m_s, {"units": "m s-1"}),
        "peak_pressure_kPa": (field, result.peak_pressure_kPa,
                              {"units": "kPa", "long_name": "peak rho |u|^2"}),
        "travel_time_s": (field, result.travel_time_s, {"units": "s"}),
        "final_thickness_m": (field, result.final_thickness_m, {"units": "m"}),
        "broken_stems": (field, np.asarray(result.broken_stems_mask, np.int8), {}),
        "detrained_thickness_m": (field, result.detrained_thickness_m, {"units": "m"}),
        "snapshot_thickness_m": (("snapshot_time_s", *field), result.snapshot_thickness_m,
                                 {"units": "m"}),
        "snapshot_speed_m_s": (("snapshot_time_s", *field), result.snapshot_speed_m_s,
                               {"units": "m s-1"}),
        "kinetic_energy_J": (("time_s",), result.kinetic_energy_J, {"units": "J"}),
        "volume_m3": (("time_s",), result.volume_m3,
                      {"units": "m3", "long_name": "volume on the grid, sum h A_bed"}),
        "volume_out_m3": (("time_s",), result.volume_out_m3,
                          {"units": "m3", "long_name": "cumulative volume out of the grid"}),
        "volume_detrained_m3": (("time_s",), result.volume_detrained_m3, {"units": "m3"}),
    }
    ft = front_table(result, grid, track, **front_options(summary_doc))
    data["front_s_m"] = (("front_time_s",), ft["front_s_m"],
                         {"units": "m", "long_name": "front position along the path (cells "
                          "above the runout's pressure threshold)"})
    from .._jsonio import to_jsonable

    attrs = {"title": "pillarflow terrain run", "crs_wkt": grid.crs_wkt or "",
             "cell_size_m": grid.cell_size_m,
             "summary_json": json.dumps(to_jsonable(summary_doc), allow_nan=False)}
    ds = xr.Dataset(
        {k: (dims, np.asarray(v), a) for k, (dims, v, a) in data.items()},
        coords={"y_m": y, "x_m": x, "time_s": np.asarray(result.time_s),
                "snapshot_time_s": np.asarray(result.snapshot_time_s),
                "front_time_s": ft["time_s"]},
        attrs=attrs)
    ds.to_netcdf(path, engine="h5netcdf")
    return path
