"""``pillarflow design``: the forest needed to cut a flow, or the cut a forest gives."""

from __future__ import annotations

import argparse
import math

from .._validate import check_range
from ..design import M2_PER_HECTARE, critical_density, flux_ratio_point
from ..errors import ParameterError
from ..params import PAPER, PER_CM2, RANGES, apply_overrides
from ._common import add_json_flag, print_json
from ._paramflags import add_param_flags, param_overrides


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "design",
        help="critical forest density for a target flux reduction (or the reduction of a forest)",
        description="Mitigation questions of the paper's discussion. Give --target-ratio R "
        "for the density χ_c at which the steady flux falls to R times the bare-incline flux, "
        "or --chi-per-cm2 C for the ratio a forest gives. The thickness is held fixed. For "
        "trees set --pillar-diameter-m to the trunk diameter and --h-m to the flow depth.",
    )
    p.add_argument("--theta-deg", type=float, required=True, help="slope θ [deg]")
    size = p.add_mutually_exclusive_group(required=True)
    size.add_argument("--h-m", type=float, help="flow thickness h [m]")
    size.add_argument("--h-over-d", type=float, help="flow thickness h/d")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--target-ratio", type=float, help="wanted Q(χ)/Q(0), 0 < R < 1")
    what.add_argument("--chi-per-cm2", type=float, help="forest density χ [cm⁻²]")
    p.add_argument("--no-inertial", dest="inertial", action="store_false",
                   help="neglect the inertial drag (C_d = 0, the paper's closed form)")
    add_param_flags(p)
    p.add_argument("--posterior", default=None,
                   help="fit result JSON (fit flow --json or reproduce's fits.json): the "
                        "density reaching --target-ratio with --confidence over the fit's "
                        "posterior")
    p.add_argument("--posterior-fit", default=None,
                   help="which fit of the posterior file (default: the inertial flow fit)")
    p.add_argument("--confidence", type=float, default=0.95,
                   help="wanted probability of reaching the target, 0 < C < 1 (default 0.95)")
    p.add_argument("--draws", type=int, default=1000,
                   help="posterior draws for --posterior (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the posterior draws")
    add_json_flag(p)
    p.set_defaults(func=run)
    from .design_map import attach_map_subcommand  # `design map`: a forest map, per cell

    attach_map_subcommand(p)


def run(args: argparse.Namespace) -> int:
    params = apply_overrides(PAPER, param_overrides(args))
    if not 0 < args.theta_deg < 90:
        raise ParameterError(f"theta_deg = {args.theta_deg!r} is out of range; "
                             "valid range: 0 < theta_deg < 90")
    theta = math.radians(args.theta_deg)
    h_m = args.h_m if args.h_m is not None else args.h_over_d * params.grains.diameter_m
    check_range("h_m", h_m, 0.0, RANGES["h_m"][1], high_inclusive=True)  # a physical layer
    if not params.drag.cd or args.inertial:
        use = params
    else:
        use = params.replace(cd=0.0)
    if getattr(args, "posterior", None) is not None:
        return _run_with_posterior(args, theta, h_m, use)
    if args.target_ratio is not None:
        res = critical_density(theta, h_m, args.target_ratio, params=use,
                               inertial=args.inertial)
        doc = res.to_dict()
        text = (f"chi_c = {res.chi_m2:.4g} m^-2 = {res.chi_per_cm2:.4g} cm^-2 = "
                f"{res.stems_per_hectare:.4g} stems per hectare (spacing {res.spacing_m:.4g} m, "
                f"forest term beta*chi*h*D = {res.forest_term:.4g})")
    else:
        chi = args.chi_per_cm2 * PER_CM2
        if chi < 0 or chi * use.drag.pillar_diameter_m**2 >= 1:
            raise ParameterError(f"chi_per_cm2 = {args.chi_per_cm2!r} is out of range; valid "
                                 f"range: 0 <= chi_per_cm2 < "
                                 f"{1 / (use.drag.pillar_diameter_m**2 * PER_CM2):g}")
        ratio = flux_ratio_point(theta, h_m, chi, params=use)
        doc = {"flux_ratio": ratio, "theta_deg": args.theta_deg, "h_m": h_m,
               "chi_per_cm2": args.chi_per_cm2, "chi_m2": chi,
               "chi_stems_per_ha": chi * M2_PER_HECTARE, "inertial": bool(use.drag.cd > 0)}
        text = (f"Q(chi)/Q(0) = {ratio:.4g} (chi = {chi:.4g} m^-2 = "
                f"{chi * M2_PER_HECTARE:.4g} stems per hectare)")
    if args.json:
        print_json(doc)
    else:
        print(text)
    return 0


def _run_with_posterior(args: argparse.Namespace, theta: float, h_m: float, use) -> int:
    """``--posterior``: the density reaching the target with ``--confidence`` (issue 14)."""
    from ..ensemble.design import design_with_confidence
    from ..ensemble.posterior import load_posterior

    if args.target_ratio is None:
        raise ParameterError("--posterior needs --target-ratio (the density reaching a "
                             "target with a confidence)")
    post = load_posterior(args.posterior, args.posterior_fit)
    given = param_overrides(args)
    clash = [k for k in (*post.names, *post.fixed) if k in given]
    if clash:
        k = clash[0]
        held = (f"held fixed at {post.fixed[k]:g}" if k in post.fixed else "fitted")
        raise ParameterError(f"--{k.replace('_', '-')} = {given[k]!r} conflicts with "
                             f"--posterior: the fit {post.source} has {k} {held}; drop the "
                             "flag (the fit's own parameters are used)")
    if not args.inertial and "cd" in post.names:
        raise ParameterError(f"--no-inertial conflicts with --posterior: the fit {post.source} "
                             "fitted cd; drop --no-inertial or choose a non-inertial fit with "
                             "--posterior-fit")
    res = design_with_confidence(theta, h_m, args.target_ratio, post,
                                 confidence=args.confidence, params=use,
                                 inertial=args.inertial, n_draws=args.draws, seed=args.seed)
    if args.json:
        print_json(res.to_dict())
    else:
        c = f"{100 * res.confidence:.3g}%"
        lo, hi = res.chi_ci95_m2
        c_lo, c_hi = res.chi_central95_m2
        print(f"chi_c = {res.chi_m2:.4g} m^-2 = {res.chi_per_cm2:.4g} cm^-2 reaches "
              f"Q(chi)/Q(0) <= {res.target_ratio:.4g} with {c} confidence over the fit's "
              f"posterior\n"
              f"  {res.chi_m2:.4g} m^-2: the {c} quantile of chi_c over {res.n_used} "
              f"posterior draws (the design density)\n"
              f"  {lo:.4g}-{hi:.4g} m^-2: where that quantile lies given {res.n_used} draws "
              f"(95% Monte-Carlo interval; more --draws narrow it)\n"
              f"  {res.chi_point_m2:.4g} m^-2: chi_c at the fit's best-fit parameters\n"
              f"  {c_lo:.4g}-{c_hi:.4g} m^-2: central 95% interval of chi_c over the "
              f"posterior (its own uncertainty)")
    return 0
