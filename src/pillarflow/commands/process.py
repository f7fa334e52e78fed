"""``pillarflow process``: scale records → steady flow rates, repeat averages, figure, table."""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .._fs import distinct_inputs, save_figure
from ..errors import ParameterError
from ..params import PAPER
from ._common import add_json_flag, check_outputs, figure_path, print_json
from ._paramflags import add_param_flags, param_overrides


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "process",
        help="steady flow rate <Q> of lab scale records (M(t) CSV files)",
        description="Read scale records (CSV: time_s, mass_kg or mass_g; '# key = value' "
        "metadata), find each run's steady window, fit <Q> with its uncertainty, average "
        "repeats of the same conditions and give Q_tilde, U, Fr, I_b. Conditions come from "
        "each file's metadata unless given by the flags below (which then apply to every file).",
    )
    p.add_argument("files", nargs="+", type=Path, metavar="FILE.csv", help="scale records")
    g = p.add_argument_group("run conditions (override the files' metadata)")
    g.add_argument("--theta-deg", type=float, help="slope θ [deg]")
    g.add_argument("--chi-per-cm2", type=float, help="pillar density χ [cm⁻²]")
    g.add_argument("--h-over-d", type=float,
                   help="measured layer thickness h/d (not with --h-mm)")
    g.add_argument("--h-mm", type=float,
                   help="measured layer thickness h [mm] (not with --h-over-d)")
    g.add_argument("--gate-mm", type=float, help="gate aperture H [mm]")
    a = p.add_argument_group("analysis")
    a.add_argument("--smooth-s", type=float, default=1.0,
                   help="Savitzky-Golay window of Q(t) [s] (default 1)")
    a.add_argument("--min-plateau-s", type=float, default=3.0,
                   help="shortest steady window [s] (default 3)")
    add_param_flags(p)
    p.add_argument("--plot", type=Path, metavar="OUT.png",
                   help="figure of M(t) with the steady windows and Q(t) inset (PNG/SVG/PDF)")
    p.add_argument("--out", type=Path, metavar="TABLE.csv",
                   help="write the tidy campaign table (one row per set of conditions)")
    p.add_argument("--runs-out", type=Path, metavar="RUNS.csv",
                   help="write one row per run")
    p.add_argument("--force", action="store_true", help="overwrite --plot/--out/--runs-out")
    add_json_flag(p)
    p.set_defaults(func=run)


RUN_JSON_KEYS = ("file", "run_id", "theta_deg", "chi_per_cm2", "h_over_d", "h_mm", "gate_mm",
                 "Q_kg_s", "Q_std_kg_s", "t_start_s", "t_end_s", "Q_tilde", "Q_tilde_std",
                 "U_m_s", "Fr", "I_b", "steady", "reason", "n_spikes", "tare_kg", "warnings")
GROUP_JSON_KEYS = ("theta_deg", "chi_per_cm2", "h_over_d", "h_mm", "gate_mm", "n_repeats",
                   "n_runs", "Q_kg_s", "Q_std_kg_s", "Q_spread_kg_s", "Q_tilde", "Q_tilde_std",
                   "U_m_s", "Fr", "I_b", "run_ids")


def _fmt(v: float, spec: str = ".4g") -> str:
    return "nan" if v != v else format(v, spec)


class _WarningLines:
    """Every Python warning of a block as one ``PROG: warning: Category: message`` line on
    stderr, at once (progress through a long list of files), each distinct line once."""

    def __init__(self, prog: str) -> None:
        self.prog = prog
        self.seen: set[str] = set()

    @contextlib.contextmanager
    def caught(self) -> Iterator[None]:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            yield
        for w in caught:
            text = " ".join(str(w.message).split())
            line = f"{self.prog}: warning: {w.category.__name__}: {text}"
            if line not in self.seen:
                self.seen.add(line)
                print(line, file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from ..lab import Campaign, PlateauOptions, analyse_run

    if args.h_mm is not None and args.h_over_d is not None:
        raise ParameterError(
            f"--h-mm = {args.h_mm:g} and --h-over-d = {args.h_over_d:g} are both given; give "
            "one of them (h_mm = h_over_d × d)")
    params = PAPER.replace(**param_overrides(args))
    options = PlateauOptions(smooth_s=args.smooth_s, min_plateau_s=args.min_plateau_s)
    plot = figure_path(args.plot) if args.plot is not None else None
    outputs = [(plot, "--plot"), (args.out, "--out"), (args.runs_out, "--runs-out")]
    distinct_inputs(args.files, "FILE.csv")
    check_outputs([(flag, path) for path, flag in outputs], force=args.force,
                  inputs=args.files)
    conditions = {"theta_deg": args.theta_deg, "chi_per_cm2": args.chi_per_cm2,
                  "h_over_d": args.h_over_d, "h_mm": args.h_mm, "gate_mm": args.gate_mm}
    results = []
    say = _WarningLines("pillarflow process")
    for path in args.files:
        with say.caught():
            results.append(analyse_run(path, params=params, options=options, **conditions))
    campaign = Campaign(results, params)
    with say.caught():
        groups = campaign.groups()
        if args.out is not None:
            campaign.table().to_csv(args.out, force=True)
        if args.runs_out is not None:
            campaign.run_table().to_csv(args.runs_out, force=True)
    if args.plot is not None:
        from ..viz.lab_plots import plot_runs

        save_figure(plot_runs(results), plot, dpi=150)
    if args.json:
        doc: dict[str, Any] = {}
        runs = [{k: r.to_dict()[k] for k in RUN_JSON_KEYS} for r in results]
        if len(runs) == 1:
            doc.update(runs[0])
        doc["runs"] = runs
        doc["groups"] = [{k: g.to_dict()[k] for k in GROUP_JSON_KEYS} for g in groups]
        doc["units"] = {"Q_kg_s": "kg/s", "t_start_s": "s", "Q_tilde": "Q/(rho W g^1/2 d^3/2)",
                        "U_m_s": "m/s", "h_mm": "mm", "theta_deg": "degree",
                        "chi_per_cm2": "cm^-2",
                        "Q_std_kg_s": "standard error (runs: of the fit; groups: of the mean)"}
        doc["params"] = params.to_dict()
        for path, flag in outputs:
            if path is not None:
                doc[flag.strip("-").replace("-", "_")] = str(path)
        print_json(doc)
        return 0
    out = sys.stdout
    out.write("run_id  steady  Q_kg_s  Q_std_kg_s  t_start_s  t_end_s  Q_tilde\n")
    for r in results:
        out.write(f"{r.run_id}  {'yes' if r.steady else 'NO'}  {_fmt(r.Q_kg_s, '.6g')}  "
                  f"{_fmt(r.Q_std_kg_s, '.2g')}  {_fmt(r.t_start_s, '.3f')}  "
                  f"{_fmt(r.t_end_s, '.3f')}  {_fmt(r.Q_tilde)}\n")
    if any(g.n_runs > 1 for g in groups):
        out.write("\ntheta_deg  chi_per_cm2  h_over_d  n_repeats  Q_kg_s  Q_std_kg_s  Q_tilde  "
                  "Q_tilde_std\n")
        for g in groups:
            out.write(f"{_fmt(g.theta_deg)}  {_fmt(g.chi_per_cm2)}  {_fmt(g.h_over_d)}  "
                      f"{g.n_repeats}  {_fmt(g.Q_kg_s, '.6g')}  {_fmt(g.Q_std_kg_s, '.2g')}  "
                      f"{_fmt(g.Q_tilde)}  {_fmt(g.Q_tilde_std, '.2g')}\n")
    return 0
