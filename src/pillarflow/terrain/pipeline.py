"""A terrain case from files to products: check, run, write (the engine of the CLI).

:func:`run_case` reads and checks every input first (nothing is written while an input is
wrong), checks the output folder, writes ``case.toml``, runs the solver with a checkpoint
in the folder (so ``--resume`` continues a killed run), then writes the rasters, the
NetCDF, the front position, the maps and ``report.html``, and returns the summary.
"""

from __future__ import annotations

import os
import sys
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, Any

from .._fs import RUN_KIND_FILE, DirectoryLock, atomic_write_text
from ..errors import OutputError, PillarflowWarning
from .case import CaseInputs, TerrainCase

CASE_FILE = "case.toml"
CHECKPOINT_FILE = "checkpoint.npz"


@dataclass(frozen=True, slots=True)
class CaseRun:
    """What :func:`run_case` produced: the summary, the solver's result and the files."""

    summary: dict[str, Any]
    result: Any
    inputs: CaseInputs
    files: tuple[Path, ...]


def load_checked(case: TerrainCase) -> tuple[CaseInputs, list[str]]:
    """``case.load()`` with its warnings (NODATA read as no forest, ...) collected as notes."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PillarflowWarning)
        inputs = case.load()
    notes = ["warning: " + str(w.message) for w in caught
             if issubclass(w.category, PillarflowWarning)]
    return inputs, notes


RUN_KIND = "simulate terrain"
"""The run-kind marker of a terrain run's folder (:func:`pillarflow._fs.run_kind_of`)."""


def output_names() -> tuple[str, ...]:
    """Every file a terrain run may write into its folder."""
    from .maps import FIELDS
    from .products import RASTER_PRODUCTS

    rasters = tuple(f"{n}{e}" for n in RASTER_PRODUCTS for e in (".asc", ".tif"))
    maps = tuple(f"map_{n}.png" for n in FIELDS)
    return (*rasters, "broken_stems.asc", "terrain_run.nc", "front_position.csv",
            "path.geojson", "summary.json", CASE_FILE, CHECKPOINT_FILE, "report.html", *maps,
            "front_position.png", "path_profile.png", "mass_budget.png")


def case_input_paths(case: TerrainCase) -> list[tuple[str, str]]:
    """(flag, path) of the files a case reads (its numbers left out)."""
    from .case import _PATH_KEYS, _is_number

    out = []
    for k in _PATH_KEYS:
        v = getattr(case, k)
        if isinstance(v, str) and not _is_number(v):
            out.append(("--" + k.replace("_", "-"), v))
    return out


def check_out_dir(out: Path, *, force: bool, resume: bool, kind: str = RUN_KIND,
                  outputs: tuple[str, ...] | None = None,
                  inputs: list[tuple[str, str]] = ()) -> None:
    """Refuse an output folder that is a file, not writable, or not empty (without --force).

    With ``resume`` a folder holding a run's ``case.toml`` is accepted as it is. With
    ``--force`` too, never: a symbolic link, a folder of another kind of run, an output
    name taken by a directory or a link, an input among the outputs
    (:func:`pillarflow._fs.check_run_directory`).
    """
    from .._fs import check_run_directory

    out = Path(out)
    check_run_directory(out, kind, outputs=output_names() if outputs is None else outputs,
                        inputs=inputs)
    shown = f"--out = {str(out)!r}"
    if out.exists() and not out.is_dir():
        raise OutputError(f"{shown} exists and is not a directory")
    if out.is_dir():
        entries = [p for p in out.iterdir() if p.name not in (DirectoryLock.NAME,
                                                               RUN_KIND_FILE)]
        if entries and not (force or resume):
            # --resume is an option of simulate terrain only (design map has none)
            resume_hint = " or --resume" if kind == RUN_KIND else ""
            raise OutputError(f"{shown} exists and is not empty; pass --force to write into "
                              f"it (files of the same names are replaced){resume_hint}")
        target = out
    else:
        target = out.parent if str(out.parent) else Path(".")
        while not target.exists() and target != target.parent:
            target = target.parent
        if not target.is_dir():
            raise OutputError(f"{shown}: {str(target)!r} is not a directory")
    if not target.stat().st_mode & 0o222:  # read-only for everyone (root ignores the bits)
        raise OutputError(f"{shown}: directory {str(target)!r} is read-only "
                          f"(mode {target.stat().st_mode & 0o777:o})")
    if not os.access(target, os.W_OK | os.X_OK):
        raise OutputError(f"{shown}: directory {str(target)!r} is not writable")
    try:
        import tempfile

        with tempfile.TemporaryFile(dir=target):
            pass
    except OSError as exc:
        raise OutputError(f"{shown}: directory {str(target)!r} is not writable "
                          f"({exc.strerror})") from None


VOELLMY_SNOW_DEFAULTS = {"mu": 0.155, "xi_m_s2": 4000.0}
"""Voellmy parameters when none are given: AvaFrame com1DFA's defaults for snow (μ = 0.155,
ξ = 4000 m/s², its ``com1DFACfg.ini``), the values of issue #13's example."""


def friction_params_with_defaults(case: TerrainCase) -> dict[str, float]:
    """The case's friction parameters, with the snow defaults of Voellmy filled in."""
    params = dict(case.friction_params)
    if case.friction == "voellmy":
        for k, v in VOELLMY_SNOW_DEFAULTS.items():
            params.setdefault(k, v)
    return params


def make_friction_law(name: str, params: dict[str, float]) -> Any:
    """The friction-law object of ``name``: from the registry (``pillarflow.laws``) when it
    is there, else from :func:`pillarflow.transient.friction.make_friction`."""
    from ..params import PAPER

    try:
        from ..laws import make_law
    except ImportError:
        make_law = None
    if make_law is not None:
        return make_law(name, params=PAPER, **params)
    from ..transient.friction import make_friction

    mapping = {"mu": "voellmy_mu_coulomb", "xi_m_s2": "voellmy_xi_m_s2",
               "delta_deg": "coulomb_delta_deg"}
    return make_friction(name, PAPER, **{mapping[k]: v for k, v in params.items()})


SOLVER_KEYS = ("cfl", "order", "h_dry_m", "arrival_thickness_m", "g_m_s2", "curvature",
               "earth_pressure_coefficient")
"""Numerical parameters of :func:`run_terrain` a case records (None: the solver's default)."""


def with_solver_defaults(case: TerrainCase) -> TerrainCase:
    """The case with the solver's own defaults written in (so ``case.toml`` holds them)."""
    import inspect

    from .solver import run_terrain

    sig = inspect.signature(run_terrain).parameters
    def default(k: str) -> float | int:
        v = sig[k].default
        return int(v) if k == "order" else float(v)

    return replace(case, **{k: default(k) for k in SOLVER_KEYS
                            if getattr(case, k) is None and k in sig})


def check_case_inputs(case: TerrainCase, inputs: CaseInputs) -> None:
    """The checks of a case against its loaded inputs that the solver's own objects make
    (friction law, drag preset, breakage's diameters, rasters of the law's parameters),
    before anything is written or any member runs."""
    from ..errors import ParameterError
    from .forest import parse_drag

    make_friction_law(case.friction, case.friction_params)
    parse_drag(case.forest_drag)
    if case.breakage_modulus_of_rupture_pa is not None and (
            inputs.forest is None or inputs.forest.diameter_m is None):
        raise ParameterError("--breakage-modulus-of-rupture-pa needs the trunk diameters "
                             "(--tree-diameter-m or --tree-diameter-cm with the forest)")
    if inputs.xi_m_s2 is not None and case.friction != "voellmy":
        raise ParameterError(f"--xi-raster is not a parameter of --friction {case.friction} "
                             "(like --xi-m-s2): a raster of ξ goes with --friction voellmy")
    if inputs.mu is not None and case.friction not in ("voellmy", "coulomb"):
        raise ParameterError(f"--mu-raster goes with --friction voellmy or coulomb (μ = tan "
                             f"δ per cell); got --friction {case.friction}")
    if inputs.mu is not None and case.friction == "coulomb":
        warnings.warn("--mu-raster with --friction coulomb: each cell's μ replaces tan "
                      "delta_deg there (NODATA cells keep delta_deg)", PillarflowWarning,
                      stacklevel=2)


def solver_arguments(case: TerrainCase, inputs: CaseInputs, *,
                     release_thickness_m: Any = None, forest_scale: float = 1.0,
                     drag: Any = None, progress: IO[str] | bool | None = None,
                     checkpoint_path: Path | None = None, resume: bool = False,
                     ) -> dict[str, Any]:
    """The keyword arguments of :func:`pillarflow.terrain.run_terrain` for ``case``.

    The one mapping from a case to a run (issue 23), used by ``simulate terrain``
    (:func:`solve`) and by the ensemble's terrain member, which passes its changes: another
    release (``release_thickness_m``), the stem density scaled by ``forest_scale``, a
    drag law (``drag``); its numbers and friction arrive in ``case`` itself. Every key of
    the case reaches the solver: the numerical ones (``cfl``, ``order``, ``h_dry_m``,
    ``arrival_thickness_m``, ``g_m_s2``) when set, else the solver's defaults, and the
    snapshot interval, which also sets the times the steps end on.
    """
    from .forest import Breakage, Detrainment

    forest = inputs.forest
    kwargs: dict[str, Any] = dict(
        elevation_m=inputs.elevation_m, cell_size_m=inputs.cell_size_m,
        release_thickness_m=(inputs.release_thickness_m if release_thickness_m is None
                             else release_thickness_m),
        friction=make_friction_law(case.friction, friction_params_with_defaults(case)),
        drag=case.forest_drag if drag is None else drag,
        density_kg_m3=case.flow_density_kg_m3, t_end_s=case.t_end_s,
        ke_stop_fraction=case.ke_stop_fraction, mu_raster=inputs.mu, xi_raster=inputs.xi_m_s2,
        progress=progress is not None and progress is not False,
        checkpoint_path=checkpoint_path, resume=resume,
        snapshot_every_s=case.snapshot_every_s,
        **{k: getattr(case, k) for k in SOLVER_KEYS if getattr(case, k) is not None})
    if forest is not None:
        kwargs["forest_nd_per_m"] = (forest.nd_per_m if forest_scale == 1.0
                                     else forest.nd_per_m * forest_scale)
        if forest.diameter_m is not None:
            kwargs["tree_diameter_m"] = forest.diameter_m
    if case.breakage_modulus_of_rupture_pa is not None:
        kwargs["breakage"] = Breakage(modulus_of_rupture_pa=case.breakage_modulus_of_rupture_pa)
    if case.detrainment_k_pa is not None:
        kwargs["detrainment"] = Detrainment(k_pa=case.detrainment_k_pa)
    return kwargs


def solve(case: TerrainCase, inputs: CaseInputs, *, progress: IO[str] | None,
          checkpoint_path: Path | None, resume: bool) -> Any:
    """Call :func:`pillarflow.terrain.run_terrain` with the case's arrays."""
    from .solver import run_terrain

    return run_terrain(**solver_arguments(case, inputs, progress=progress,
                                          checkpoint_path=checkpoint_path, resume=resume))


def run_case(case: TerrainCase, out: str | Path, *, force: bool = False, resume: bool = False,
             progress: IO[str] | None = sys.stderr, maps: bool = True,
             solver: Any = None) -> CaseRun:
    """Run ``case`` and write its products into the folder ``out`` (see the module).

    Parameters
    ----------
    case : TerrainCase
        The case (paths absolute or relative to the working folder).
    out : path
        Output folder; created; refused when not empty unless ``force`` or ``resume``.
    force, resume : bool
        Write into a non-empty folder; continue from its checkpoint.
    progress : text stream or None
        Where the solver reports progress (stderr by default).
    maps : bool
        Also draw the PNG maps and write ``report.html``.
    solver : callable, optional
        Replaces :func:`solve` (same signature); for tests and other back-ends.
    """
    from .products import (
        front_options,
        front_table,
        read_path_line,
        summary,
        thalweg,
        write_products,
    )

    out = Path(out)
    case = replace(case.with_absolute_paths(),
                   friction_params=friction_params_with_defaults(case))
    inputs, notes = load_checked(case)
    notes = [*notes, *inputs.notes]
    if solver is None:  # the solver's own parameter objects, checked before any write
        check_case_inputs(case, inputs)
        case = with_solver_defaults(case)
    track = (read_path_line(case.path_line) if case.path_line else
             thalweg(inputs.elevation_m, inputs.grid, inputs.release_thickness_m))
    check_out_dir(out, force=force, resume=resume, inputs=case_input_paths(case))
    ckpt = out / CHECKPOINT_FILE
    if resume and not ckpt.exists() and not force and out.is_dir():
        done = [p.name for p in out.iterdir() if p.name not in (CASE_FILE, DirectoryLock.NAME,
                                                                RUN_KIND_FILE)]
        if done:
            raise OutputError(f"--resume: {str(out)!r} holds no checkpoint (the run finished, "
                              "or never got to its first one); pass --force to run it again "
                              "from the start")
    out.mkdir(parents=True, exist_ok=True)
    lock = DirectoryLock(out).acquire()
    try:
        from .._fs import mark_run_directory

        mark_run_directory(out, RUN_KIND)
        case_toml = case.to_toml()
        atomic_write_text(out / CASE_FILE, case_toml)
        result = (solver or solve)(case, inputs, progress=progress, checkpoint_path=ckpt,
                                   resume=resume and ckpt.exists())
        forest = inputs.forest
        result = mask_outside(result, inputs.outside_mask)
        doc = summary(result, inputs.grid, track, forest,
                      threshold_kPa=case.pressure_threshold_kPa,
                      half_width_m=case.path_half_width_m)
        files = write_products(out, result, inputs.grid, track, doc,
                               nodata_mask=inputs.outside_mask)
        if maps:
            from .maps import write_maps
            from .report import write_report

            figs = write_maps(out, result, inputs.grid,
                              forest_mask=None if forest is None else forest.mask,
                              path_xy=(track.x_m, track.y_m), summary_doc=doc,
                              front=front_table(result, inputs.grid, track,
                                                **front_options(doc)), path=track)
            files.extend(figs.values())
            files.append(write_report(out / "report.html", summary_doc=doc,
                                      case_toml=case_toml, figures=figs,
                                      files=[out / CASE_FILE, *files], notes=notes))
        if ckpt.exists():
            ckpt.unlink()
    finally:
        lock.release()
    doc = {**doc, "out": str(out), "notes": notes}
    return CaseRun(summary=doc, result=result, inputs=inputs,
                   files=(out / CASE_FILE, *files))


def mask_outside(result: Any, outside: Any) -> Any:
    """The result with the cells outside the domain (NODATA terrain) emptied: no flow is
    counted there (peak and final fields 0, travel time NaN)."""
    if outside is None or not hasattr(result, "__dataclass_fields__"):
        return result
    import numpy as np

    zero = {k: np.where(outside, 0.0, getattr(result, k)) for k in (
        "peak_thickness_m", "peak_speed_m_s", "peak_pressure_kPa", "final_thickness_m",
        "final_speed_m_s")}
    return replace(result, travel_time_s=np.where(outside, np.nan, result.travel_time_s),
                   **zero)


def case_for_resume(out: Path, case: TerrainCase | None) -> TerrainCase:
    """The case of a run to resume: ``out/case.toml`` unless a case was given."""
    from .case import read_case

    if case is not None:
        return case
    path = Path(out) / CASE_FILE
    if not path.is_file():
        raise OutputError(f"--resume: {str(path)!r} does not exist (no run to resume in "
                          f"{str(out)!r})")
    return replace(read_case(path))
