"""What a PATH given to ``pillarflow explore`` is, and its contents read for the views.

Kinds (detected from the files, never from the name alone):

============  ==========================================================================
kind          recognised by
============  ==========================================================================
terrain       a folder holding ``terrain_run.nc`` (``simulate terrain --out``), or that file
lab           a NetCDF file whose variables include ``mass_kg`` and ``h_m`` (``simulate lab``)
ensemble      a folder holding ``ensemble_maps.nc`` or ``manifest.json`` + ``summary.json``
reproduce     a folder holding ``fits.json`` or ``flow.csv`` (``reproduce --out``)
fits          a JSON file holding a fit result (``fit flow --json``, ``fits.json``)
flow          a CSV flow table (``chi_per_cm2, theta_deg, h_over_d, Q_tilde``)
============  ==========================================================================

Anything else raises :class:`~pillarflow.errors.ParameterError` naming the path and the
kinds accepted (the CLI turns it into one line and exit status 2).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataFormatError, ParameterError, PillarflowError

KINDS = ("terrain", "lab", "ensemble", "reproduce", "fits", "flow")
"""Every kind of PATH the explorer reads."""

_VALID = ("a `simulate terrain` output folder (or its terrain_run.nc), a `simulate lab` "
          "NetCDF, an ensemble output folder, a `reproduce` output folder, a fits.json or a "
          "flow-table CSV")


@dataclass
class TerrainRun:
    """One terrain run as the terrain view needs it (arrays with row 0 north, SI units).

    ``x_m``/``y_m`` are the cell centres (``y_m`` decreasing: row 0 is north). Snapshots
    ``snap_h_m``/``snap_speed_m_s`` have shape (n, ny, nx). ``release_m``, ``forest_nd_per_m``
    are None when the case could not be re-read. ``path_xy_m`` is the runout path (k, 2).
    """

    name: str
    x_m: np.ndarray
    y_m: np.ndarray
    cell_size_m: float
    elevation_m: np.ndarray
    fields: dict[str, np.ndarray]
    snap_time_s: np.ndarray
    snap_h_m: np.ndarray
    snap_speed_m_s: np.ndarray
    summary: dict[str, Any]
    flow_density_kg_m3: float
    release_m: np.ndarray | None = None
    forest_nd_per_m: np.ndarray | None = None
    forest_stems_per_m2: np.ndarray | None = None
    tree_diameter_m: np.ndarray | None = None
    path_xy_m: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def shape(self) -> tuple[int, int]:
        return self.elevation_m.shape  # type: ignore[return-value]

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int] | None:
        """(row, column) of the cell holding the point (x, y) (m), or None outside."""
        dx = self.cell_size_m
        col = int(math.floor((x_m - (self.x_m[0] - dx / 2)) / dx))
        row = int(math.floor(((self.y_m[0] + dx / 2) - y_m) / dx))
        ny, nx = self.shape
        if 0 <= row < ny and 0 <= col < nx:
            return row, col
        return None


@dataclass
class LabRun:
    """A virtual lab run (``simulate lab`` NetCDF): record, snapshots and summary."""

    name: str
    time_s: np.ndarray
    mass_kg: np.ndarray
    mass_read_kg: np.ndarray | None
    h_center_m: np.ndarray
    x_m: np.ndarray
    snap_time_s: np.ndarray
    snap_h_m: np.ndarray  # (n, nx): mean across y
    attrs: dict[str, Any]

    @property
    def summary(self) -> dict[str, Any]:
        return {k[len("summary_"):]: _plain(v) for k, v in self.attrs.items()
                if k.startswith("summary_")}


@dataclass
class Ensemble:
    """An ensemble output folder: maps, scalar CDFs and the summary document."""

    name: str
    x_m: np.ndarray | None
    y_m: np.ndarray | None
    maps: dict[str, np.ndarray]
    cdfs: dict[str, np.ndarray]
    summary: dict[str, Any]
    member_fields: dict[str, np.ndarray] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


@dataclass
class Loaded:
    """Everything read from the PATHs, by kind."""

    terrain: list[TerrainRun] = field(default_factory=list)
    lab: list[LabRun] = field(default_factory=list)
    ensemble: list[Ensemble] = field(default_factory=list)
    flow: list[Any] = field(default_factory=list)  # pillarflow.fitting.FlowData
    posterior: list[Any] = field(default_factory=list)  # ensemble.distributions.Posterior
    sources: list[tuple[str, str]] = field(default_factory=list)  # (kind, path)


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    return v


def detect_kind(path: str | Path) -> str:
    """The kind of ``path`` (one of :data:`KINDS`); ParameterError when it is none."""
    p = Path(path)
    if not p.exists():
        raise ParameterError(f"PATH = {str(path)!r} does not exist; valid: {_VALID}")
    if p.is_dir():
        if (p / "terrain_run.nc").is_file():
            return "terrain"
        if (p / "ensemble_maps.nc").is_file() or ((p / "manifest.json").is_file()
                                                  and (p / "summary.json").is_file()):
            return "ensemble"
        if (p / "fits.json").is_file() or (p / "flow.csv").is_file():
            return "reproduce"
        raise ParameterError(f"PATH = {str(path)!r} is a folder with none of terrain_run.nc, "
                             f"ensemble_maps.nc, fits.json, flow.csv; valid: {_VALID}")
    suffix = p.suffix.lower()
    if suffix in (".nc", ".nc4", ".h5"):
        names = _netcdf_names(p)
        if "snapshot_thickness_m" in names and "peak_thickness_m" in names:
            return "terrain"
        if "mass_kg" in names and "h_m" in names:
            return "lab"
        raise ParameterError(f"PATH = {str(path)!r} is a NetCDF file of neither a terrain run "
                             f"nor a lab run (variables: {', '.join(sorted(names)[:8])}); "
                             f"valid: {_VALID}")
    if suffix == ".json":
        return "fits"
    if suffix == ".csv":
        return "flow"
    raise ParameterError(f"PATH = {str(path)!r} is of no kind the explorer reads; valid: {_VALID}")


def _netcdf_names(path: Path) -> set[str]:
    import xarray as xr

    try:
        with xr.open_dataset(path, engine="h5netcdf") as ds:
            return set(ds.data_vars)
    except (OSError, ValueError) as exc:
        raise DataFormatError(f"PATH = {str(path)!r} is not a readable NetCDF file "
                              f"({type(exc).__name__}: {exc})") from None


def load_paths(paths: list[str]) -> Loaded:
    """Read every PATH (see the module table); the first error stops with its message."""
    out = Loaded()
    for raw in paths:
        kind = detect_kind(raw)
        p = Path(raw)
        out.sources.append((kind, str(p)))
        if kind == "terrain":
            out.terrain.append(load_terrain(p))
        elif kind == "lab":
            out.lab.append(load_lab(p))
        elif kind == "ensemble":
            out.ensemble.append(load_ensemble(p))
        elif kind == "fits":
            out.posterior.append(load_fits(p))
        elif kind == "flow":
            out.flow.append(load_flow(p))
        elif kind == "reproduce":
            if (p / "flow.csv").is_file():
                out.flow.append(load_flow(p / "flow.csv"))
            if (p / "fits.json").is_file():
                try:
                    out.posterior.append(load_fits(p / "fits.json"))
                except PillarflowError:
                    pass  # a reproduce run whose flow fit failed: its data still show
    return out


def load_flow(path: Path) -> Any:
    from ..fitting.io import read_flow_csv

    return read_flow_csv(path)


def load_fits(path: Path) -> Any:
    """The flow fit's posterior of a fits.json (the inertial fit when there are several)."""
    import warnings

    from ..ensemble.posterior import load_posterior

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_posterior(path)


def load_terrain(path: Path) -> TerrainRun:
    """Read a ``simulate terrain`` output (its folder, or its terrain_run.nc)."""
    import xarray as xr

    folder = path if path.is_dir() else path.parent
    nc = path / "terrain_run.nc" if path.is_dir() else path
    with xr.open_dataset(nc, engine="h5netcdf") as ds:
        ds.load()
        fields = {k: np.asarray(ds[k].values, dtype=float) for k in
                  ("peak_thickness_m", "peak_speed_m_s", "peak_pressure_kPa",
                   "travel_time_s", "final_thickness_m") if k in ds}
        summary = json.loads(ds.attrs.get("summary_json", "{}") or "{}")
        run = TerrainRun(
            name=folder.name if path.is_dir() else path.stem,
            x_m=np.asarray(ds["x_m"].values, float), y_m=np.asarray(ds["y_m"].values, float),
            cell_size_m=float(ds.attrs.get("cell_size_m",
                                           abs(float(ds["x_m"][1] - ds["x_m"][0])))),
            elevation_m=np.asarray(ds["elevation_m"].values, float), fields=fields,
            snap_time_s=np.asarray(ds["snapshot_time_s"].values, float),
            snap_h_m=np.asarray(ds["snapshot_thickness_m"].values, np.float32),
            snap_speed_m_s=np.asarray(ds["snapshot_speed_m_s"].values, np.float32),
            summary=summary, flow_density_kg_m3=200.0)
    tt = run.fields.get("travel_time_s")
    if tt is not None:
        run.fields["travel_time_s"] = np.where(tt < 0, np.nan, tt)  # NODATA -9999
    _terrain_case(run, folder)
    gj = folder / "path.geojson"
    if gj.is_file():
        try:
            geom = json.loads(gj.read_text())
            geom = geom.get("geometry", geom) if isinstance(geom, dict) else {}
            xy = np.asarray(geom.get("coordinates", []), dtype=float)
            if xy.ndim == 2 and xy.shape[1] >= 2:
                run.path_xy_m = xy[:, :2]
        except (ValueError, TypeError, AttributeError):
            run.notes.append("path.geojson could not be read")
    if run.release_m is None and run.snap_time_s.size and run.snap_time_s[0] == 0.0:
        run.release_m = np.asarray(run.snap_h_m[0], float)  # the state at t = 0
    return run


def _terrain_case(run: TerrainRun, folder: Path) -> None:
    """Release, forest and flow density from the run's case.toml (best effort)."""
    case_path = folder / "case.toml"
    if not case_path.is_file():
        run.notes.append("no case.toml: forest not shown")
        return
    try:
        from ..terrain.case import read_case

        case = read_case(case_path)
        if getattr(case, "flow_density_kg_m3", None):
            run.flow_density_kg_m3 = float(case.flow_density_kg_m3)
        inputs = case.load()
        if inputs.elevation_m.shape == run.shape:
            run.release_m = np.asarray(inputs.release_thickness_m, float)
            nd = inputs.forest_nd_per_m
            run.forest_nd_per_m = None if nd is None else np.asarray(nd, float)
            forest = inputs.forest
            if forest is not None and forest.stems_per_m2 is not None \
                    and forest.diameter_m is not None:
                run.forest_stems_per_m2 = np.broadcast_to(np.asarray(
                    forest.stems_per_m2, float), run.shape).copy()
                run.tree_diameter_m = np.broadcast_to(np.asarray(
                    forest.diameter_m, float), run.shape).copy()
    except (PillarflowError, OSError, ValueError, TypeError) as exc:
        run.notes.append(f"case.toml not re-read ({exc}); forest not shown")


def load_lab(path: Path) -> LabRun:
    """Read a ``simulate lab`` NetCDF."""
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        ds.load()
        h = np.asarray(ds["h_m"].values, float)
        if h.ndim == 3:
            h = h.mean(axis=1)
        return LabRun(
            name=path.stem, time_s=np.asarray(ds["time_s"].values, float),
            mass_kg=np.asarray(ds["mass_kg"].values, float),
            mass_read_kg=(np.asarray(ds["mass_read_kg"].values, float)
                          if "mass_read_kg" in ds else None),
            h_center_m=np.asarray(ds["h_center_m"].values, float),
            x_m=np.asarray(ds["x_m"].values, float),
            snap_time_s=np.asarray(ds["snapshot_time_s"].values, float), snap_h_m=h,
            attrs={k: _plain(v) for k, v in ds.attrs.items()})


def load_ensemble(path: Path) -> Ensemble:
    """Read an ensemble output folder (maps, ``*_cdf.csv``, ``summary.json``)."""
    import xarray as xr

    maps: dict[str, np.ndarray] = {}
    x = y = None
    nc = path / "ensemble_maps.nc"
    if nc.is_file():
        with xr.open_dataset(nc, engine="h5netcdf") as ds:
            ds.load()
            for k, v in ds.data_vars.items():
                if v.ndim == 2:
                    maps[k] = np.asarray(v.values, float)
            dims = next((v.dims for v in ds.data_vars.values() if v.ndim == 2), None)
            if dims is not None:
                y = np.asarray(ds[dims[0]].values, float) if dims[0] in ds.coords else None
                x = np.asarray(ds[dims[1]].values, float) if dims[1] in ds.coords else None
    cdfs: dict[str, np.ndarray] = {}
    for f in sorted(path.glob("*_cdf.csv")):
        with f.open(newline="") as fh:
            rows = list(csv.reader(fh))
        try:
            vals = np.asarray([float(r[0]) for r in rows[1:] if r and r[0] != ""], float)
        except ValueError:
            continue
        cdfs[f.name[:-len("_cdf.csv")]] = vals[np.isfinite(vals)]
    summary: dict[str, Any] = {}
    sj = path / "summary.json"
    if sj.is_file():
        try:
            summary = json.loads(sj.read_text())
        except ValueError:
            summary = {}
    ens = Ensemble(path.name, x, y, maps, cdfs, summary)
    _member_fields(ens, path / "members")
    return ens


MAX_MEMBER_BYTES = 512 * 2**20
"""Most bytes of member fields read for the threshold control (beyond: fixed thresholds)."""


def _member_fields(ens: Ensemble, folder: Path) -> None:
    """Every done member's stored fields (``members/chunk_*/<field>.npy``), stacked."""
    if not folder.is_dir():
        return
    chunks = sorted(folder.glob("chunk_*"))
    parts: dict[str, list[np.ndarray]] = {}
    total = 0
    for d in chunks:
        try:
            records = json.loads((d / "records.json").read_text())
        except (OSError, ValueError):
            continue
        done = np.asarray([r.get("status") == "done" for r in records], bool)
        for f in sorted(d.glob("*.npy")):
            arr = np.load(f, mmap_mode="r", allow_pickle=False)
            if arr.ndim != 3 or arr.shape[0] != done.size:
                continue
            total += int(arr[done].nbytes)
            if total > MAX_MEMBER_BYTES:
                ens.notes.append("member fields larger than 512 MiB: the threshold control "
                                 "offers the ensemble's own thresholds only")
                ens.member_fields = {}
                return
            parts.setdefault(f.stem, []).append(np.asarray(arr[done], np.float32))
    ens.member_fields = {k: np.concatenate(v) for k, v in parts.items()
                         if sum(a.shape[0] for a in v) > 0}
