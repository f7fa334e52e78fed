"""``pillarflow design map``: the flux cut of each cell's forest, and where it falls short.

Reads a terrain model and a forest map (the flags of ``simulate terrain``), writes into
``--out`` the rasters ``flux_ratio``, ``required_stems_per_ha``, ``deficit_stems_per_ha``,
``slope_deg`` (ESRI ASCII and GeoTIFF, on the DEM's grid), ``regime.asc`` and the map
``design_map.png``. See :mod:`pillarflow.terrain.design_map` and ``docs/terrain.md``.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from ..errors import ParameterError, PillarflowWarning
from ._common import add_json_flag, add_threads_flag, print_json, threads_from


def add_design_map_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``map`` to the sub-parsers of ``design``."""
    p = sub.add_parser(
        "map",
        help="per cell of a forest map: the flux reduction its forest gives, and the "
        "stems/ha missing for a target",
        description="Steady estimate (the paper's model with C_d = 0, its transposition to "
        "trees) of the flux ratio Q(forest)/Q(bare) each cell's forest gives a flow of depth "
        "--h-m on the local slope, and the stem density (stems per hectare) it would need "
        "for --target-ratio. Cells whose slope is below theta1 or above theta2 carry no "
        "steady bare flow and are NODATA.",
    )
    p.add_argument("--dem", required=True, help="terrain elevation raster [m]")
    f = p.add_argument_group("forest (a raster file or a number each)")
    f.add_argument("--forest-stems-per-ha", help="stem density [stems/ha]")
    f.add_argument("--forest-stems-per-m2", help="stem density [stems/m²]")
    f.add_argument("--tree-diameter-m", help="trunk diameter [m]")
    f.add_argument("--tree-diameter-cm", help="trunk diameter [cm]")
    f.add_argument("--forest-mask", help="0/1 forest raster, with --stems-per-ha and "
                   "--tree-diameter-m")
    f.add_argument("--stems-per-ha", type=float, default=None,
                   help="stem density of a --forest-mask [stems/ha]")
    f.add_argument("--design-diameter-m", type=float, default=None,
                   help="trunk diameter assumed where the map has no trees [m] (default: the "
                   "forest's median)")
    f.add_argument("--resample", nargs="?", const="bilinear", default=None, metavar="METHOD",
                   help="regrid forest rasters that are not on the DEM's grid")
    m = p.add_argument_group("flow and model")
    m.add_argument("--h-m", type=float, required=True, help="flow depth h [m] (bed-normal)")
    m.add_argument("--target-ratio", type=float, required=True,
                   help="wanted Q(forest)/Q(bare), 0 < R < 1 (the paper's example: 0.667)")
    m.add_argument("--theta1-deg", type=float, default=22.2,
                   help="friction angle θ1 [deg] (default the paper's 22.2)")
    m.add_argument("--theta2-deg", type=float, default=36.6,
                   help="friction angle θ2 [deg] (default the paper's 36.6)")
    m.add_argument("--beta", type=float, default=1.5,
                   help="quasi-static drag coefficient β (default the paper's 1.5)")
    o = p.add_argument_group("outputs")
    o.add_argument("--out", type=Path, required=True, help="output folder")
    o.add_argument("--force", action="store_true", help="write into a non-empty --out")
    o.add_argument("--no-maps", action="store_true", help="skip design_map.png")
    add_threads_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    from .._fs import mark_run_directory
    from ..terrain.case import TerrainCase, _check_terrain
    from ..terrain.design_map import RASTER_META as DM_RASTERS
    from ..terrain.design_map import design_map, write_design_map
    from ..terrain.pipeline import case_input_paths, check_out_dir
    from ..terrain.rasters import read_raster

    case = TerrainCase(dem=str(args.dem), release="-", resample=args.resample,
                       forest_stems_per_ha=args.forest_stems_per_ha,
                       forest_stems_per_m2=args.forest_stems_per_m2,
                       tree_diameter_m=args.tree_diameter_m,
                       tree_diameter_cm=args.tree_diameter_cm, forest_mask=args.forest_mask,
                       stems_per_ha=args.stems_per_ha).with_absolute_paths()
    _check_numbers(args)
    dem = read_raster(case.dem, "--dem")
    if min(dem.grid.shape) < 2:
        raise ParameterError(f"--dem = {str(args.dem)!r} has {dem.grid.nrows} x "
                             f"{dem.grid.ncols} cells; a slope needs at least 2 x 2")
    _check_terrain(dem)
    outputs = (*(f"{n}{e}" for n in DM_RASTERS for e in (".asc", ".tif")), "regime.asc",
               "design_map.png", "summary.json")
    check_out_dir(args.out, force=args.force, resume=False, kind=RUN_KIND, outputs=outputs,
                  inputs=case_input_paths(case))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PillarflowWarning)
        forest, notes = case.load_forest(dem)
    notes = ["warning: " + str(w.message) for w in caught] + notes
    if forest is None or forest.stems_per_m2 is None:
        raise ParameterError("design map needs the stems and their diameter: "
                             "--forest-stems-per-ha (or -per-m2) with --tree-diameter-m (or "
                             "-cm), or --forest-mask with --stems-per-ha and --tree-diameter-m")
    threads = threads_from(args)
    dm = design_map(dem.values, dem.grid, forest.stems_per_m2, forest.diameter_m,
                    h_m=args.h_m, target_ratio=args.target_ratio,
                    design_diameter_m=args.design_diameter_m, theta1_deg=args.theta1_deg,
                    theta2_deg=args.theta2_deg, beta=args.beta)
    check_out_dir(args.out, force=args.force, resume=False, kind=RUN_KIND, outputs=outputs,
                  inputs=case_input_paths(case))
    args.out.mkdir(parents=True, exist_ok=True)
    mark_run_directory(args.out, RUN_KIND)
    files = write_design_map(args.out, dm, dem.values, maps=not args.no_maps)
    for note in notes:
        print(f"pillarflow design map: {note}", file=sys.stderr)
    doc = {**dm.summary(), "theta1_deg": args.theta1_deg, "theta2_deg": args.theta2_deg,
           "beta": args.beta, "files": [f.name for f in files], "out": str(args.out),
           "threads": threads}
    if args.json:
        print_json(doc)
    else:
        print(f"{dm.summary_text()}; wrote {args.out}")
    return 0


RUN_KIND = "design map"

#: (flag, low, high) of design map's numbers: finite and physical (``--h-m 1e-308`` gave
#: NaN maps with exit 0)
NUMBER_RANGES = (("h_m", 1e-3, 1e4), ("target_ratio", 0.0, 1.0), ("theta1_deg", 0.0, 90.0),
                 ("theta2_deg", 0.0, 90.0), ("beta", 0.0, 1e3), ("stems_per_ha", 0.0, 1e6),
                 ("design_diameter_m", 0.0, 3.0))


def _check_numbers(args: argparse.Namespace) -> None:
    for name, low, high in NUMBER_RANGES:
        v = getattr(args, name, None)
        if v is None:
            continue
        top_open = name == "target_ratio"
        if not (low < v < high if top_open else low < v <= high):
            raise ParameterError(f"--{name.replace('_', '-')} = {v!r} is out of range; valid "
                                 f"range: {low:g} < {name} {'<' if top_open else '<='} "
                                 f"{high:g}")
    if args.theta1_deg >= args.theta2_deg:
        raise ParameterError(f"--theta1-deg = {args.theta1_deg!r} must be below --theta2-deg "
                             f"= {args.theta2_deg!r}")


class _MapSubcommand(argparse._SubParsersAction):
    """Sub-parsers of ``design`` whose choice frees the parent's own required options.

    ``pillarflow design --theta-deg ...`` (the point question) keeps its required flags;
    ``pillarflow design map ...`` is a different question whose flags are its own.
    """

    def __call__(self, parser, namespace, values, option_string=None):  # noqa: D102
        for action in parser._actions:
            action.required = False
        for group in parser._mutually_exclusive_groups:
            group.required = False
        super().__call__(parser, namespace, values, option_string)


def attach_map_subcommand(design_parser: argparse.ArgumentParser) -> None:
    """Add ``map`` under the ``design`` parser (the rest of ``design`` unchanged)."""
    design_parser.register("action", "map_parsers", _MapSubcommand)
    sub = design_parser.add_subparsers(action="map_parsers", dest="design_question",
                                       metavar="{map}", required=False,
                                       parser_class=type(design_parser))
    add_design_map_parser(sub)
