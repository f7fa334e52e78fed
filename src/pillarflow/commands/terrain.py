"""``pillarflow simulate terrain``: a flow over a terrain raster through a forest map.

Every input is checked before anything is written (exit 2 with one line on a bad input);
the run writes into ``--out`` the peak rasters (ESRI ASCII and GeoTIFF, on the input grid
and CRS), the travel time, the NetCDF of snapshots and budgets, the front position, the
maps, ``report.html`` and ``case.toml`` (which re-runs the case with ``--case``). See
``docs/terrain.md``.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import fields, replace
from pathlib import Path

from ..errors import ParameterError
from ._common import add_json_flag, add_threads_flag, print_json, threads_from

JSON_KEYS = ("runout_m", "runout_elevation_m", "affected_area_m2", "max_speed_m_s",
             "max_thickness_m", "released_volume_m3", "mass_balance_rel_error", "t_stop_s",
             "wall_s", "cell_updates_per_s")
"""Keys the ``--json`` document starts with (issue #13's contract); more follow."""

_FALLBACK_LAWS: dict[str, tuple[tuple[str, str], ...]] = {
    "coulomb": (("delta_deg", "Coulomb friction angle [deg]"),),
    "mu_i": (),
    "pouliquen_forterre": (),
    "voellmy": (("mu", "Voellmy's Coulomb coefficient μ [-]"),
                ("xi_m_s2", "Voellmy's turbulence coefficient ξ [m/s²]")),
}
"""Friction laws and their parameter flags while the law registry is not importable."""

_FALLBACK_DRAGS = ("paper", "mot-voellmy", "avaframe")

# CLI dest -> TerrainCase field, for the flags that map one to one
_CASE_FLAGS = ("dem", "dem_nodata", "dem_nodata_outside", "release", "release_thickness_m",
               "demo_cell_size_m", "forest_nd_per_m",
               "forest_stems_per_ha", "forest_stems_per_m2", "tree_diameter_m",
               "tree_diameter_cm", "forest_mask", "stems_per_ha", "forest_drag", "friction",
               "mu_raster", "xi_raster", "flow_density_kg_m3", "t_end_s", "ke_stop_fraction",
               "breakage_modulus_of_rupture_pa", "detrainment_k_pa", "resample", "path_line",
               "path_half_width_m",
               "pressure_threshold_kPa", "snapshot_every_s", "order", "curvature",
               "earth_pressure_coefficient")


def friction_laws() -> dict[str, tuple[tuple[str, str], ...]]:
    """Law name -> ((parameter, help), ...), from the registry (``pillarflow.laws``)."""
    try:
        from ..laws import get_law, law_names
    except ImportError:
        return dict(_FALLBACK_LAWS)
    out = {}
    for name in law_names():
        params = getattr(get_law(name), "PARAMS", ())
        out[name] = tuple((p.name, f"{getattr(p, 'help', p.name)} [{getattr(p, 'unit', '')}]")
                          for p in params)
    return out


def forest_drags() -> tuple[str, ...]:
    """Names of the forest-drag presets of the terrain solver."""
    try:
        from ..terrain import forest as tf
    except ImportError:
        return _FALLBACK_DRAGS
    for attr in ("drag_preset_names", "DRAG_PRESETS", "PRESETS"):
        obj = getattr(tf, attr, None)
        if callable(obj):
            return tuple(obj())
        if isinstance(obj, dict):
            return tuple(obj)
    return _FALLBACK_DRAGS


def _law_flag_dest(param: str) -> str:
    return f"law_{param}"


def add_terrain_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``terrain`` to the sub-parsers of ``simulate``."""
    p = sub.add_parser(
        "terrain",
        help="flow over a terrain raster through a forest map (field scale)",
        description="Depth-averaged granular flow over a terrain model (ESRI ASCII or "
        "GeoTIFF) from a release, through a forest given as rasters of stem density and "
        "trunk diameter (or their product n D). Writes peak thickness, speed, pressure and "
        "travel-time rasters on the input grid, NetCDF snapshots, maps and report.html into "
        "--out. Progress goes to stderr. --demo runs a generated path with no files.",
    )
    g = p.add_argument_group("inputs")
    g.add_argument("--dem", help="terrain elevation raster [m] (.asc or GeoTIFF)")
    g.add_argument("--dem-nodata", type=float, default=None, metavar="Z",
                   help="also read this elevation as NODATA (e.g. 0 for edge wedges written "
                   "as 0)")
    g.add_argument("--dem-nodata-outside", action="store_true", default=None,
                   help="NODATA reaching the DEM's edge marks the outside of the domain "
                   "(filled, results NODATA there) instead of an error")
    g.add_argument("--release", help="release thickness raster [m], or a polygon file "
                   "(.geojson/.shp) with --release-thickness-m")
    g.add_argument("--release-thickness-m", type=float, default=None,
                   help="thickness of a polygon release, or of every cell of a release raster")
    g.add_argument("--demo", action="store_true",
                   help="the embedded generated slope-runout path with a forest band")
    g.add_argument("--demo-cell-size-m", type=float, default=None,
                   help="cell size of the demo terrain [m] (default 10)")
    g.add_argument("--case", type=Path, help="a case file (TOML) written by an earlier run; "
                   "flags given beside it override its values")
    g.add_argument("--resample", nargs="?", const="bilinear", default=None, metavar="METHOD",
                   help="regrid inputs that are not on the DEM's grid (default: refuse; "
                   "METHOD: bilinear, nearest, average, ...)")
    g.add_argument("--path-line", help="GeoJSON LineString along which runout is measured "
                   "(default: the thalweg from the release)")
    g.add_argument("--path-half-width-m", type=float, default=None,
                   help="runout counts only cells within this distance of the path [m] "
                   "(AIMEC's corridor; default: all cells)")
    f = p.add_argument_group("forest (a raster file or a number each)")
    f.add_argument("--forest-stems-per-ha", help="stem density [stems/ha]")
    f.add_argument("--forest-stems-per-m2", help="stem density [stems/m²]")
    f.add_argument("--tree-diameter-m", help="trunk diameter [m]")
    f.add_argument("--tree-diameter-cm", help="trunk diameter [cm]")
    f.add_argument("--forest-nd-per-m", help="stem density × diameter n D [1/m]")
    f.add_argument("--forest-mask", help="0/1 forest raster (AvaFrame's style), with "
                   "--stems-per-ha N and --tree-diameter-m D")
    f.add_argument("--stems-per-ha", type=float, default=None,
                   help="stem density of a --forest-mask [stems/ha]")
    f.add_argument("--forest-drag", default=None,
                   help=f"forest-drag coefficients: {'|'.join(_FALLBACK_DRAGS)} (default paper; "
                   "see docs/terrain.md)")
    f.add_argument("--breakage-modulus-of-rupture-pa", type=float, default=None,
                   help="tree breakage on, with this modulus of rupture [Pa] (default off)")
    f.add_argument("--detrainment-k-pa", type=float, default=None,
                   help="detrainment on (Feistl et al. 2014), with this K [Pa] (default off)")
    r = p.add_argument_group("friction and flow")
    laws = friction_laws()
    r.add_argument("--friction", default=None,
                   help=f"basal friction law: {'|'.join(laws)} (default voellmy)")
    owners: dict[str, list[str]] = {}
    texts: dict[str, str] = {}
    for law, params in laws.items():
        for name, text in params:
            owners.setdefault(name, []).append(law)
            texts.setdefault(name, text)
    snow = {"mu": "0.155", "xi_m_s2": "4000"}   # pipeline.VOELLMY_SNOW_DEFAULTS
    for name, used_by in owners.items():
        extra = (f"; terrain default {snow[name]} (AvaFrame's snow value)"
                 if name in snow and "voellmy" in used_by else "")
        r.add_argument("--" + name.replace("_", "-"), dest=_law_flag_dest(name),
                       type=float, default=None, metavar="X",
                       help=f"{texts[name]} (--friction {'|'.join(used_by)}{extra})")
    r.add_argument("--mu-raster", help="raster of μ (RAMMS-style spatial friction)")
    r.add_argument("--xi-raster", help="raster of ξ [m/s²] (spatial friction)")
    r.add_argument("--flow-density-kg-m3", type=float, default=None,
                   help="flow density ρ [kg/m³] (default 200)")
    r.add_argument("--t-end-s", type=float, default=None,
                   help="longest simulated time [s] (default 400)")
    r.add_argument("--order", type=int, choices=(1, 2), default=None,
                   help="order of the finite-volume scheme: 1 (HLL, forward Euler; the "
                   "default) or 2 (MUSCL minmod + Heun, about 3x the cost, less numerical "
                   "diffusion: docs/terrain_avaframe.md)")
    r.add_argument("--curvature", choices=("full", "none"), default=None,
                   help="normal stress of the bed: full (the default; hydrostatic plus the "
                   "centripetal part, in the bed reaction and the friction) or none "
                   "(hydrostatic only, as codes without curvature): docs/terrain.md")
    r.add_argument("--earth-pressure-coefficient", type=float, default=None, metavar="K",
                   help="K of the depth-averaged pressure K ½ ρ g cosθ h², 0 <= K <= 10 "
                   "(default 1; some codes use 0: no pressure gradient)")
    r.add_argument("--ke-stop-fraction", type=float, default=None,
                   help="stop when the kinetic energy falls below this fraction of its peak "
                   "(default 0.01)")
    o = p.add_argument_group("outputs")
    o.add_argument("--out", type=Path, required=False, help="output folder")
    o.add_argument("--force", action="store_true", help="write into a non-empty --out")
    o.add_argument("--resume", action="store_true",
                   help="continue the killed run in --out from its checkpoint")
    o.add_argument("--no-maps", action="store_true", help="skip the PNG maps and report.html")
    o.add_argument("--pressure-threshold-kPa", type=float, default=None,
                   help="peak pressure that counts as reached, for runout and area (default 1)")
    o.add_argument("--snapshot-every-s", type=float, default=None,
                   help="interval of the snapshots in the NetCDF [s] (default 10)")
    add_threads_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)
    return p


def case_from_args(args: argparse.Namespace):
    """The :class:`TerrainCase` of the command line (on top of ``--case`` if given)."""
    from ..terrain.case import TerrainCase, read_case

    base = read_case(args.case) if args.case is not None else None
    if base is None and args.resume and args.out is not None and not _any_input(args):
        from ..terrain.pipeline import case_for_resume

        base = case_for_resume(args.out, None)
    base = base or TerrainCase()
    changes = {}
    names = {f.name for f in fields(TerrainCase)}
    for key in _CASE_FLAGS:
        value = getattr(args, key, None)
        if value is not None and key in names:
            changes[key] = value
    if args.demo:
        changes["demo"] = True
    laws = friction_laws()
    law = changes.get("friction", base.friction)
    if law not in laws:
        raise ParameterError(f"--friction = {law!r} is not a friction law; valid choices: "
                             f"{', '.join(laws)}")
    if "forest_drag" in changes and changes["forest_drag"] not in forest_drags():
        raise ParameterError(f"--forest-drag = {changes['forest_drag']!r} is not a drag "
                             f"preset; valid choices: {', '.join(forest_drags())}")
    valid = {n for n, _ in laws[law]}
    params = dict(base.friction_params) if law == base.friction else {}
    for name in {n for ps in laws.values() for n, _ in ps}:
        value = getattr(args, _law_flag_dest(name), None)
        if value is None:
            continue
        if name not in valid:
            raise ParameterError(
                f"--{name.replace('_', '-')} is not a parameter of --friction {law}; its "
                f"parameters: {', '.join('--' + v.replace('_', '-') for v in valid) or 'none'}")
        params[name] = float(value)
    changes["friction_params"] = params
    if changes.get("demo") and ("dem" in changes or "release" in changes):
        raise ParameterError("--demo runs the embedded case; drop --dem and --release")
    if changes.get("demo"):
        changes.setdefault("dem", None)
        changes.setdefault("release", None)
    return replace(base, **changes).check()


def _any_input(args: argparse.Namespace) -> bool:
    return bool(args.demo or args.dem or args.release)


def run(args: argparse.Namespace) -> int:
    from ..terrain.pipeline import run_case

    if args.out is None:
        raise ParameterError("--out DIR is required (the folder the run writes into)")
    case = case_from_args(args)
    threads = threads_from(args)
    run_ = run_case(case, args.out, force=args.force, resume=args.resume,
                    progress=sys.stderr, maps=not args.no_maps)
    for note in run_.summary.get("notes", []):
        print(f"pillarflow simulate terrain: {note}", file=sys.stderr)
    s = run_.summary
    if args.json:
        doc = {k: s.get(k) for k in JSON_KEYS}
        doc.update({k: v for k, v in s.items() if k not in doc})
        doc["threads"] = threads
        print_json(doc)
    else:
        runout = s.get("runout_m")
        print(f"runout {runout if runout is None else f'{runout:.1f}'} m along the path "
              f"(peak pressure > {s['pressure_threshold_kPa']:g} kPa), affected area "
              f"{s['affected_area_m2']:.4g} m², max speed {s['max_speed_m_s']:.3g} m/s, "
              f"max thickness {s['max_thickness_m']:.3g} m, mass balance "
              f"{s['mass_balance_rel_error']:.1e}, stopped at {s['t_stop_s']:.1f} s "
              f"({s['stop_reason']}); wrote {args.out}")
    return 0
