"""``pillarflow predict``: the steady model at a point or over a table of points."""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path

from .._fs import atomic_write_text
from ..steady import predict
from ._common import add_json_flag, check_writable, parse_values, print_json, value_grid
from ._lawflags import add_friction_flags, friction_from
from ._paramflags import add_param_flags, param_overrides

#: the model-parameter flags are generated from the parameter objects (see _paramflags)
add_override_flags = add_param_flags
overrides_from = param_overrides


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "predict",
        help="steady flow rate, velocity, Froude number through a forest",
        description="Steady uniform flow of the depth-averaged model with forest drag; the "
        "basal friction is the paper's μ(I) or any registered law (--friction). "
        "Each of --theta-deg, --h-over-d (or --h-m), --chi-per-cm2 takes a number, a list "
        "'a,b,c' "
        "or a range 'start:stop:num'; several values give a table over all combinations.",
    )
    p.add_argument("--theta-deg", required=True, help="slope θ [deg], 0 < θ < 90")
    thick = p.add_mutually_exclusive_group(required=True)
    thick.add_argument("--h-over-d", help="layer thickness h/d, > 0")
    thick.add_argument("--h-m", help="layer thickness h [m], > 0 (in place of --h-over-d)")
    p.add_argument("--chi-per-cm2", default="0", help="pillar density χ [cm⁻²] (default 0)")
    add_override_flags(p)
    add_friction_flags(p)
    p.add_argument("--out", type=Path, help="write the table as CSV to this file")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    add_json_flag(p)
    p.set_defaults(func=run)


COLUMNS = ("theta_deg", "h_over_d", "chi_per_cm2", "state", "Q_tilde", "U_m_s", "Q_kg_s",
           "Fr", "I_b", "h_m")


def run(args: argparse.Namespace) -> int:
    out = None if args.out is None else check_writable(args.out, args.force)  # before work
    theta = parse_values("theta_deg", args.theta_deg)
    h_key = "h_m" if args.h_m is not None else "h_over_d"
    hd = parse_values(h_key, getattr(args, h_key))
    chi = parse_values("chi_per_cm2", args.chi_per_cm2)
    friction, law_values = friction_from(args)
    grid = value_grid(theta, hd, chi)
    single = grid[0].size == 1
    inputs = [g.ravel() for g in grid]
    pred = predict(inputs[0], chi_per_cm2=inputs[2], **{h_key: inputs[1]}, friction=friction,
                   friction_params=law_values, **overrides_from(args))
    table = pred.to_dict()
    if args.out is not None:
        atomic_write_text(out, _csv(table))
    if args.json:
        doc = {k: (v[0] if single else v) for k, v in table.items()}
        doc["units"] = {"theta_deg": "degree", "h_over_d": "grain diameters",
                        "chi_per_cm2": "cm^-2", "U_m_s": "m/s", "Q_kg_s": "kg/s",
                        "Q_tilde": "Q/(rho W g^1/2 d^3/2)", "Fr": "1", "I_b": "1",
                        "h_m": "m"}
        doc["params"] = pred.params.to_dict()
        doc["friction"] = pred.friction
        if args.out is not None:
            doc["out"] = str(args.out)
        print_json(doc)
    elif args.out is None:
        sys.stdout.write(_csv(table))
    return 0


def _csv(table: dict) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMNS)
    for row in zip(*(table[c] for c in COLUMNS), strict=True):
        writer.writerow(["inf" if v is None else (f"{v:.10g}" if isinstance(v, float) else v)
                         for v in row])
    return buf.getvalue()
