"""``pillarflow dem``: grain-scale DEM of a forest cell on LAMMPS (extra ``pillarflow[dem]``).

``dem run`` runs one cell to steady state and prints its measurements; ``dem calibrate``
fits β and C_d over finished runs (``--runs``) or runs the default campaign
(``--execute``); ``--plan`` only prints the campaign and its estimated cost.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..dem.inputs import GLASS_BEADS
from ..errors import ParameterError
from ..published import GRAIN_DIAMETER_M, PILLAR_DIAMETER_M
from ._common import add_json_flag, print_json
from ._paramflags import plain_text

RUN_KEYS = ("Q_tilde", "U_m_s", "h_over_d", "Fr", "phi", "F_pillar_N",
            "momentum_balance_rel_error", "steady", "steps", "wall_s")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("dem", help="grain-scale DEM of a forest cell (LAMMPS)",
                       description=plain_text(__doc__ or ""))
    dsub = p.add_subparsers(dest="dem_command", metavar="DEM_COMMAND")
    dsub.required = True
    r = dsub.add_parser(
        "run", help="run one cell to steady state and sample it",
        description="Run one periodic cell of the pillar forest on LAMMPS (rough base, free "
        "grains, pillars, tilted gravity) until the layer no longer accelerates and its flux "
        "and kinetic energy level off (or --max-steps), then print Q_tilde, U, h, Fr, phi, "
        "the force on a pillar and the momentum budget. Progress goes to stderr; restarts "
        "are written in --out and --resume continues a killed run.")
    _add_cell_flags(r)
    r.add_argument("--out", type=Path, default=None,
                   help="run directory (default dem_runs/<point>)")
    r.add_argument("--resume", action="store_true", help="continue from the latest restart")
    r.add_argument("--force", action="store_true", help="reuse an existing run directory")
    add_json_flag(r)
    r.set_defaults(func=run)
    c = dsub.add_parser(
        "calibrate", help="beta and C_d from several runs",
        description="Fit the pillars' drag law F = beta rho g h^2 D cos(theta) + C_d rho h D "
        "U^2 (and the grains' own mu(I)) over finished runs given by --runs, or over the "
        "default campaign (--execute runs it first; --plan only prints it with its "
        "estimated cost). Fits use runs of one contact model, and steady runs only unless "
        "--include-unsteady.")
    c.add_argument("--runs", nargs="*", type=Path, default=[],
                   help="run directories (or result.json files) to fit")
    c.add_argument("--execute", action="store_true",
                   help="run the default campaign first (long: see --plan)")
    c.add_argument("--plan", action="store_true",
                   help="print the default campaign and its estimated cost, run nothing")
    c.add_argument("--campaign-dir", type=Path, default=Path("dem_campaign"),
                   help="directory of the default campaign's runs (default dem_campaign)")
    c.add_argument("--np", type=int, default=1, help="MPI ranks per run")
    c.add_argument("--max-steps", type=int, default=3_000_000,
                   help="step limit of each campaign run (default 3000000)")
    c.add_argument("--speed", type=float, default=None,
                   help="atom-steps/s assumed by --plan (default: the throughput measured in "
                        "the stored campaign, 0.84-4.2e6 with rolling resistance 0.1, "
                        "6.5-7.8e6 without, one rank on 2 shared cores; or that of --runs)")
    c.add_argument("--figure-dir", type=Path, default=None,
                   help="write drag.png (F/(ρgh²D cosθ) vs Fr²) and profiles.png (velocity "
                        "and packing profiles vs Bagnold) there")
    c.add_argument("--force", action="store_true", help="overwrite existing figures")
    c.add_argument("--include-unsteady", action="store_true",
                   help="fit beta, C_d over unsteady runs too (their last-window averages: the "
                        "drag law is local in time, the layer's slow acceleration is not)")
    add_json_flag(c)
    c.set_defaults(func=run_calibrate)
    _register_campaign(dsub)


def _register_campaign(dsub: argparse._SubParsersAction) -> None:
    k = dsub.add_parser(
        "campaign", help="the stored, resumable DEM campaign (run | status | resume)",
        description="The campaign of issue 26 (docs/dem.md): 'run' stores its plan in --dir "
        "and works through it, one MPI rank per run; 'resume' goes on with a stored plan "
        "(finished runs skipped, interrupted ones resumed from their last restart, new ones "
        "continued from the steady state of the nearest-slope finished run of the same "
        "cell); 'status' prints done / running / partial / pending with cost estimates. "
        "Each finished run is copied to --results-dir as it ends. Run it niced: "
        "nohup nice -n 19 pillarflow dem campaign run &")
    ksub = k.add_subparsers(dest="campaign_command", metavar="CAMPAIGN_COMMAND")
    ksub.required = True
    cmp_ = ksub.add_parser(
        "compare", help="stiff vs soft contacts: U, h, force per pillar, forest share",
        description="Pair the runs given that differ only in the normal stiffness k_n and "
        "print, per quantity, both values, the difference and its 95 % bound from the runs' "
        "block standard errors.")
    cmp_.add_argument("--runs", nargs="+", type=Path, required=True,
                      help="result files or run directories")
    add_json_flag(cmp_)
    cmp_.set_defaults(func=run_campaign_command)
    for name, helptext in (("run", "store the plan in --dir and start the campaign"),
                           ("resume", "go on with the stored plan of --dir"),
                           ("status", "print the state of every planned run and the cost")):
        s = ksub.add_parser(name, help=helptext, description=helptext)
        s.add_argument("--dir", type=Path, default=Path("dem_campaign"),
                       help="campaign directory: plan.json, run directories, restarts "
                            "(default dem_campaign)")
        if name != "status":
            s.add_argument("--results-dir", type=Path, default=None,
                           help="where finished runs are stored as <name>.json (default: "
                                "the plan's, docs/data/dem_campaign/issue26)")
            s.add_argument("--max-runs", type=int, default=None,
                           help="stop after working on this many runs")
        if name == "run":
            s.add_argument("--plan-file", type=Path, default=None,
                           help="a plan document (JSON, as plan.json) instead of the default "
                                "campaign")
            s.add_argument("--max-time", type=float, default=None,
                           help="step limit of each run in sqrt(d/g) (default 250)")
        if name == "status":
            s.add_argument("--speed", type=float, default=None,
                           help="atom-steps/s assumed for the estimates (default: measured)")
            add_json_flag(s)
        s.set_defaults(func=run_campaign_command)


def run_campaign_command(args: argparse.Namespace) -> int:
    from ..dem import campaign

    if args.campaign_command == "compare":
        from ..dem.calibrate import load_results

        rows = campaign.compare_stiffness(load_results(args.runs),
                                          [p.stem if p.suffix == ".json" else p.name
                                           for p in args.runs])
        if args.json:
            print_json(rows)
        else:
            print("\n".join(campaign.compare_lines(rows)))
        return 0
    if args.campaign_command == "status":
        st = campaign.campaign_status(args.dir, atom_steps_per_s=args.speed)
        if args.json:
            print_json(st)
        else:
            print("\n".join(campaign.status_lines(st)))
        return 0
    if args.max_runs is not None and args.max_runs < 1:
        raise ParameterError(f"--max-runs = {args.max_runs} must be >= 1")
    if args.campaign_command == "run":
        if args.plan_file is not None:
            plan = campaign.read_plan_file(args.plan_file)
        else:
            kw = {} if args.max_time is None else {"max_time": args.max_time}
            plan = campaign.make_plan(results_dir=args.results_dir
                                      or Path("docs/data/dem_campaign/issue26"), **kw)
        campaign.write_plan(args.dir, plan)
    try:
        done = campaign.run_campaign(args.dir, results_dir=args.results_dir,
                                     max_runs=args.max_runs)
    except KeyboardInterrupt:
        return 130
    print(f"finished {len(done)} run(s): {', '.join(done) or '-'}")
    return 0


def _add_cell_flags(r: argparse.ArgumentParser) -> None:
    r.add_argument("--theta-deg", type=float, required=True, help="slope θ [deg]")
    r.add_argument("--h-over-d", type=float, required=True, help="target thickness h/d")
    r.add_argument("--chi-per-cm2", type=float, required=True, help="pillar density χ [cm⁻²]")
    r.add_argument("--cells", type=int, default=1, help="lattice cells per side (default 1)")
    r.add_argument("--np", type=int, default=1, help="MPI ranks (default 1)")
    r.add_argument("--max-steps", type=int, default=3_000_000,
                   help="step limit; a run stopped there is not steady (default 3000000)")
    r.add_argument("--seed", type=int, default=1,
                   help="seed of the grains' positions and sizes (default 1)")
    r.add_argument("--orientation-deg", type=float, default=0.0,
                   help="lattice axes vs slope [deg]: 0 (aligned), 45 (centred square), ...")
    r.add_argument("--arrangement", default="lattice", help="lattice | random")
    r.add_argument("--random-pillars", type=int, default=4,
                   help="pillars of a random arrangement (same χ)")
    r.add_argument("--grain-diameter-m", type=float, default=GRAIN_DIAMETER_M.value,
                   help=f"mean grain diameter d [m] (paper: {GRAIN_DIAMETER_M.text()})")
    r.add_argument("--pillar-diameter-m", type=float, default=PILLAR_DIAMETER_M.value,
                   help=f"pillar diameter D [m] (paper: {PILLAR_DIAMETER_M.text()})")
    r.add_argument("--bare-cell-d", type=float, default=20.0,
                   help="cell side for χ = 0 [grain diameters]")
    r.add_argument("--friction", type=float, default=GLASS_BEADS.friction,
                   help="grain friction μ_p (default %(default)s)")
    r.add_argument("--rolling-friction", type=float, default=GLASS_BEADS.rolling_friction,
                   help="rolling resistance μ_r (default %(default)s: calibrated on the bare "
                        "incline, docs/dem.md; 0 gives Silbert-type grains)")
    r.add_argument("--restitution", type=float, default=GLASS_BEADS.restitution,
                   help="restitution coefficient e (default %(default)s)")
    r.add_argument("--normal-stiffness", type=float, default=GLASS_BEADS.kn,
                   help="Hookean normal stiffness k_n [m g/d] (default %(default)g); the time "
                        "step is scaled to its contact time, dt = 1e-4 sqrt(2e5/k_n) "
                        "sqrt(d/g), and the chunks keep 0.1 sqrt(d/g)")


def _campaign_args(planned, args: argparse.Namespace) -> argparse.Namespace:
    """The ``dem run`` arguments of a planned campaign run (the run parser's defaults)."""
    parser = argparse.ArgumentParser(add_help=False)
    _add_cell_flags(parser)
    return parser.parse_args([*planned.flags(), "--np", str(args.np),
                              "--max-steps", str(args.max_steps)])


def _cell(args: argparse.Namespace) -> dict:
    """The cell's parameters from the parsed ``dem run`` flags (see dem.launch.cell_point)."""
    from ..dem.launch import CELL_KEYS

    return {k: getattr(args, k) for k in CELL_KEYS}


def _campaign_points(args: argparse.Namespace) -> list[tuple]:
    from ..dem.campaign import DEFAULT_CAMPAIGN

    return [(planned, _cell(_campaign_args(planned, args))) for planned in DEFAULT_CAMPAIGN]


MAX_CELLS = 64
"""Most lattice cells per side of one run (the campaign uses 1-2)."""

BYTES_PER_GRAIN = 2048.0
"""Memory of one grain in LAMMPS and the sampling arrays [bytes], an estimate."""

MAX_RUN_S = 86_400.0
"""Longest DEM run accepted [s]: a day at the fastest throughput measured."""


def estimated_grains(args: argparse.Namespace) -> float:
    """Free grains of the cell: side² × h × φ / (π d³ / 6), side = cells × lattice spacing
    1/√χ (or the bare cell's side), φ ≈ 0.6 (a flowing layer of spheres)."""
    import math

    d = args.grain_diameter_m
    chi_m2 = args.chi_per_cm2 * 1e4
    spacing = 1.0 / math.sqrt(chi_m2) if chi_m2 > 0 else args.bare_cell_d * d
    side = args.cells * spacing
    return side * side * args.h_over_d * d * 0.6 / (math.pi * d**3 / 6.0)


def check_run_size(args: argparse.Namespace) -> None:
    """Refuse a ``dem run`` that would not fit in memory or not finish in a day (before the
    cell is built: ``--cells 100000`` and ``--h-over-d 1e6`` grew to 21-24 GB)."""
    from .._validate import check_memory, check_range, check_work
    from ..dem.calibrate import MEASURED_ATOM_STEPS_PER_S, TYPICAL_STEPS

    check_range("h_over_d", args.h_over_d, 0.0, 1000.0, high_inclusive=True)
    check_range("chi_per_cm2", args.chi_per_cm2, 0.0, 1e4, low_inclusive=True)
    check_range("theta_deg", args.theta_deg, 0.0, 90.0)
    check_range("grain_diameter_m", args.grain_diameter_m, 0.0, 1.0, high_inclusive=True)
    check_range("bare_cell_d", args.bare_cell_d, 0.0, 1e4, high_inclusive=True)
    if not 1 <= args.cells <= MAX_CELLS:
        raise ParameterError(f"cells = {args.cells!r} is out of range; valid range: 1 <= "
                             f"cells <= {MAX_CELLS}")
    n = estimated_grains(args)
    check_memory(f"a DEM cell of ~{n:.3g} grains", n * BYTES_PER_GRAIN,
                 hint="fewer --cells or a smaller --h-over-d")
    fastest = max(v[2] for v in MEASURED_ATOM_STEPS_PER_S.values())
    steps = min(int(args.max_steps), TYPICAL_STEPS)
    check_work(f"a DEM run of ~{n:.3g} grains x {steps:.3g} steps at {fastest:.3g} "
               "atom-steps/s", n * steps / fastest, MAX_RUN_S, "s",
               hint="fewer --cells, a smaller --h-over-d or a lower --max-steps")


def run(args: argparse.Namespace) -> int:
    from ..dem import launch

    check_run_size(args)
    cfg, control, units = launch.cell_point(**_cell(args))
    if args.max_steps < 2 * control.chunk_steps:
        raise ParameterError(f"max_steps = {args.max_steps!r} is out of range; valid range: "
                             f"max_steps >= {2 * control.chunk_steps} (a chunk to settle and "
                             "one to measure)")
    out = args.out or launch.default_run_dir(
        theta_deg=args.theta_deg, h_over_d=args.h_over_d, chi_per_cm2=args.chi_per_cm2,
        arrangement=args.arrangement, seed=args.seed)
    launch.prepare_run_dir(out, resume=args.resume, force=args.force)
    try:
        result = launch.execute(cfg, control, units, out, nprocs=args.np, resume=args.resume,
                                labels=launch.arrangement_labels(args.arrangement,
                                                                 args.orientation_deg))
    except KeyboardInterrupt:
        print(f"pillarflow dem run: {launch.resume_hint(out, sys.argv[1:])}", file=sys.stderr)
        return 130
    if args.json:
        doc = {k: result[k] for k in RUN_KEYS}
        doc.update({k: v for k, v in result.items() if k not in RUN_KEYS})
        doc["out"] = str(out)
        print_json(doc)
    else:
        for k in RUN_KEYS:
            print(f"{k} = {result[k]}")
        print(f"out = {out}")
    return 0


def run_calibrate(args: argparse.Namespace) -> int:
    from ..dem import table
    from ..dem.calibrate import load_results, unique_runs
    from ..dem.launch import execute_campaign

    if args.plan:
        plan = table.plan_rows(_campaign_points(args), nprocs=args.np,
                               max_steps=args.max_steps, campaign_dir=args.campaign_dir,
                               runs=args.runs, speed=args.speed)
        if args.json:
            print_json(plan)
        else:
            print("\n".join(table.plan_lines(plan)))
        return 0
    dirs = list(args.runs)
    if args.execute:
        dirs += execute_campaign(_campaign_points(args), args.campaign_dir, nprocs=args.np)
    if not dirs:
        raise ParameterError("dem calibrate needs --runs DIR ... or --execute (see --plan)")
    dirs, repeats = unique_runs(dirs)
    for note in repeats:
        print(f"pillarflow dem calibrate: note: {note}", file=sys.stderr)
    results = load_results(dirs)
    if table.mixed_contacts(results):
        print("pillarflow dem calibrate: the runs use different contact parameters; beta, C_d "
              "and mu(I) are fitted only over runs of one contact model (give them "
              "separately)", file=sys.stderr)
    doc = table.calibration(dirs, results, include_unsteady=args.include_unsteady)
    if args.figure_dir is not None:
        doc["figures"] = table.write_figures(args.figure_dir, results, force=args.force,
                                             steady_only=not args.include_unsteady)
    if args.json:
        print_json(doc)
        return 0
    print("\n".join(table.calibration_lines(doc, dirs, results)))
    return 0
