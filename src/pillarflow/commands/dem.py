"""``pillarflow dem``: grain-scale DEM of a forest cell on LAMMPS (extra ``pillarflow[dem]``).

``dem run`` runs one cell to steady state and prints its measurements; ``dem calibrate``
fits β and C_d over finished runs (``--runs``) or runs the default campaign
(``--execute``); ``--plan`` only prints the campaign and its estimated cost.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

from ..dem.inputs import GLASS_BEADS
from ..errors import ParameterError, PillarflowError
from ..published import GRAIN_DIAMETER_M, PILLAR_DIAMETER_M
from ._common import add_json_flag, check_writable, print_json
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
                        "the stored campaign, 1.45-2.93e6 with rolling resistance 0.1, "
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


def _campaign_args(planned, args: argparse.Namespace) -> argparse.Namespace:
    """The ``dem run`` arguments of a planned campaign run (the run parser's defaults)."""
    parser = argparse.ArgumentParser(add_help=False)
    _add_cell_flags(parser)
    return parser.parse_args([*planned.flags(), "--np", str(args.np),
                              "--max-steps", str(args.max_steps)])


def _labels(arrangement: str, orientation_deg: float) -> dict:
    """What a result records of its pillar arrangement (``dem calibrate``'s table)."""
    return {"arrangement": str(arrangement), "orientation_deg": float(orientation_deg)}


def _print_plan(args: argparse.Namespace) -> int:
    """``dem calibrate --plan``: the campaign, each run's cost from measured throughput."""
    from ..dem.calibrate import load_results, measured_throughput, run_cost_s
    from ..dem.campaign import DEFAULT_CAMPAIGN
    from ..dem.inputs import build_system

    basis = measured_throughput(load_results(args.runs)) if args.runs else None
    if args.speed is not None and not args.speed > 0:
        raise ParameterError(f"--speed = {args.speed!r} must be > 0 atom-steps/s")
    rows = []
    for planned in DEFAULT_CAMPAIGN:
        cfg, _, _ = _point(_campaign_args(planned, args))
        n = build_system(cfg).n_free
        lo, mid, hi = run_cost_s(n, rolling_friction=cfg.contact.rolling_friction,
                                 max_steps=args.max_steps, throughput=basis,
                                 atom_steps_per_s=args.speed)
        rows.append({"group": planned.group, "name": planned.name,
                     "theta_deg": planned.theta_deg, "h_over_d": planned.h_over_d,
                     "chi_per_cm2": planned.chi_per_cm2, "n_grains": n,
                     "max_steps": args.max_steps, "estimated_wall_s": mid,
                     "estimated_wall_s_range": [lo, hi],
                     "command": " ".join(["pillarflow dem run", *planned.flags(), "--np",
                                          str(args.np), "--out",
                                          f"{args.campaign_dir}/{planned.name}", "--json"])})
    total = sum(r["estimated_wall_s"] for r in rows)
    total_range = [sum(r["estimated_wall_s_range"][i] for r in rows) for i in (0, 1)]
    source = ("--speed" if args.speed is not None else
              "the throughput of --runs" if basis else
              "the throughput measured in the stored campaign (docs/dem.md)")
    if args.json:
        print_json({"runs": rows, "estimated_total_wall_s": total,
                    "estimated_total_wall_s_range": total_range, "basis": source})
        return 0
    for r in rows:
        lo, hi = (v / 60 for v in r["estimated_wall_s_range"])
        print(f"{r['command']}    # {r['n_grains']} grains, "
              f"~{r['estimated_wall_s'] / 60:.0f} min ({lo:.0f}-{hi:.0f})")
    print(f"total ~ {total / 3600:.1f} core-hours ({total_range[0] / 3600:.1f}-"
          f"{total_range[1] / 3600:.1f}), one rank per run, from {source}")
    return 0


def _point(args: argparse.Namespace):
    from ..dem.inputs import ContactModel
    from ..dem.runner import RunControl
    from ..dem.setup import cell_config

    contact = ContactModel(friction=args.friction, rolling_friction=args.rolling_friction,
                           restitution=args.restitution)
    cfg, units = cell_config(
        theta_deg=args.theta_deg, h_over_d=args.h_over_d, chi_per_cm2=args.chi_per_cm2,
        cells=args.cells, orientation_deg=args.orientation_deg, arrangement=args.arrangement,
        n_random_pillars=args.random_pillars, grain_diameter_m=args.grain_diameter_m,
        pillar_diameter_m=args.pillar_diameter_m, bare_cell_d=args.bare_cell_d,
        seed=args.seed, contact=contact)
    control = RunControl(max_steps=args.max_steps,
                         settle_steps=min(RunControl().settle_steps,
                                          args.max_steps // 2 // 1000 * 1000))
    return cfg, control, units


def execute(cfg, control, units, out: Path, *, nprocs: int, resume: bool,
            labels: dict | None = None) -> dict:
    """Run one cell in-process (1 rank) or under ``mpiexec`` (several); return its result."""
    from ..dem._lammps_loader import lammps_module

    lammps_module()  # clear error if the extra is missing
    if nprocs < 1:
        raise ParameterError(f"--np = {nprocs} must be >= 1")
    if nprocs == 1:
        from ..dem.runner import DemRun

        dem = DemRun(cfg, control, out, units=units, labels=labels)
        try:
            dem.resume() if resume else dem.start()
            return dem.run().to_dict()
        finally:
            dem.close()
    from ..dem.worker import write_request

    write_request(out, cfg, control, units, resume=resume, labels=labels)
    mpiexec = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or \
        shutil.which("mpiexec")
    if mpiexec is None:
        raise PillarflowError("--np > 1 needs mpiexec (pip install pillarflow[dem])")
    cmd = [mpiexec, "-np", str(nprocs), sys.executable, "-m", "pillarflow.dem.worker",
           str(out)]
    proc = subprocess.run(cmd, stdout=sys.stderr, env=dict(os.environ))
    if proc.returncode != 0:
        raise PillarflowError(f"the MPI run failed (exit {proc.returncode}): {' '.join(cmd)}")
    return json.loads((out / "result.json").read_text())


def run(args: argparse.Namespace) -> int:
    cfg, control, units = _point(args)
    out = args.out or Path("dem_runs") / (
        f"theta{args.theta_deg:g}_h{args.h_over_d:g}_chi{args.chi_per_cm2:g}_"
        f"{args.arrangement}_seed{args.seed}")
    if out.exists() and any(out.iterdir()) and not (args.resume or args.force):
        raise ParameterError(f"--out = {str(out)!r} exists; pass --resume to continue it "
                             "or --force to start it again")
    if args.force and not args.resume and out.exists():
        for f in out.glob("restart.*"):
            f.unlink()
    try:
        result = execute(cfg, control, units, out, nprocs=args.np, resume=args.resume,
                         labels=_labels(args.arrangement, args.orientation_deg))
    except KeyboardInterrupt:
        from ..dem.runner import latest_restart

        last = latest_restart(out) if out.exists() else None
        again = " ".join(shlex.quote(a) for a in ["pillarflow", *sys.argv[1:]]
                         if a != "--force")
        where = (f"the last checkpoint is {last.name}" if last is not None
                 else "no checkpoint was written yet (the run starts again)")
        print(f"pillarflow dem run: interrupted; {where}; continue with: {again}"
              f"{'' if '--resume' in sys.argv else ' --resume'}", file=sys.stderr)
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
    from ..dem.calibrate import (
        arrangement_label,
        arrangement_table,
        compare_bare,
        fit_drag,
        fit_mu_of_i,
        load_results,
    )
    from ..dem.campaign import DEFAULT_CAMPAIGN

    if args.plan:
        return _print_plan(args)
    dirs = list(args.runs)
    if args.execute:
        for planned in DEFAULT_CAMPAIGN:
            out = args.campaign_dir / planned.name
            cfg, control, units = _point(_campaign_args(planned, args))
            if not (out / "result.json").exists():
                resume = out.exists() and any(out.glob("restart.*"))
                execute(cfg, control, units, out, nprocs=args.np, resume=resume,
                        labels=_labels(planned.arrangement, planned.orientation_deg))
            dirs.append(out)
    if not dirs:
        raise ParameterError("dem calibrate needs --runs DIR ... or --execute (see --plan)")
    results = load_results(dirs)
    contacts = {json.dumps(r.get("contact"), sort_keys=True) for r in results}
    mixed = len(contacts) > 1
    if mixed:
        print("pillarflow dem calibrate: the runs use different contact parameters; beta, C_d "
              "and mu(I) are fitted only over runs of one contact model (give them "
              "separately)", file=sys.stderr)

    def drag_fit(runs):
        return fit_drag(runs, steady_only=not args.include_unsteady)

    doc = {"drag": None if mixed else _optional(drag_fit, results),
           "mu_of_I": None if mixed else _optional(fit_mu_of_i, results),
           "bare_vs_mu_of_I": compare_bare(results), "runs": [str(d) for d in dirs],
           "include_unsteady": bool(args.include_unsteady),
           "steady": [bool(r["steady"]) for r in results]}
    labels = {arrangement_label(r).split(" (")[0] for r in results if r.get("n_pillars")}
    if len(labels) > 1 and not mixed:
        doc["arrangement"] = arrangement_table(results, steady_only=not args.include_unsteady)
    if args.figure_dir is not None:
        doc["figures"] = _figures(args.figure_dir, results, force=args.force,
                                  steady_only=not args.include_unsteady)
    if args.json:
        print_json(doc)
        return 0
    print("run                              μ_r   e     θ[°]  χ[cm⁻²]  steady  h/d    φ      "
          "U[√gd]  Fr     F/ρgh²Dcosθ  u_s/U  budget")
    for path, r in zip(dirs, results, strict=True):
        def num(key: str, r: dict = r) -> float:
            v = r.get(key)
            return math.nan if v is None else float(v)

        u_red = num("U_reduced")
        name = path.name if path.is_dir() or path.name != "result.json" else path.parent.name
        c = r.get("contact") or {}
        print(f"{name[-32:]:32s} {c.get('rolling_friction', math.nan):<5.3g} "
              f"{c.get('restitution', math.nan):<4.2g} {r['theta_deg']:5.1f} "
              f"{r['chi_per_cm2']:6.2f}   "
              f"{'yes' if r['steady'] else 'no ':3s}   {r['h_over_d']:5.2f} {r['phi']:.3f}  "
              f"{u_red:6.3f}  {r['Fr']:.3f}  {num('F_pillar_normalised'):9.3f}  "
              f"{num('u_surface_over_U'):5.2f}  "
              f"{r['momentum_balance_rel_error']:+.3f}")
    d = doc["drag"]
    if d is None:
        print("beta, C_d: not fitted (needs >= 2 steady runs with pillars at different Fr; "
              "see --include-unsteady)")
    else:
        print(f"beta = {d['beta']:.3g} ± {d['beta_std']:.2g}  (paper 1.5 ± 0.1; "
              f"MoT-Voellmy 1.25)")
        print(f"C_d  = {d['cd']:.3g} ± {d['cd_std']:.2g}  (paper 3 ± 1; MoT-Voellmy 0.5)")
        print(f"fit over {d['n_runs']} {'runs' if args.include_unsteady else 'steady runs'}, "
              f"{d['dof']} degree(s) of freedom, reduced chi2 = {d['redchi2']:.3g}")
        if d["n_boot"]:
            print(f"bootstrap over runs (95 %): beta in [{d['beta_ci95'][0]:.3g}, "
                  f"{d['beta_ci95'][1]:.3g}], C_d in [{d['cd_ci95'][0]:.3g}, "
                  f"{d['cd_ci95'][1]:.3g}] ({d['n_boot']} resamples)")
        if d["note"]:
            print(f"note: {d['note']}")
    for a in doc.get("arrangement") or []:
        spread = a["F_normalised_std"]
        spread_text = "" if math.isnan(spread) else f" ± {spread:.3f} (run-to-run)"
        print(f"arrangement {a['arrangement']:14s} chi = {a['chi_per_cm2']:g}: {a['n_runs']} "
              f"run(s), F/(ρgh²D cosθ) = {a['F_normalised_mean']:.3f}{spread_text}"
              f", beta_eff = {a['beta_eff_mean']:.3f} (C_d = {a['cd_used']:.3g})")
    m = doc["mu_of_I"]
    if m is not None:
        print(f"DEM mu(I): theta1 = {m['theta1_deg']:.2f}°, theta2 = {m['theta2_deg']:.2f}°, "
              f"I0 = {m['i0']:.3g}  (paper 22.2°, 36.6°, 0.35)")
    for b in doc["bare_vs_mu_of_I"]:
        print(f"bare θ = {b['theta_deg']:g}°: I_b = {b['I_b']:.3g}, tanθ = "
              f"{b['mu_dem']:.3f}, paper μ(I_b) = {b['mu_paper']:.3f}"
              f"{'' if b['steady'] else '  (not steady)'}")
    return 0


def _figures(figure_dir: Path, results: list[dict], *, force: bool, steady_only: bool
             ) -> list[str]:
    """Write the campaign's figures; refuse to overwrite existing files."""
    from ..dem.calibrate import fit_drag
    from ..viz.dem_plots import plot_drag, plot_profiles

    figure_dir.mkdir(parents=True, exist_ok=True)
    paths = [figure_dir / "profiles.png"]
    figs = [plot_profiles(results)]
    try:
        fit = fit_drag(results, steady_only=steady_only)
    except ParameterError:
        fit = None
    if any(r.get("n_pillars", 0) for r in results):
        paths.append(figure_dir / "drag.png")
        figs.append(plot_drag(results, fit))
    for path in paths:
        check_writable(path, force=force, what="--figure-dir file")
    for path, fig in zip(paths, figs, strict=True):
        fig.savefig(path, dpi=120)
    return [str(p) for p in paths]


def _optional(fit, results):
    """``fit(results).to_dict()``, or None when there are too few suitable runs."""
    try:
        return fit(results).to_dict()
    except ParameterError:
        return None
