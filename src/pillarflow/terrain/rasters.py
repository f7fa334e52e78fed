"""Raster input and output of the terrain solver: ESRI ASCII grids and GeoTIFF.

A raster is read into a :class:`Raster`: the values as a float64 array (row 0 is the
northern edge, as in the file; NODATA cells are NaN) and its :class:`Grid` (shape, square
cell size, the north-west corner and the CRS). Every input of a case must lie on the grid
of the terrain model; :func:`require_same_grid` refuses a mismatch and names it, and
:func:`resample_to` regrids one raster onto another's grid when the user asks for it.

ESRI ASCII grids (``.asc``) are read by a small exact reader (GDAL's AAIGrid driver reads
decimal grids as float32, which rounds elevations of 1500 m to 0.1 mm steps and can change
slopes of flat cells); the header is ``ncols nrows xllcorner|xllcenter yllcorner|yllcenter
cellsize [NODATA_value]`` (ESRI's definition; GDAL's ``dx``/``dy`` pair is accepted when
equal). A ``.prj`` file beside it gives the CRS. Every other format (GeoTIFF above all) is
read through rasterio, which keeps the file's CRS and affine transform.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..errors import DataFormatError, ParameterError, PillarflowWarning

ASCII_SUFFIXES = (".asc", ".txt", ".grd")
"""File endings read and written as ESRI ASCII grids."""

_ASCII_KEYS = frozenset({"ncols", "nrows", "xllcorner", "xllcenter", "yllcorner", "yllcenter",
                         "cellsize", "dx", "dy", "nodata_value"})

NODATA_OUT = -9999.0
"""NODATA value written into output rasters."""


@dataclass(frozen=True, slots=True)
class Grid:
    """A north-up raster grid with square cells.

    Parameters
    ----------
    nrows, ncols : int
        Number of rows (south-north) and columns (west-east).
    cell_size_m : float
        Side of a (square) cell [m, or the CRS's unit].
    x_west_m, y_north_m : float
        Coordinates of the grid's outer north-west corner.
    crs_wkt : str or None
        The coordinate reference system as WKT, or None when the file states none.
    """

    nrows: int
    ncols: int
    cell_size_m: float
    x_west_m: float
    y_north_m: float
    crs_wkt: str | None = None

    @property
    def shape(self) -> tuple[int, int]:
        return (self.nrows, self.ncols)

    @property
    def transform(self):
        """The affine transform (rasterio convention) from (col, row) to (x, y)."""
        from affine import Affine

        return Affine(self.cell_size_m, 0.0, self.x_west_m, 0.0, -self.cell_size_m,
                      self.y_north_m)

    @property
    def x_south_west_m(self) -> tuple[float, float]:
        return (self.x_west_m, self.y_north_m - self.nrows * self.cell_size_m)

    @property
    def cell_area_m2(self) -> float:
        return self.cell_size_m**2

    def x_centres_m(self) -> np.ndarray:
        """x of the cell centres, west to east [m]."""
        return self.x_west_m + (np.arange(self.ncols) + 0.5) * self.cell_size_m

    def y_centres_m(self) -> np.ndarray:
        """y of the cell centres, row 0 (north) first [m]."""
        return self.y_north_m - (np.arange(self.nrows) + 0.5) * self.cell_size_m

    def describe(self) -> str:
        x0, y0 = self.x_south_west_m
        crs = "no CRS" if self.crs_wkt is None else f"CRS {_crs_name(self.crs_wkt)}"
        return (f"{self.ncols} x {self.nrows} cells of {self.cell_size_m:g} m, "
                f"lower-left corner ({x0:g}, {y0:g}), {crs}")

    def to_dict(self) -> dict[str, object]:
        x0, y0 = self.x_south_west_m
        return {"ncols": self.ncols, "nrows": self.nrows, "cell_size_m": self.cell_size_m,
                "xllcorner_m": x0, "yllcorner_m": y0, "crs_wkt": self.crs_wkt}


@dataclass(frozen=True, slots=True)
class Raster:
    """Values on a grid; NaN marks NODATA cells. ``source`` names the file or the flag."""

    values: np.ndarray
    grid: Grid
    source: str = ""

    @property
    def nodata_count(self) -> int:
        return int(np.count_nonzero(np.isnan(self.values)))


def _crs_name(wkt: str) -> str:
    try:
        from rasterio.crs import CRS

        crs = CRS.from_user_input(wkt)
        epsg = crs.to_epsg()
        return f"EPSG:{epsg}" if epsg else crs.to_string()[:60]
    except Exception:  # noqa: BLE001 - a CRS rasterio cannot parse is shown raw
        return wkt[:60]


def _same_crs(a: str | None, b: str | None) -> bool:
    if a is None or b is None or a == b:
        return True
    try:
        from rasterio.crs import CRS

        return CRS.from_user_input(a) == CRS.from_user_input(b)
    except Exception:  # noqa: BLE001 - unparsable: compare the text
        return a.strip() == b.strip()


# ------------------------------------------------------------------ reading

def read_raster(path: str | Path, what: str = "raster") -> Raster:
    """Read an ESRI ASCII grid or any raster rasterio opens (GeoTIFF, ...).

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        The option or role of the file (``--dem``), used in error messages.

    Raises
    ------
    DataFormatError
        The file is missing, not a raster, rotated, or its cells are not square.
    """
    from .._fs import check_regular_input

    path = Path(path)
    if not path.exists():
        raise DataFormatError(f"{what} = {str(path)!r}: no such file")
    try:
        check_regular_input(path, "raster")
    except DataFormatError as exc:
        raise DataFormatError(f"{what}: {exc}") from None
    if path.suffix.lower() in ASCII_SUFFIXES:
        return _read_ascii(path, what)
    return _read_rasterio(path, what)


def _read_ascii(path: Path, what: str) -> Raster:
    try:
        text = path.read_text(encoding="ascii", errors="strict")
    except (UnicodeDecodeError, OSError) as exc:
        raise DataFormatError(f"{what} = {str(path)!r} is not an ESRI ASCII grid ({exc})") \
            from None
    lines = text.splitlines()
    header: dict[str, str] = {}
    n_head = 0
    for line in lines[:10]:
        parts = line.split()
        if len(parts) == 2 and parts[0].lower() in _ASCII_KEYS:
            key = parts[0].lower()
            if key in header:
                raise DataFormatError(f"{what} = {str(path)!r}: the ESRI ASCII header gives "
                                      f"{key!r} twice (line {n_head + 1})")
            header[key] = parts[1]
            n_head += 1
        else:
            break
    needs = (("ncols",), ("nrows",), ("xllcorner", "xllcenter"), ("yllcorner", "yllcenter"),
             ("cellsize", "dx"))
    for alternatives in needs:
        if not any(k in header for k in alternatives):
            raise DataFormatError(f"{what} = {str(path)!r}: the ESRI ASCII header lacks "
                                  f"{' or '.join(repr(k) for k in alternatives)} (needs ncols, "
                                  "nrows, xllcorner|xllcenter, yllcorner|yllcenter, cellsize)")
    for key, text in header.items():
        try:
            v = float(text)
        except ValueError:
            continue  # named below, with its parse error
        if not math.isfinite(v) and key != "nodata_value":
            raise DataFormatError(f"{what} = {str(path)!r}: the ESRI ASCII header gives "
                                  f"{key} = {text}; it must be a finite number")
    try:
        ncols = int(header["ncols"])
        nrows = int(header["nrows"])
        if "cellsize" in header:
            cell = float(header["cellsize"])
        else:
            cell = float(header["dx"])
            if not math.isclose(cell, float(header["dy"]), rel_tol=1e-9):
                raise DataFormatError(f"{what} = {str(path)!r}: cells are not square "
                                      f"(dx {header['dx']}, dy {header['dy']})")
        if "xllcorner" in header:
            x0 = float(header["xllcorner"])
        else:
            x0 = float(header["xllcenter"]) - 0.5 * cell
        if "yllcorner" in header:
            y0 = float(header["yllcorner"])
        else:
            y0 = float(header["yllcenter"]) - 0.5 * cell
        nodata = float(header["nodata_value"]) if "nodata_value" in header else None
    except KeyError as exc:
        raise DataFormatError(f"{what} = {str(path)!r}: the ESRI ASCII header lacks "
                              f"{exc.args[0]!r} (needs ncols, nrows, xllcorner|xllcenter, "
                              "yllcorner|yllcenter, cellsize)") from None
    except ValueError as exc:
        raise DataFormatError(f"{what} = {str(path)!r}: bad ESRI ASCII header ({exc})") \
            from None
    if ncols < 1 or nrows < 1 or not cell > 0:
        raise DataFormatError(f"{what} = {str(path)!r}: header gives ncols = {ncols}, "
                              f"nrows = {nrows}, cellsize = {cell}; all must be > 0")
    try:
        values = np.array(" ".join(lines[n_head:]).split(), dtype=np.float64)
    except ValueError:
        raise DataFormatError(f"{what} = {str(path)!r}: the grid holds text that is not a "
                              "number") from None
    if values.size != nrows * ncols:
        raise DataFormatError(f"{what} = {str(path)!r}: {values.size} values for "
                              f"nrows x ncols = {nrows} x {ncols} = {nrows * ncols}")
    values = values.reshape(nrows, ncols)
    if nodata is not None:
        values[values == nodata] = np.nan
    crs = None
    prj = path.with_suffix(".prj")
    if prj.is_file():
        crs = prj.read_text(errors="replace").strip() or None
    grid = Grid(nrows, ncols, cell, x0, y0 + nrows * cell, crs)
    return Raster(values, grid, str(path))


def _read_rasterio(path: Path, what: str) -> Raster:
    import rasterio
    from rasterio.errors import RasterioIOError

    try:
        with rasterio.open(path) as src:
            t = src.transform
            if t.b != 0 or t.d != 0:
                raise DataFormatError(f"{what} = {str(path)!r} is rotated (transform {t}); "
                                      "only north-up rasters are accepted")
            if not math.isclose(abs(t.a), abs(t.e), rel_tol=1e-9) or t.e >= 0 or t.a <= 0:
                raise DataFormatError(f"{what} = {str(path)!r}: cells are not square north-up "
                                      f"({t.a:g} x {t.e:g}); regrid the file first")
            if src.count != 1:
                raise DataFormatError(f"{what} = {str(path)!r} has {src.count} bands; a "
                                      "terrain or forest raster has one (extract the band "
                                      "first, e.g. gdal_translate -b 1)")
            data = src.read(1, masked=True).astype(np.float64)
            values = np.ma.filled(data, np.nan)
            crs = src.crs.to_wkt() if src.crs else None
            grid = Grid(src.height, src.width, float(t.a), float(t.c), float(t.f), crs)
    except RasterioIOError as exc:
        raise DataFormatError(f"{what} = {str(path)!r} is not a raster rasterio can read "
                              f"({exc})") from None
    return Raster(np.ascontiguousarray(values), grid, str(path))


# ------------------------------------------------------------------ checks

def require_same_grid(ref: Raster, other: Raster, ref_what: str, other_what: str) -> None:
    """Refuse ``other`` unless it lies on ``ref``'s grid (shape, cell size, corner, CRS).

    Raises
    ------
    ParameterError
        Naming the first mismatch and the ``--resample`` way out.
    """
    a, b = ref.grid, other.grid
    tol = 1e-6 * a.cell_size_m
    problem = None
    if not math.isclose(a.cell_size_m, b.cell_size_m, rel_tol=1e-9):
        problem = f"cell size {b.cell_size_m:g} m vs {a.cell_size_m:g} m"
    elif a.shape != b.shape:
        problem = f"size {b.ncols} x {b.nrows} cells vs {a.ncols} x {a.nrows}"
    elif abs(a.x_west_m - b.x_west_m) > tol or abs(a.y_north_m - b.y_north_m) > tol:
        bx, by = b.x_south_west_m
        ax, ay = a.x_south_west_m
        problem = f"lower-left corner ({bx:g}, {by:g}) vs ({ax:g}, {ay:g})"
    elif not _same_crs(a.crs_wkt, b.crs_wkt):
        problem = f"CRS {_crs_name(b.crs_wkt or '')} vs {_crs_name(a.crs_wkt or '')}"
    if problem:
        raise ParameterError(
            f"{other_what} = {other.source!r} does not lie on the grid of {ref_what}: "
            f"{problem}; pass --resample to regrid it onto {ref_what}")


def resample_to(src: Raster, like: Grid, *, method: str = "bilinear") -> Raster:
    """Regrid ``src`` onto the grid ``like`` (rasterio.warp.reproject; NaN stays NODATA).

    When neither grid states a CRS both are taken to share one. Cells of ``like`` outside
    ``src`` come out NaN.
    """
    from rasterio.crs import CRS
    from rasterio.enums import Resampling
    from rasterio.warp import reproject

    try:
        resampling = Resampling[method]
    except KeyError:
        raise ParameterError(f"resampling method = {method!r} is unknown; valid: "
                             + ", ".join(m.name for m in Resampling)) from None
    src_crs = src.grid.crs_wkt or like.crs_wkt
    dst_crs = like.crs_wkt or src_crs
    dummy = CRS.from_epsg(3857)
    out = np.full(like.shape, np.nan)
    reproject(source=src.values, destination=out, src_transform=src.grid.transform,
              src_crs=CRS.from_user_input(src_crs) if src_crs else dummy,
              dst_transform=like.transform,
              dst_crs=CRS.from_user_input(dst_crs) if dst_crs else dummy,
              src_nodata=np.nan, dst_nodata=np.nan, resampling=resampling)
    return Raster(out, like, src.source + f" (resampled, {method})")


def fill_nodata_as_zero(raster: Raster, what: str) -> Raster:
    """NODATA cells of a forest raster mean no forest: set them to 0 and say how many."""
    n = raster.nodata_count
    if n == 0:
        return raster
    warnings.warn(f"{what}: {n} NODATA cells read as no forest (0)", PillarflowWarning,
                  stacklevel=2)
    return replace(raster, values=np.where(np.isnan(raster.values), 0.0, raster.values))


# ------------------------------------------------------------------ polygons

def rasterize_polygons(path: str | Path, grid: Grid, value: float, what: str) -> np.ndarray:
    """Burn the polygons of a GeoJSON file or an ESRI shapefile onto ``grid``.

    A cell belongs to a polygon when its centre lies inside it (rasterio.features.rasterize,
    ``all_touched=False``, GDAL's rule). Returns ``value`` inside and 0 outside.
    """
    from rasterio.features import rasterize

    path = Path(path)
    if not path.is_file():
        raise DataFormatError(f"{what} = {str(path)!r}: no such file")
    if path.suffix.lower() == ".shp":
        shapes = _shapefile_polygons(path, what)
    else:
        shapes = _geojson_polygons(path, what)
    if not shapes:
        raise ParameterError(f"{what} = {str(path)!r} holds no polygon")
    xy = np.concatenate([np.asarray(ring, float).reshape(-1, 2)[:, :2]
                         for g in shapes for ring in _rings(g)])
    gx0, gy0 = grid.x_south_west_m
    gx1, gy1 = gx0 + grid.ncols * grid.cell_size_m, grid.y_north_m
    if (xy[:, 0].max() <= gx0 or xy[:, 0].min() >= gx1 or xy[:, 1].max() <= gy0
            or xy[:, 1].min() >= gy1):
        raise ParameterError(
            f"{what} = {str(path)!r} lies outside the terrain: polygons span x "
            f"{xy[:, 0].min():g}..{xy[:, 0].max():g}, y {xy[:, 1].min():g}..{xy[:, 1].max():g}; "
            f"the terrain x {gx0:g}..{gx1:g}, y {gy0:g}..{gy1:g}")
    mask = rasterize([(g, 1) for g in shapes], out_shape=grid.shape, transform=grid.transform,
                     fill=0, all_touched=False, dtype="uint8")
    return np.where(mask == 1, float(value), 0.0)


def _rings(geom: dict) -> list:
    if geom["type"] == "Polygon":
        return list(geom["coordinates"])
    return [ring for poly in geom["coordinates"] for ring in poly]


def _geojson_polygons(path: Path, what: str) -> list[dict]:
    import json

    try:
        doc = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        raise DataFormatError(f"{what} = {str(path)!r} is not a GeoJSON file ({exc})") \
            from None
    geoms: list[dict] = []

    def visit(obj: object) -> None:
        if not isinstance(obj, dict):
            return
        kind = obj.get("type")
        if kind == "FeatureCollection":
            for f in obj.get("features", []):
                visit(f)
        elif kind == "Feature":
            visit(obj.get("geometry"))
        elif kind == "GeometryCollection":
            for g in obj.get("geometries", []):
                visit(g)
        elif kind in ("Polygon", "MultiPolygon"):
            geoms.append({"type": kind, "coordinates": obj["coordinates"]})

    visit(doc)
    return geoms


def _shapefile_polygons(path: Path, what: str) -> list[dict]:
    """Polygons (shape types 5, 15, 25) of an ESRI shapefile's ``.shp`` (ESRI 1998 spec).

    Each record's rings become one GeoJSON ``Polygon`` with all its rings; rasterize's
    even-odd rule then leaves holes (inner rings) empty whatever their winding.
    """
    import struct

    data = path.read_bytes()
    if len(data) < 100 or struct.unpack(">i", data[:4])[0] != 9994:
        raise DataFormatError(f"{what} = {str(path)!r} is not an ESRI shapefile")
    shape_type = struct.unpack("<i", data[32:36])[0]
    if shape_type not in (5, 15, 25):
        raise DataFormatError(f"{what} = {str(path)!r} holds shape type {shape_type}, "
                              "not polygons (5, 15 or 25)")
    geoms = []
    pos = 100
    while pos + 8 <= len(data):
        length = struct.unpack(">i", data[pos + 4:pos + 8])[0] * 2
        rec = data[pos + 8:pos + 8 + length]
        pos += 8 + length
        if len(rec) < 44 or struct.unpack("<i", rec[:4])[0] == 0:
            continue  # null shape
        n_parts, n_points = struct.unpack("<2i", rec[36:44])
        parts = list(struct.unpack(f"<{n_parts}i", rec[44:44 + 4 * n_parts])) + [n_points]
        off = 44 + 4 * n_parts
        pts = np.frombuffer(rec[off:off + 16 * n_points], dtype="<f8").reshape(-1, 2)
        rings = [pts[parts[i]:parts[i + 1]].tolist() for i in range(n_parts)]
        geoms.append({"type": "Polygon", "coordinates": rings})
    return geoms


# ------------------------------------------------------------------ writing

def write_raster(path: str | Path, values: np.ndarray, grid: Grid, *,
                 nodata: float = NODATA_OUT, description: str | None = None,
                 units: str | None = None) -> Path:
    """Write ``values`` (NaN = NODATA) on ``grid`` as ESRI ASCII (``.asc``) or GeoTIFF.

    The ASCII grid gets a ``.prj`` beside it when the grid has a CRS; the GeoTIFF (float32,
    deflate) carries the CRS and transform itself, and ``description`` (the band's
    description, GDAL ``GetDescription``) and ``units`` (the band's ``units`` tag and GDAL
    unit type, UDUNITS spelling: ``m``, ``m s-1``, ``kPa``) when given. ESRI ASCII grids
    have no place for either.
    """
    path = Path(path)
    values = np.asarray(values, dtype=np.float64)
    if values.shape != grid.shape:
        raise ParameterError(f"raster of shape {values.shape} written on a grid of shape "
                             f"{grid.shape}")
    if path.suffix.lower() in ASCII_SUFFIXES:
        _write_ascii(path, values, grid, nodata)
    else:
        _write_geotiff(path, values, grid, nodata, description=description, units=units)
    return path


def _write_ascii(path: Path, values: np.ndarray, grid: Grid, nodata: float) -> None:
    x0, y0 = grid.x_south_west_m
    out = np.where(np.isfinite(values), values, nodata)
    with path.open("w", encoding="ascii") as fh:
        fh.write(f"ncols {grid.ncols}\nnrows {grid.nrows}\nxllcorner {x0!r}\n"
                 f"yllcorner {y0!r}\ncellsize {grid.cell_size_m!r}\n"
                 f"NODATA_value {nodata:g}\n")
        np.savetxt(fh, out, fmt="%.7g", delimiter=" ")
    if grid.crs_wkt:
        path.with_suffix(".prj").write_text(grid.crs_wkt + "\n")


def _write_geotiff(path: Path, values: np.ndarray, grid: Grid, nodata: float, *,
                   description: str | None = None, units: str | None = None) -> None:
    import rasterio
    from rasterio.crs import CRS

    crs = None
    if grid.crs_wkt:
        try:
            crs = CRS.from_user_input(grid.crs_wkt)
        except Exception:  # noqa: BLE001 - keep the raster, drop a CRS GDAL cannot parse
            crs = None
    out = np.where(np.isfinite(values), values, nodata).astype(np.float32)
    with rasterio.open(path, "w", driver="GTiff", height=grid.nrows, width=grid.ncols,
                       count=1, dtype="float32", crs=crs, transform=grid.transform,
                       nodata=nodata, compress="deflate") as dst:
        dst.write(out, 1)
        if description:
            dst.set_band_description(1, description)
        if units:
            dst.set_band_unit(1, units)
            dst.update_tags(1, units=units)
