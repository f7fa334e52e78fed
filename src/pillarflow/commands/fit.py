"""``pillarflow fit``: the paper's fits from CSV tables, with uncertainties.

``pillarflow fit hstop FILE.csv`` — stopping curves (θ1 per density, θ2, λ; the linear law
tan θ1(χ); the global α fit). ``pillarflow fit flow FILE.csv`` — I0 on χ = 0, then β
(and C_d, ``--inertial``, the default) on χ > 0. ``pillarflow fit scaling FILE.csv`` —
slope b of Pouliquen's scaling. ``--json`` prints one JSON document; ``--plot OUT.png``
draws the data with the fitted curves (never overwriting a file without ``--force``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .._fs import save_figure
from ..params import PAPER
from ..published import help_text
from ._common import add_json_flag, check_outputs, figure_path, print_json
from ._paramflags import plain_text


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", type=Path, help="CSV table")
    p.add_argument("--n-boot", type=int, default=1000,
                   help="bootstrap resamples for the 95%% intervals (default 1000; 0: none)")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default 0)")
    p.add_argument("--plot", type=Path, default=None, help="write a figure (PNG/SVG/PDF)")
    p.add_argument("--force", action="store_true", help="overwrite --plot if it exists")
    add_json_flag(p)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fit", help="fit h_stop, I0, beta, C_d, Pouliquen's b to data",
                       description=plain_text(__doc__ or ""))
    fsub = p.add_subparsers(dest="fit_kind", metavar="KIND")
    fsub.required = True

    h = fsub.add_parser("hstop", help="stopping curves h_stop(theta, chi) (paper Fig. 2)",
                        description="Columns chi_per_cm2, theta_deg, hstop_over_d "
                        "[, hstop_std_over_d]. theta2 and lambda shared, theta1 per density; "
                        "then tan theta1 = tan theta1(0) + alpha chi D d.")
    _common(h)
    h.add_argument("--no-global-alpha", action="store_true",
                   help="skip the global fit with alpha directly")
    h.set_defaults(func=run_hstop)

    f = fsub.add_parser("flow", help="I0, beta, C_d from steady flow rates (paper Fig. 6)",
                        description="Columns chi_per_cm2, theta_deg, h_over_d, Q_tilde "
                        "[, Q_tilde_std]. If chi = 0 rows exist and --i0 is not given, I0 is "
                        "fitted on them first; then beta (and cd with --inertial) on chi > 0 "
                        "rows with theta1, theta2 and I0 fixed, as in the paper.")
    _common(f)
    f.add_argument("--inertial", action=argparse.BooleanOptionalAction, default=True,
                   help="fit C_d with the inertial model (default); --no-inertial: C_d = 0")
    f.add_argument("--theta1-deg", type=float, default=None,
                   help=f"theta1 of the bare incline [deg] (default {PAPER.friction.theta1_deg:g})")
    f.add_argument("--theta2-deg", type=float, default=None,
                   help=f"theta2 [deg] (default {PAPER.friction.theta2_deg:g})")
    f.add_argument("--i0", type=float, default=None, help="fix I0 at this value (no I0 fit)")
    f.add_argument("--residuals", default="log", help="log (default), relative or absolute")
    f.add_argument("--stopping", type=Path, default=None, metavar="STOP.csv",
                   help="stopping table: theta1, theta2 are taken from its fit (as 'fit "
                   "hstop' does it, same --n-boot/--seed) and their uncertainty is "
                   "propagated into I0, beta, cd (the numbers of 'pillarflow reproduce')")
    f.add_argument("--theta1-std-deg", type=float, default=0.0,
                   help="standard deviation of --theta1-deg [deg], propagated (default 0)")
    f.add_argument("--theta2-std-deg", type=float, default=0.0,
                   help="standard deviation of --theta2-deg [deg], propagated (default 0)")
    f.set_defaults(func=run_flow)

    s = fsub.add_parser("scaling", help="slope b of Pouliquen's Q = b (h/d)^1.5 h/h_stop",
                        description="Columns as for 'fit flow'. Uses the h_stop law given by "
                        "--theta1-deg --theta2-deg --lambda --alpha (default: the paper's).")
    _common(s)
    s.add_argument("--theta1-deg", type=float, default=None,
                   help=f"theta1 of h_stop's law at chi = 0 [deg] {help_text('theta1_deg')}")
    s.add_argument("--theta2-deg", type=float, default=None,
                   help=f"theta2 of h_stop's law [deg] {help_text('theta2_deg')}")
    s.add_argument("--lambda", dest="lambda_", type=float, default=None,
                   help=f"prefactor lambda of h_stop's law {help_text('lambda')}")
    s.add_argument("--alpha", type=float, default=None,
                   help=f"slope alpha of tan theta1 against chi D d {help_text('alpha')}")
    s.add_argument("--residuals", default="log", help="log (default), relative or absolute")
    s.add_argument("--stopping", type=Path, default=None, metavar="STOP.csv",
                   help="stopping table: the h_stop law (theta1, theta2, lambda, alpha) is "
                   "taken from its fit instead of the flags")
    s.set_defaults(func=run_scaling)


def _plot_target(args: argparse.Namespace) -> Path | None:
    """The figure file that will be written (``fig`` → ``fig.png``), checked before the fit."""
    if args.plot is None:
        return None
    inputs = [p for p in (args.file, getattr(args, "stopping", None)) if p is not None]
    return check_outputs([("--plot", figure_path(args.plot))], force=args.force,
                         inputs=inputs)[0]


def _emit(args: argparse.Namespace, doc: dict, text: str) -> None:
    if args.json:
        print_json(doc)
    else:
        print(text)


def _save(fig, path: Path) -> None:
    save_figure(fig, path, dpi=150)
    print(f"wrote {path}", file=sys.stderr)


def run_hstop(args: argparse.Namespace) -> int:
    from ..fitting import fit_hstop, read_stopping_csv
    plot = _plot_target(args)
    data = read_stopping_csv(args.file)
    import numpy as np

    from ..errors import DataFormatError

    for name in ("theta_deg", "hstop_over_d"):
        if np.unique(np.asarray(getattr(data, name))).size < 2:
            raise DataFormatError(f"{args.file}: every {name} is the same value; the stopping "
                                  "law needs h_stop at two or more slopes (and thicknesses) "
                                  "to be fitted")
    res = fit_hstop(data, n_boot=args.n_boot, seed=args.seed,
                    global_alpha=not args.no_global_alpha)
    doc = res.to_dict()
    if plot is not None:
        from ..viz.fit_plots import plot_hstop_fit
        _save(plot_hstop_fit(data, res), plot)
        doc["plot"] = str(plot)
    _emit(args, doc, str(res))
    return 0


def run_flow(args: argparse.Namespace) -> int:
    from ..fitting import fit_flow_sequence, read_flow_csv
    plot = _plot_target(args)
    data = read_flow_csv(args.file)
    params, angles = _flow_angles(args)
    res = fit_flow_sequence(data, inertial=args.inertial, params=params,
                            fit_i0=args.i0 is None, residuals=args.residuals,
                            n_boot=args.n_boot, seed=args.seed, angles=angles)
    doc = res.to_dict()
    if plot is not None:
        from ..viz.fit_plots import plot_flow_fit
        other = None
        if args.inertial:  # the C_d = 0 fit for the dashed lines of Fig. 6
            other = fit_flow_sequence(data, inertial=False, params=params,
                                      fit_i0=args.i0 is None, residuals=args.residuals,
                                      n_boot=0, angles=angles)
        _save(plot_flow_fit(data, inertial=res if args.inertial else None,
                            noninertial=other if args.inertial else res), plot)
        doc["plot"] = str(plot)
    _emit(args, doc, str(res))
    return 0


MAX_ANGLE_STD_DEG = 10.0
"""Largest standard error of a friction angle [deg]: wider leaves no steady window
θ1 < θ < θ2 in the draws (θ2 − θ1 is 14.4° in the paper)."""


def _stopping_fit(args: argparse.Namespace, flags: tuple[str, ...]):
    """The stopping fit of ``--stopping`` (None without it); refuses conflicting flags."""
    from ..errors import ParameterError
    from ..fitting import fit_hstop, read_stopping_csv
    if args.stopping is None:
        return None
    given = [f for f in flags if getattr(args, f.lstrip("-").replace("-", "_").replace(
        "lambda", "lambda_"), None) not in (None, 0.0)]
    if given:
        raise ParameterError(f"--stopping = {str(args.stopping)!r} gives the angles; it "
                             f"cannot be combined with {', '.join(given)}")
    return fit_hstop(read_stopping_csv(args.stopping), params=PAPER, n_boot=args.n_boot,
                     seed=args.seed)


def _flow_angles(args: argparse.Namespace):
    """(params, angles) of ``fit flow``: from --stopping, or the flags with their std."""
    from ..fitting.angles import FrictionAngles
    stop = _stopping_fit(args, ("--theta1-deg", "--theta2-deg", "--theta1-std-deg",
                                "--theta2-std-deg"))
    if stop is not None:
        return stop.params.replace(i0=args.i0), FrictionAngles.from_stopping_fit(stop)
    from .._validate import check_range

    for name in ("theta1_std_deg", "theta2_std_deg"):  # 1e308 overflowed inside the fit
        check_range(name, getattr(args, name), 0.0, MAX_ANGLE_STD_DEG, low_inclusive=True,
                    high_inclusive=True)
    params = PAPER.replace(theta1_deg=args.theta1_deg, theta2_deg=args.theta2_deg,
                           i0=args.i0)
    angles = FrictionAngles.from_std(params.friction.theta1_deg, params.friction.theta2_deg,
                                     args.theta1_std_deg, args.theta2_std_deg)
    return params, angles


def run_scaling(args: argparse.Namespace) -> int:
    from ..errors import DataFormatError
    from ..fitting import fit_scaling, read_flow_csv
    plot = _plot_target(args)
    data = read_flow_csv(args.file)
    stop = _stopping_fit(args, ("--theta1-deg", "--theta2-deg", "--lambda", "--alpha"))
    params = stop.params if stop is not None else PAPER.replace(
        theta1_deg=args.theta1_deg, theta2_deg=args.theta2_deg, lambda_=args.lambda_,
        alpha=args.alpha)
    chis = [float(c) for c in data.densities]
    main = fit_scaling(data, params=params, densities=[0.0] if 0.0 in chis else None,
                       residuals=args.residuals, n_boot=args.n_boot, seed=args.seed,
                       stopping=stop)
    per, notes = [], []
    for c in chis:
        try:
            per.append(fit_scaling(data, params=params, densities=[c],
                                   residuals=args.residuals, n_boot=args.n_boot,
                                   seed=args.seed))
        except DataFormatError as exc:  # too few usable points at this density
            per.append(None)
            notes.append(f"chi_per_cm2 = {c:g}: no slope ({exc})")
    doc = main.to_dict()
    doc["per_density"] = [{"chi_per_cm2": c, "b": None, "b_std": None, "b_ci95": None,
                           "n_points": 0, "redchi2": None} if r is None else
                          {"chi_per_cm2": c, "b": r.value("b"), "b_std": r["b"].std,
                           "b_ci95": None if r["b"].ci95 is None else list(r["b"].ci95),
                           "n_points": r.n_points, "redchi2": r.redchi2,
                           "weights": r.weights, "covariance_method": r.covariance_method,
                           "diagnostics": r.to_dict()["diagnostics"],
                           "warnings": list(r.warnings)}
                          for c, r in zip(chis, per, strict=True)]
    doc["warnings"] = list(doc.get("warnings", [])) + notes
    chis = [c for c, r in zip(chis, per, strict=True) if r is not None]
    per = [r for r in per if r is not None]
    if plot is not None:
        from ..viz.fit_plots import plot_scaling_fit
        _save(plot_scaling_fit(data, main, per, params=params), plot)
        doc["plot"] = str(plot)
    text = str(main) + "\n" + "\n".join(
        f"  chi_per_cm2 = {c:g}: b = {r.value('b'):.4g} ± {r['b'].std:.2g}"
        for c, r in zip(chis, per, strict=True))
    _emit(args, doc, text)
    return 0
