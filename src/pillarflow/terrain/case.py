"""A terrain case: every input and parameter of one field run, as a TOML file.

:class:`TerrainCase` records the files (or numbers) and the parameters of a run;
:meth:`TerrainCase.to_toml` writes it (a run writes ``case.toml`` into its output folder)
and :func:`read_case` reads it back, so ``pillarflow simulate terrain --case case.toml``
repeats the run. :meth:`TerrainCase.load` reads the rasters onto the terrain's grid and
returns :class:`CaseInputs`, the arrays the solver takes, with the forest reduced to
n D [m⁻¹] (and to n [m⁻²] and D [m] where these were given apart).

Forest inputs (one of):

- ``forest_nd_per_m`` — the product n D [m⁻¹] (a raster or a number);
- ``forest_stems_per_ha`` or ``forest_stems_per_m2`` with ``tree_diameter_m`` or
  ``tree_diameter_cm`` — each a raster or a number; n [m⁻²] = stems/ha ÷ 10⁴;
- ``forest_mask`` (a 0/1 raster, AvaFrame's style) with the numbers ``stems_per_ha`` and
  ``tree_diameter_m``.

NODATA in a forest raster means no forest there (a warning gives the count); a diameter
raster under ``tree_diameter_m`` whose trees exceed 3 m is refused as centimetres (and one
under ``tree_diameter_cm`` whose trees are all below 1.5 cm as metres).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataFormatError, ParameterError

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from .rasters import (
    Grid,
    Raster,
    fill_nodata_as_zero,
    rasterize_polygons,
    read_raster,
    require_same_grid,
    resample_to,
)

POLYGON_SUFFIXES = (".geojson", ".json", ".shp")
"""Release files read as polygons (the rest are rasters of thickness)."""

MAX_TREE_DIAMETER_M = 3.0
"""Largest trunk diameter taken as metres; larger values are refused as centimetres."""

MIN_TREE_DIAMETER_CM = 1.5
"""A diameter raster in cm whose largest tree is below this is refused as metres."""

FOREST_KEYS = ("forest_nd_per_m", "forest_stems_per_ha", "forest_stems_per_m2",
               "tree_diameter_m", "tree_diameter_cm", "forest_mask", "stems_per_ha")

Spec = str | float | None
"""A raster file (path as text) or a uniform number."""


@dataclass(frozen=True, slots=True, kw_only=True)
class TerrainCase:
    """Inputs and parameters of one terrain run (see the module for the forest).

    Paths are stored as given; a case read from a file resolves relative paths against the
    file's folder. ``friction_params`` holds the law's parameters by their unit-suffixed
    names (``mu``, ``xi_m_s2``, ...); ``demo`` builds the generated path of
    :mod:`pillarflow.terrain.demo` instead of reading ``dem`` and ``release``.
    """

    dem: str | None = None
    release: str | None = None
    release_thickness_m: float | None = None
    dem_nodata: float | None = None
    dem_nodata_outside: bool = False
    demo: bool = False
    demo_cell_size_m: float | None = None
    forest_nd_per_m: Spec = None
    forest_stems_per_ha: Spec = None
    forest_stems_per_m2: Spec = None
    tree_diameter_m: Spec = None
    tree_diameter_cm: Spec = None
    forest_mask: str | None = None
    stems_per_ha: float | None = None
    forest_drag: str = "paper"
    friction: str = "voellmy"
    friction_params: dict[str, float] = field(default_factory=dict)
    mu_raster: str | None = None
    xi_raster: str | None = None
    flow_density_kg_m3: float = 200.0
    t_end_s: float = 400.0
    ke_stop_fraction: float = 0.01
    breakage_modulus_of_rupture_pa: float | None = None
    detrainment_k_pa: float | None = None
    resample: str | None = None
    path_line: str | None = None
    path_half_width_m: float | None = None
    pressure_threshold_kPa: float = 1.0
    snapshot_every_s: float = 10.0
    cfl: float | None = None
    order: int | None = None
    h_dry_m: float | None = None
    arrival_thickness_m: float | None = None
    g_m_s2: float | None = None
    curvature: str = "full"
    earth_pressure_coefficient: float = 1.0

    # ------------------------------------------------------------- validation
    def check(self) -> TerrainCase:
        """Raise :class:`ParameterError` for a value out of range or inputs that conflict."""
        check_types(self)
        if not self.demo and (self.dem is None or self.release is None):
            missing = "--dem" if self.dem is None else "--release"
            raise ParameterError(f"{missing} is required (or --demo, or --case FILE)")
        for name, (low, high) in PHYSICAL_RANGES.items():
            v = getattr(self, name)
            if v is not None:
                _in_range(name, v, low, high)
        for name, v in self.friction_params.items():
            if name in FRICTION_RANGES:
                _in_range(name, v, *FRICTION_RANGES[name])
        if self.snapshot_every_s is not None and math.isfinite(self.t_end_s):
            n_snap = self.t_end_s / self.snapshot_every_s
            if n_snap > MAX_SNAPSHOTS:
                raise ParameterError(
                    f"snapshot_every_s = {self.snapshot_every_s!r} gives {n_snap:.3g} snapshots "
                    f"over t_end_s = {self.t_end_s!r}; at most {MAX_SNAPSHOTS:g} (each is a "
                    "raster kept in memory): valid range: snapshot_every_s >= "
                    f"{self.t_end_s / MAX_SNAPSHOTS:g}")
        if self.curvature not in ("full", "none"):
            raise ParameterError(f"curvature = {self.curvature!r}; valid choices: full, none")
        if not (math.isfinite(self.earth_pressure_coefficient)
                and 0.0 <= self.earth_pressure_coefficient <= 10.0):
            raise ParameterError(f"earth_pressure_coefficient = "
                                 f"{self.earth_pressure_coefficient!r} is out of range; "
                                 "valid range: 0 <= earth_pressure_coefficient <= 10")
        _positive("flow_density_kg_m3", self.flow_density_kg_m3)
        _positive("t_end_s", self.t_end_s)
        if not 0 <= self.ke_stop_fraction < 1:
            raise ParameterError(f"ke_stop_fraction = {self.ke_stop_fraction!r} is out of "
                                 "range; valid range: 0 <= ke_stop_fraction < 1")
        _positive("pressure_threshold_kPa", self.pressure_threshold_kPa)
        _positive("snapshot_every_s", self.snapshot_every_s)
        if self.release_thickness_m is not None:
            _positive("release_thickness_m", self.release_thickness_m)
        if self.path_half_width_m is not None:
            _positive("path_half_width_m", self.path_half_width_m)
        if self.demo_cell_size_m is not None:
            _positive("demo_cell_size_m", self.demo_cell_size_m)
        for name in ("breakage_modulus_of_rupture_pa", "detrainment_k_pa", "cfl", "h_dry_m",
                     "arrival_thickness_m", "g_m_s2"):
            v = getattr(self, name)
            if v is not None:
                _positive(name, v)
        if self.order is not None and (isinstance(self.order, bool)
                                       or self.order not in (1, 2)):
            raise ParameterError(f"order = {self.order!r} is not valid; valid choices: 1 "
                                 "(first order), 2 (MUSCL + Heun)")
        self._check_forest_combination()
        return self

    def _check_forest_combination(self) -> None:
        given = {k for k in FOREST_KEYS if getattr(self, k) is not None}
        flag = {k: "--" + k.replace("_", "-") for k in FOREST_KEYS}
        if not given:
            return
        if "forest_nd_per_m" in given:
            extra = given - {"forest_nd_per_m", "tree_diameter_m", "tree_diameter_cm"}
            if extra or len(given) > 2:
                raise ParameterError("--forest-nd-per-m gives the forest alone (a diameter "
                                     "may go with it, for tree breakage); drop "
                                     + ", ".join(flag[k] for k in sorted(given - {
                                         "forest_nd_per_m"})))
            return
        if "forest_mask" in given:
            if "stems_per_ha" not in given or "tree_diameter_m" not in given:
                raise ParameterError("--forest-mask needs --stems-per-ha N and "
                                     "--tree-diameter-m D (numbers)")
            extra = given - {"forest_mask", "stems_per_ha", "tree_diameter_m"}
            if extra:
                raise ParameterError("--forest-mask is given with "
                                     + ", ".join(flag[k] for k in sorted(extra)))
            return
        if "stems_per_ha" in given:
            raise ParameterError("--stems-per-ha N goes with --forest-mask; for a density "
                                 "raster use --forest-stems-per-ha")
        dens = given & {"forest_stems_per_ha", "forest_stems_per_m2"}
        diam = given & {"tree_diameter_m", "tree_diameter_cm"}
        if len(dens) > 1:
            raise ParameterError("give one of --forest-stems-per-ha, --forest-stems-per-m2")
        if len(diam) > 1:
            raise ParameterError("give one of --tree-diameter-m, --tree-diameter-cm")
        if dens and not diam:
            raise ParameterError(f"{flag[dens.pop()]} needs --tree-diameter-m or "
                                 "--tree-diameter-cm")
        if diam and not dens:
            raise ParameterError(f"{flag[diam.pop()]} needs --forest-stems-per-ha or "
                                 "--forest-stems-per-m2 (or --forest-nd-per-m alone)")

    # ------------------------------------------------------------- files
    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def to_toml(self) -> str:
        """The case as TOML: top-level keys, then ``[friction_params]``. ``None`` is left out."""
        lines = ["# pillarflow terrain case: `pillarflow simulate terrain --case THIS_FILE`",
                 "# re-runs it. Paths are relative to this file's folder or absolute."]
        d = self.to_dict()
        params = d.pop("friction_params")
        for key, value in d.items():
            if value is not None:
                lines.append(f"{key} = {_toml_value(value)}")
        lines.append("")
        lines.append("[friction_params]")
        for key, value in params.items():
            lines.append(f"{key} = {_toml_value(value)}")
        return "\n".join(lines) + "\n"

    def with_absolute_paths(self, base: Path | None = None) -> TerrainCase:
        """Paths resolved against ``base`` (default: the working folder), numbers kept."""
        base = Path.cwd() if base is None else Path(base)
        changes = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in _PATH_KEYS and isinstance(v, str) and not _is_number(v):
                changes[f.name] = str((base / Path(v).expanduser()).resolve())
        return replace(self, **changes)

    # ------------------------------------------------------------- loading
    def load(self) -> CaseInputs:
        """Read every raster onto the terrain's grid and check it (see the module)."""
        self.check()
        notes: list[str] = []
        if self.demo:
            from .demo import demo_inputs

            dem, release = demo_inputs(self.demo_cell_size_m)
            if self.release_thickness_m is not None:
                release = replace(release, values=np.where(
                    release.values > 0, self.release_thickness_m, 0.0))
        else:
            dem = read_raster(self.dem, "--dem")
            if self.dem_nodata is not None:
                dem = replace(dem, values=np.where(dem.values == self.dem_nodata, np.nan,
                                                   dem.values))
            else:
                _note_zero_edges(dem, notes)
            release = self._load_release(dem)
        dem, outside = terrain_domain(dem, notes, allow_outside=self.dem_nodata_outside)
        _check_release(release, dem)
        if outside is not None and np.any(release.values[outside] > 0):
            raise ParameterError(f"--release = {release.source!r} lies partly on NODATA "
                                 "terrain (outside the domain)")
        forest = self._load_forest(dem, notes)
        if forest is None and self.demo:
            from .demo import demo_forest

            forest = ForestInputs.from_n_d(*demo_forest(dem.grid))
            notes.append("demo forest band: 800 stems/ha of 0.25 m trunks")
        mu = xi = None
        if self.mu_raster is not None:
            mu = self._on_grid(self.mu_raster, "--mu-raster", dem)
            _check_finite_nonneg(mu, "--mu-raster")
        if self.xi_raster is not None:
            xi = self._on_grid(self.xi_raster, "--xi-raster", dem)
            _check_finite_nonneg(xi, "--xi-raster", strict=True)
        return CaseInputs(grid=dem.grid, elevation_m=dem.values,
                          release_thickness_m=release.values, forest=forest,
                          mu=None if mu is None else mu.values,
                          xi_m_s2=None if xi is None else xi.values, notes=tuple(notes),
                          outside_mask=outside)

    def load_forest(self, dem: Raster) -> tuple[ForestInputs | None, list[str]]:
        """Only the forest, on ``dem``'s grid (no release needed), and the notes said."""
        self._check_forest_combination()
        notes: list[str] = []
        return self._load_forest(dem, notes), notes

    def _diameter_m(self, get: Any) -> np.ndarray:
        """The diameter raster in metres, with the unit checks of the module."""
        if self.tree_diameter_m is not None:
            d = get("tree_diameter_m").values
            _check_diameter_m(float(d.max()), "--tree-diameter-m")
            return d
        d_cm = get("tree_diameter_cm").values
        positive = d_cm[d_cm > 0]
        if positive.size and positive.max() < MIN_TREE_DIAMETER_CM:
            raise ParameterError(
                f"--tree-diameter-cm = {self.tree_diameter_cm!r}: the largest tree is "
                f"{positive.max():g} cm; these look like metres: use --tree-diameter-m")
        return d_cm / 100.0

    def _on_grid(self, spec: Spec, what: str, dem: Raster) -> Raster:
        """A raster file on the DEM's grid (resampled if asked), or a uniform number."""
        if isinstance(spec, (int, float)) or _is_number(spec):
            value = float(spec)
            if not math.isfinite(value):
                raise ParameterError(f"{what} = {spec!r} is not finite")
            return Raster(np.full(dem.grid.shape, value), dem.grid, f"{value:g}")
        r = read_raster(spec, what)
        if self.resample:
            try:
                require_same_grid(dem, r, "--dem", what)
            except ParameterError:
                r = resample_to(r, dem.grid, method=self.resample)
        else:
            require_same_grid(dem, r, "--dem", what)
        return r

    def _load_release(self, dem: Raster) -> Raster:
        path = Path(self.release)
        if path.suffix.lower() in POLYGON_SUFFIXES:
            if self.release_thickness_m is None:
                raise ParameterError(f"--release = {self.release!r} is a polygon file; give "
                                     "its thickness with --release-thickness-m H")
            values = rasterize_polygons(path, dem.grid, self.release_thickness_m, "--release")
            return Raster(values, dem.grid, self.release)
        r = self._on_grid(self.release, "--release", dem)
        values = np.where(np.isnan(r.values), 0.0, r.values)
        if self.release_thickness_m is not None:
            values = np.where(values > 0, self.release_thickness_m, 0.0)
        return replace(r, values=values)

    def _load_forest(self, dem: Raster, notes: list[str]) -> ForestInputs | None:
        def get(key: str) -> Raster:
            what = "--" + key.replace("_", "-")
            r = self._on_grid(getattr(self, key), what, dem)
            r = fill_nodata_as_zero(r, what)
            if np.any(r.values < 0):
                bad = float(r.values[r.values < 0].min())
                raise ParameterError(f"{what} = {r.source!r} has negative values (min "
                                     f"{bad:g}); valid range: >= 0")
            return r

        if self.forest_nd_per_m is not None:
            nd = get("forest_nd_per_m").values
            if np.any(nd > MAX_ND_PER_M):
                raise ParameterError(
                    f"--forest-nd-per-m = {self.forest_nd_per_m!r}: n D reaches "
                    f"{float(nd.max()):.3g} 1/m; valid range: 0 <= n D <= {MAX_ND_PER_M:g} 1/m "
                    "(trunks of 0.1 m would touch; forests are below 0.1 1/m)")
            notes.append("forest given as n D [1/m]")
            diam = self._diameter_m(get) if (self.tree_diameter_m is not None
                                             or self.tree_diameter_cm is not None) else None
            return ForestInputs(nd_per_m=nd, diameter_m=diam)
        if self.forest_mask is not None:
            mask = get("forest_mask").values
            if not np.all(np.isin(mask, (0.0, 1.0))):
                raise ParameterError(f"--forest-mask = {self.forest_mask!r} holds values other "
                                     "than 0 and 1 (a mask marks forest with 1)")
            _positive("stems_per_ha", self.stems_per_ha)
            d_m = _check_diameter_m(float(self.tree_diameter_m), "--tree-diameter-m")
            n = mask * (self.stems_per_ha / 1e4)
            notes.append(f"forest mask: {self.stems_per_ha:g} stems/ha of "
                         f"{d_m:g} m where the mask is 1")
            return ForestInputs.from_n_d(n, np.where(mask > 0, d_m, 0.0))
        if self.forest_stems_per_ha is not None:
            n = get("forest_stems_per_ha").values / 1e4
        elif self.forest_stems_per_m2 is not None:
            n = get("forest_stems_per_m2").values
        else:
            return None
        d = self._diameter_m(get)
        nd = n * d
        where_n_only = (n > 0) & (d == 0)
        if np.any(where_n_only):
            notes.append(f"{int(where_n_only.sum())} cells with stems but no diameter "
                         "carry no forest")
        return ForestInputs.from_n_d(n, d)


BOOL_KEYS = ("dem_nodata_outside", "demo")
"""Case keys that are booleans (``true``/``false`` in TOML; text is refused)."""

TEXT_KEYS = ("dem", "release", "forest_mask", "forest_drag", "friction", "mu_raster",
             "xi_raster", "resample", "path_line", "curvature")
"""Case keys that are text (paths and names; a number is refused)."""

SPEC_KEYS = ("forest_nd_per_m", "forest_stems_per_ha", "forest_stems_per_m2",
             "tree_diameter_m", "tree_diameter_cm")
"""Case keys that are a raster's path or a uniform number."""

INT_KEYS = ("order",)

PHYSICAL_RANGES: dict[str, tuple[float, float]] = {
    "flow_density_kg_m3": (1.0, 25_000.0),       # powder snow ~ 1 .. dense rock
    "t_end_s": (0.0, 1e7),
    "release_thickness_m": (0.0, 1000.0),
    "path_half_width_m": (0.0, 1e6),
    "demo_cell_size_m": (0.5, 400.0),            # the demo path is 1600 m x 400 m
    "pressure_threshold_kPa": (0.0, 1e6),
    "snapshot_every_s": (0.0, 1e7),
    "breakage_modulus_of_rupture_pa": (0.0, 1e10),
    "detrainment_k_pa": (0.0, 1e9),
    "stems_per_ha": (0.0, 1e6),
    "h_dry_m": (0.0, 1.0),
    "arrival_thickness_m": (0.0, 100.0),
    "g_m_s2": (0.01, 300.0),                     # params.RANGES: the Sun's surface is 274
    "cfl": (0.0, 0.5),                           # the solver's first-order 2-D limit
}
"""Open intervals (low, high] of the case's numbers: finite and physical (issue 22: a
density of 1e308 or g = 1e-300 ran to NaN or for ever with exit 0)."""

FRICTION_RANGES: dict[str, tuple[float, float]] = {
    "mu": (0.0, 10.0),               # tan 84 deg
    "xi_m_s2": (1.0, 1e6),           # Voellmy xi: 100 .. 10^4 m/s^2 in practice
    "delta_deg": (0.0, 90.0),
}
"""Ranges of friction parameters the terrain runs take (Voellmy, Coulomb)."""

MAX_SNAPSHOTS = 100_000
"""Most snapshots of one run (``t_end_s / snapshot_every_s``)."""

MAX_ABS_ELEVATION_M = 1e5
"""Largest |elevation| read as metres (the Earth spans -11 km .. 8.8 km)."""

MAX_ND_PER_M = 10.0
"""Largest n D [1/m]: trunks of 0.1 m would touch (n D^2 = 1); real forests are < 0.1."""


def _kind(value: Any) -> str:
    return ("a boolean" if isinstance(value, bool) else "text" if isinstance(value, str)
            else "a number" if isinstance(value, (int, float)) else type(value).__name__)


def check_types(case: TerrainCase) -> None:
    """Refuse a case key of the wrong type (a string is not a boolean or a number).

    Raises
    ------
    ParameterTypeError
        Naming the key, its value and the type it needs.
    """
    from ..errors import ParameterTypeError

    for f in fields(case):
        name, v = f.name, getattr(case, f.name)
        if v is None or name == "friction_params":
            continue
        if name in BOOL_KEYS:
            ok, want = isinstance(v, (bool, np.bool_)), "true or false"
        elif name in TEXT_KEYS:
            ok, want = isinstance(v, str), "text (a path or a name in quotes)"
        elif name in SPEC_KEYS:
            ok = isinstance(v, str) or (isinstance(v, (int, float))
                                        and not isinstance(v, bool))
            want = "a raster's path (text) or a number"
        elif name in INT_KEYS:
            ok = isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))
            want = "an integer"
        else:
            ok = (isinstance(v, (int, float, np.integer, np.floating))
                  and not isinstance(v, (bool, np.bool_)))
            want = "a number"
        if not ok:
            raise ParameterTypeError(f"{name} = {v!r:.60} is {_kind(v)}; {name} must be {want}")
    params = case.friction_params
    if not isinstance(params, dict):
        raise ParameterTypeError(f"friction_params = {params!r:.60} must be a table of numbers")
    for k, v in params.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise ParameterTypeError(f"friction_params.{k} = {v!r:.60} is {_kind(v)}; it must "
                                     "be a number")


def _in_range(name: str, value: Any, low: float, high: float) -> None:
    if not (math.isfinite(value) and low < value <= high):
        raise ParameterError(f"{name} = {value!r} is out of range; valid range: {low:g} < "
                             f"{name} <= {high:g}")


_PATH_KEYS = ("dem", "release", "forest_nd_per_m", "forest_stems_per_ha", "forest_stems_per_m2",
              "tree_diameter_m", "tree_diameter_cm", "forest_mask", "mu_raster", "xi_raster",
              "path_line")


@dataclass(frozen=True, slots=True)
class ForestInputs:
    """The forest on the grid: n D [m⁻¹], and n [m⁻²], D [m] when they were given apart."""

    nd_per_m: np.ndarray
    stems_per_m2: np.ndarray | None = None
    diameter_m: np.ndarray | None = None

    @classmethod
    def from_n_d(cls, n: np.ndarray, d: np.ndarray) -> ForestInputs:
        overlap = n * d**2
        if np.any(overlap >= 1.0):
            raise ParameterError(f"the forest has n D^2 = {overlap.max():.3g} >= 1 somewhere "
                                 "(trunks would overlap); check the units of the rasters")
        return cls(nd_per_m=np.where(d > 0, n * d, 0.0), stems_per_m2=n, diameter_m=d)

    @property
    def mask(self) -> np.ndarray:
        return self.nd_per_m > 0

    @property
    def stems_per_ha(self) -> np.ndarray | None:
        return None if self.stems_per_m2 is None else self.stems_per_m2 * 1e4


@dataclass(frozen=True, slots=True)
class CaseInputs:
    """The arrays of a case on the terrain's grid (row 0 north), ready for the solver."""

    grid: Grid
    elevation_m: np.ndarray
    release_thickness_m: np.ndarray
    forest: ForestInputs | None = None
    mu: np.ndarray | None = None
    xi_m_s2: np.ndarray | None = None
    notes: tuple[str, ...] = ()
    outside_mask: np.ndarray | None = None

    @property
    def cell_size_m(self) -> float:
        return self.grid.cell_size_m

    @property
    def forest_nd_per_m(self) -> np.ndarray | None:
        return None if self.forest is None else self.forest.nd_per_m


def read_case(path: str | Path) -> TerrainCase:
    """Read a case file written by :meth:`TerrainCase.to_toml` (or by hand).

    Unknown keys are refused, naming them and the valid ones; relative paths are taken
    from the case file's folder.
    """
    from .._fs import read_text

    path = Path(path)
    if not path.exists():
        raise DataFormatError(f"--case = {str(path)!r}: no such file")
    try:
        text = read_text(path, "case file (TOML)")
    except DataFormatError as exc:
        raise DataFormatError(f"--case: {exc}") from None
    try:
        doc = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        msg = " ".join(str(exc).split()) if not isinstance(exc, RecursionError) else \
            "nested too deeply"
        raise DataFormatError(f"--case = {str(path)!r} is not valid TOML ({msg})") from None
    valid = {f.name for f in fields(TerrainCase)}
    unknown = sorted(set(doc) - valid)
    if unknown:
        raise DataFormatError(f"--case = {str(path)!r}: unknown keys {', '.join(unknown)}; "
                              f"valid keys: {', '.join(sorted(valid))}")
    params = doc.get("friction_params", {})
    if not isinstance(params, dict):
        raise DataFormatError(f"--case = {str(path)!r}: friction_params must be a table")
    for k, v in params.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise DataFormatError(f"--case = {str(path)!r}: friction_params.{k} = {v!r:.40} "
                                  f"is {_kind(v)}; it must be a number")
    doc["friction_params"] = {str(k): float(v) for k, v in params.items()}
    try:
        case = TerrainCase(**doc)
    except TypeError as exc:
        raise DataFormatError(f"--case = {str(path)!r}: {exc}") from None
    from ..errors import ParameterTypeError

    try:
        check_types(case)
    except ParameterTypeError as exc:
        raise DataFormatError(f"--case = {str(path)!r}: {exc}") from None
    return case.with_absolute_paths(path.parent)


# ------------------------------------------------------------------ helpers

def _is_number(text: object) -> bool:
    if isinstance(text, (int, float)):
        return True
    try:
        float(str(text))
    except ValueError:
        return False
    return True


def _positive(name: str, value: float | None) -> None:
    if value is None or not (isinstance(value, (int, float)) and math.isfinite(value)
                             and value > 0):
        raise ParameterError(f"{name} = {value!r} is out of range; valid range: {name} > 0")


def _check_diameter_m(d_max: float, what: str) -> float:
    if d_max < 0:
        raise ParameterError(f"{what} = {d_max!r} is negative; valid range: >= 0")
    if d_max > MAX_TREE_DIAMETER_M:
        raise ParameterError(
            f"{what}: trees of {d_max:g} m are larger than {MAX_TREE_DIAMETER_M:g} m; these "
            "look like centimetres: use --tree-diameter-cm")
    return d_max


def terrain_domain(dem: Raster, notes: list[str], *, allow_outside: bool = False,
                   ) -> tuple[Raster, np.ndarray | None]:
    """Check the DEM's NODATA: an error, or (``allow_outside``) outside the domain.

    By default any NODATA (or NaN) in the terrain is an error. With ``allow_outside``
    (``--dem-nodata-outside``), NODATA cells connected (4-neighbours) to the grid's edge
    through NODATA are outside the domain (a DEM clipped to its area of interest): they take
    the elevation of the nearest valid cell (:func:`scipy.ndimage.distance_transform_edt`),
    so a flow reaching them leaves the domain over a flat-ish apron; the results there are
    written as NODATA and left out of the summary. NODATA enclosed by valid terrain stays
    an error.

    Returns the DEM (filled) and the mask of outside cells (None when there is none).
    """
    nan = np.isnan(dem.values)
    if not nan.any() or not allow_outside:
        _check_terrain(dem)
        return dem, None
    from scipy.ndimage import distance_transform_edt, label

    lab, _ = label(nan)
    edge = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    outside = np.isin(lab, edge[edge > 0])
    inner = Raster(np.where(outside, 0.0, dem.values), dem.grid, dem.source)
    if inner.nodata_count:
        rows, cols = np.nonzero(np.isnan(inner.values))
        raise ParameterError(
            f"--dem = {dem.source!r} has {inner.nodata_count} NODATA/NaN cells inside the "
            f"domain, enclosed by terrain (first at row {rows[0]}, column {cols[0]}); fill "
            "the terrain model there")
    _check_terrain(inner)
    if outside.all():
        raise ParameterError(f"--dem = {dem.source!r} holds no elevation (all NODATA)")
    idx = distance_transform_edt(nan, return_distances=False, return_indices=True)
    filled = dem.values[tuple(idx)]
    notes.append(f"warning: --dem: {int(outside.sum())} NODATA cells outside the domain "
                 "(connected to the grid's edge) take the nearest elevation; their results "
                 "are NODATA")
    return replace(dem, values=filled), outside


def _note_zero_edges(dem: Raster, notes: list[str]) -> None:
    """Say when cells of elevation 0 reach the grid's edge of a terrain far above 0 (a NODATA
    written as 0, as in the rotated Norwegian DEM's edge wedges)."""
    from scipy.ndimage import label

    zero = dem.values == 0.0
    if not zero.any() or not np.nanmedian(dem.values) > 100.0:
        return
    lab, _ = label(zero)
    edge = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    n = int(np.isin(lab, edge[edge > 0]).sum())
    if n:
        notes.append(f"warning: --dem: {n} cells of elevation 0 reach the grid's edge (NODATA "
                     "written as 0?); they are read as terrain; --dem-nodata 0 "
                     "--dem-nodata-outside reads them as outside the domain")


def _check_terrain(dem: Raster) -> None:
    n = dem.nodata_count
    if n:
        rows, cols = np.nonzero(np.isnan(dem.values))
        raise ParameterError(
            f"--dem = {dem.source!r} has {n} NODATA/NaN cells inside the domain (first at row "
            f"{rows[0]}, column {cols[0]}); fill the terrain model, or pass "
            "--dem-nodata-outside if NODATA marks the outside of a clipped DEM (reaching the "
            "grid's edge)")
    if not np.all(np.isfinite(dem.values)):
        raise ParameterError(f"--dem = {dem.source!r} has infinite elevations")
    big = np.abs(dem.values) > MAX_ABS_ELEVATION_M
    if np.any(big):
        rows, cols = np.nonzero(big)
        raise ParameterError(
            f"--dem = {dem.source!r} has elevations beyond {MAX_ABS_ELEVATION_M:g} m in "
            f"magnitude ({dem.values[rows[0], cols[0]]:.3g} at row {rows[0]}, column "
            f"{cols[0]}; {int(big.sum())} cells): an undeclared NODATA value? Declare it with "
            f"--dem-nodata; valid range: |z| <= {MAX_ABS_ELEVATION_M:g} m")


def _check_release(release: Raster, dem: Raster) -> None:
    v = release.values
    if np.any(~np.isfinite(v)):
        raise ParameterError(f"--release = {release.source!r} has non-finite thicknesses")
    if np.any(v < 0):
        raise ParameterError(f"--release = {release.source!r} has negative thicknesses "
                             f"(min {v.min():g} m); valid range: >= 0")
    if not np.any(v > 0):
        raise ParameterError(f"--release = {release.source!r} releases nothing: no cell of the "
                             f"terrain's grid ({dem.grid.describe()}) has a thickness > 0 "
                             "(empty release, or a release outside the terrain)")
    edge = np.zeros_like(v, dtype=bool)
    edge[[0, -1], :] = True
    edge[:, [0, -1]] = True
    if np.any((v > 0) & edge):
        raise ParameterError(f"--release = {release.source!r} touches the edge of the terrain "
                             "(part of it may lie outside); keep it inside the domain")


def _check_finite_nonneg(r: Raster, what: str, *, strict: bool = False) -> None:
    """NODATA (NaN) cells take the law's value (the solver's rule); others must be in range."""
    v = r.values
    bad = np.isinf(v) | ((v <= 0) if strict else (v < 0))
    if np.any(bad):
        rng = "> 0" if strict else ">= 0"
        raise ParameterError(f"{what} = {r.source!r} has {int(bad.sum())} cells out of range; "
                             f"valid range: {rng} (NODATA cells take the law's value)")


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ParameterError(f"cannot write {value!r} into a case file")
