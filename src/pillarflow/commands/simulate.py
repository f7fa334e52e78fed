"""``pillarflow simulate``: transient depth-averaged runs (scenario ``lab``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import ParameterError
from ..laws import format_law_spec
from ..transient.output import ScaleNoise, write_netcdf, write_scale_csv
from ..transient.scenarios.lab import (
    BeverlooDischarge,
    LabConfig,
    PrescribedInflow,
    run_lab,
    scale_metadata,
)
from ._common import add_json_flag, add_threads_flag, check_outputs, print_json, threads_from
from ._lawflags import add_friction_flags, friction_from

JSON_KEYS = ("Q_plateau_kg_s", "Q_tilde", "h_center_over_d", "Fr", "mass_balance_rel_error",
             "wall_s", "cell_updates_per_s")


def register(sub: argparse._SubParsersAction) -> None:
    top = sub.add_parser(
        "simulate",
        help="transient depth-averaged simulation (the lab chute, or terrain)",
        description="Transient depth-averaged runs: 'lab' (the paper's chute, run "
        "virtually) or 'terrain' (a flow over a terrain raster through a forest map).",
    )
    scenarios = top.add_subparsers(dest="scenario", metavar="SCENARIO")
    scenarios.required = True
    p = scenarios.add_parser(
        "lab",
        help="the lab experiment run virtually",
        description="Run the paper's experiment virtually: a reservoir releases grains "
        "through a gate onto the rough plane with a forest; a scale at the foot records "
        "M(t). Progress goes to stderr.",
    )
    from .terrain import add_terrain_parser

    add_terrain_parser(scenarios)
    p.add_argument("--theta-deg", type=float, required=True, help="slope θ [deg]")
    p.add_argument("--chi-per-cm2", type=float, default=0.0, help="pillar density [cm⁻²]")
    p.add_argument("--gate-mm", type=float, default=5.5, help="gate aperture H [mm]")
    p.add_argument("--reservoir-kg", type=float, default=15.0,
                   help="mass in the reservoir [kg] (default 15: outlasts the start-up, so "
                   "the default run has a steady plateau)")
    p.add_argument("--t-end-s", type=float, default=None,
                   help="end time [s] (default: reservoir empty + 5 s)")
    p.add_argument("--dims", type=int, choices=[1, 2], default=1,
                   help="1: along the slope only (default); 2: across the plane too")
    p.add_argument("--nx", type=int, default=100, help="cells along the slope")
    p.add_argument("--ny", type=int, default=None, help="cells across (2D)")
    p.add_argument("--order", type=int, choices=[1, 2], default=2,
                   help="spatial order: 2 = MUSCL + SSP-RK2 (default), 1 = first order")
    p.add_argument("--discharge-coefficient", type=float, default=0.35,
                   help="C of the gate law q = C ρ √g (H − k d)^(3/2) (default 0.35)")
    p.add_argument("--inflow-thickness-mm", type=float, default=None,
                   help="prescribe the inflow thickness instead of the gate law")
    p.add_argument("--inflow-velocity-m-s", type=float, default=None,
                   help="velocity of the prescribed inflow (default: steady model's U)")
    p.add_argument("--forest-x-m", type=float, nargs=2, default=None, metavar=("X0", "X1"),
                   help="forest only on X0 <= x <= X1 [m] (default: whole plane)")
    p.add_argument("--sample-hz", type=float, default=50.0,
                   help="scale sampling rate [Hz] (default 50)")
    p.add_argument("--noise-kg", type=float, default=0.0, help="scale noise σ [kg]")
    p.add_argument("--spike-probability", type=float, default=0.0,
                   help="probability of a spike per scale sample (default 0)")
    p.add_argument("--spike-kg", type=float, default=0.0,
                   help="size of a scale spike [kg] (default 0)")
    p.add_argument("--seed", type=int, default=0, help="seed of the scale noise")
    p.add_argument("--run-id", default="virtual",
                   help="run_id written into the scale record's metadata (default virtual)")
    p.add_argument("--out", type=Path, help="write the run as NetCDF (xarray, h5netcdf)")
    p.add_argument("--scale-csv", type=Path, help="write the scale record M(t) as CSV")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--resume", action="store_true",
                   help="restart from the checkpoint next to --out if there is one")
    p.add_argument("--checkpoint-every-s", type=float, default=60.0,
                   help="wall-clock seconds between checkpoints (with --out)")
    add_friction_flags(p)
    add_threads_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


def config_from(args: argparse.Namespace) -> LabConfig:
    friction = format_law_spec(*friction_from(args))
    inflow = None
    if args.inflow_thickness_mm is not None:
        inflow = PrescribedInflow(thickness_m=args.inflow_thickness_mm * 1e-3,
                                  velocity_m_s=args.inflow_velocity_m_s)
    elif args.inflow_velocity_m_s is not None:
        raise ParameterError("--inflow-velocity-m-s needs --inflow-thickness-mm")
    return LabConfig(
        theta_deg=args.theta_deg, chi_per_cm2=args.chi_per_cm2, gate_mm=args.gate_mm,
        reservoir_kg=args.reservoir_kg, t_end_s=args.t_end_s, dims=args.dims, nx=args.nx,
        ny=args.ny, friction=friction, order=args.order,
        forest_x_m=tuple(args.forest_x_m) if args.forest_x_m else None,
        discharge=BeverlooDischarge(coefficient=args.discharge_coefficient),
        inflow=inflow, sample_hz=args.sample_hz, run_id=args.run_id)


def _check_run_id(run_id: str) -> None:
    """A run id goes into a metadata line ``# run_id = ...``: one line of printable text."""
    if not run_id or not run_id.isprintable() or len(run_id) > 200:
        raise ParameterError(f"--run-id = {run_id!r:.60} must be 1-200 printable characters "
                             "on one line (it is written into the record's metadata)")


def run(args: argparse.Namespace) -> int:
    _check_run_id(args.run_id)
    cfg = config_from(args)
    noise = ScaleNoise(sigma_kg=args.noise_kg, spike_probability=args.spike_probability,
                       spike_kg=args.spike_kg, seed=args.seed)
    ckpt = None
    if args.out is not None:
        ckpt = args.out.with_name(args.out.name + ".ckpt.npz")
    # every output checked before the run; --resume may replace them only when it continues
    # a checkpointed run (with no checkpoint it is a fresh run and needs --force)
    replace = args.force or (args.resume and ckpt is not None and ckpt.is_file())
    check_outputs([("--out", args.out), ("--scale-csv", args.scale_csv)], force=replace)
    threads = threads_from(args)
    result = run_lab(cfg, checkpoint_path=ckpt, checkpoint_every_s=args.checkpoint_every_s,
                     resume=args.resume, progress=sys.stderr)
    mass = noise.apply(result.dataset["mass_kg"].values)
    if args.out is not None:
        ds = result.dataset.assign(mass_read_kg=("time_s", mass, {
            "long_name": "scale reading (with the noise model)", "units": "kg"}))
        write_netcdf(ds, args.out, force=replace)
    if args.scale_csv is not None:
        write_scale_csv(args.scale_csv, result.dataset["time_s"].values, mass,
                        scale_metadata(result), force=replace)
    s = result.summary
    if args.json:
        doc = {k: s[k] for k in JSON_KEYS}
        doc.update({k: v for k, v in s.items() if k not in doc})
        doc["threads"] = threads
        print_json(doc)
    else:
        if s["gate_exceeds_max_steady_flux"]:
            print(f"no steady flow: {s['not_steady_reason']}")
        else:
            print(f"Q_plateau = {s['Q_plateau_kg_s']:.5g} kg/s   Q~ = {s['Q_tilde']:.4g}   "
                  f"h/d = {s['h_center_over_d']:.4g}   Fr = {s['Fr']:.3g}   "
                  f"steady: {'yes' if s['steady'] else 'no, ' + s['not_steady_reason']}")
        print(f"mass balance {s['mass_balance_rel_error']:.2e}   wall {s['wall_s']:.2f} s")
    return 0
