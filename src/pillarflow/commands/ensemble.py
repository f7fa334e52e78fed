"""``pillarflow ensemble``: probabilistic hazard maps and parameter studies on dask."""

from __future__ import annotations

import argparse
import sys

from ._common import add_json_flag, add_threads_flag, print_json, threads_from


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "ensemble",
        help="N runs drawn from a distribution of inputs, on dask.distributed: "
             "probability maps, distributions, Sobol' indices",
        description="Run N members of a scenario (steady model point, virtual lab run, "
        "terrain case) with inputs drawn from a fit's joint posterior (--posterior) and "
        "ranges or lists (--vary), on a local dask cluster (default: one worker per core), "
        "a given number of workers, or an existing scheduler. Results are reduced as they "
        "arrive into exceedance-probability maps with Monte-Carlo standard errors, per-cell "
        "quantiles and the distributions of runout, affected area and flux; each finished "
        "member is cached in --out, so the same command after a kill resumes. See "
        "docs/ensemble.md.",
    )
    p.add_argument("--scenario", required=True, choices=["steady", "lab", "terrain"],
                   help="what one member runs")
    p.add_argument("--case", default=None,
                   help="case file (TOML): the terrain case, or base values of the steady/lab "
                        "scenario (theta_deg = 29.5, ...)")
    p.add_argument("--posterior", default=None,
                   help="fit result JSON (fit flow --json, or reproduce's fits.json): draw "
                        "its parameters from their joint normal posterior")
    p.add_argument("--posterior-fit", default=None,
                   help="which fit of the posterior file (default: the inertial flow fit)")
    p.add_argument("--posterior-params", default=None, metavar="A,B",
                   help="draw only these parameters of the posterior (their joint marginal), "
                        "e.g. beta,cd for a terrain case")
    p.add_argument("--vary", action="append", default=[], metavar="NAME=LO:HI",
                   help="uniform range NAME=LO:HI or list NAME=a,b,c of an input (repeat)")
    p.add_argument("--members", type=int, required=True,
                   help="number of members N >= 1 (with --sensitivity: base samples)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="local worker processes (default: one per core; 0: serially, "
                            "without dask)")
    where.add_argument("--scheduler", default=None,
                       help="an existing dask scheduler: tcp://host:port or a scheduler file")
    p.add_argument("--seed", type=int, required=True,
                   help="seed of the inputs (same seed: identical maps)")
    p.add_argument("--out", required=True, help="ensemble directory (cache, maps, report)")
    p.add_argument("--sampling", default="random", choices=["random", "lhs", "sobol"],
                   help="plain Monte Carlo (default), Latin hypercube or scrambled Sobol'")
    p.add_argument("--sensitivity", action="store_true",
                   help="Saltelli design (N (k+2) members) and Sobol' indices of every "
                        "scalar output")
    p.add_argument("--chunk-size", type=int, default=None,
                   help="members per dask task (default: from the member's cost)")
    p.add_argument("--retry-failed", action="store_true",
                   help="on resume, run cached failed members again")
    p.add_argument("--connect-timeout-s", type=float, default=3.0,
                   help="how long to wait for --scheduler [s] (default 3)")
    p.add_argument("--no-report", dest="report", action="store_false",
                   help="skip report.html")
    p.add_argument("--force", action="store_true",
                   help="discard the cached members of another ensemble in --out")
    add_threads_flag(p)  # this process (--workers 0); a local dask worker runs 1
    add_json_flag(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..ensemble.posterior import load_posterior
    from ..ensemble.run import run_ensemble
    from ..errors import ParameterError

    if args.posterior is None and (args.posterior_params or args.posterior_fit):
        flag = "--posterior-params" if args.posterior_params else "--posterior-fit"
        raise ParameterError(f"{flag} goes with --posterior FILE (the fit whose parameters "
                             "are drawn); give --posterior or drop it")
    _check_out(args)
    post = (load_posterior(args.posterior, args.posterior_fit)
            if args.posterior is not None else None)
    if post is not None and args.posterior_params:
        post = post.marginal([n.strip() for n in args.posterior_params.split(",")])
    threads = threads_from(args)
    res = run_ensemble(args.scenario, case=args.case, members=args.members, seed=args.seed,
                       out=args.out, vary=args.vary, posterior=post, sampling=args.sampling,
                       workers=args.workers, scheduler=args.scheduler,
                       chunk_size=args.chunk_size, sensitivity=args.sensitivity,
                       force=args.force, report=args.report, progress=sys.stderr,
                       connect_timeout_s=args.connect_timeout_s,
                       retry_failed=args.retry_failed)
    doc = {**res.to_dict(), "threads": threads}
    if args.json:
        print_json(doc)
    else:
        print(f"{res.members_done} members done, {res.members_failed} failed, "
              f"{res.wall_s:.3g} s on {res.workers} workers; outputs in {args.out}")
        for k in ("Q_tilde", "runout_m"):
            if k in doc and doc[k].get("p50") is not None:
                print(f"{k}: p05 = {doc[k]['p05']:.4g}, p50 = {doc[k]['p50']:.4g}, "
                      f"p95 = {doc[k]['p95']:.4g}")
    return 0


def _check_out(args: argparse.Namespace) -> None:
    """``--out`` before any work: not a link, not another kind of run, no input inside it."""
    from .._fs import check_run_directory
    from ..ensemble.cache import MANIFEST, RUN_KIND

    inputs: list[tuple[str, str]] = [("--posterior", args.posterior), ("--case", args.case)]
    if args.case is not None and args.scenario == "terrain":
        from pathlib import Path

        from ..errors import PillarflowError

        if Path(args.case).is_file():
            try:
                from ..terrain.case import read_case
                from ..terrain.pipeline import case_input_paths

                inputs += case_input_paths(read_case(args.case))
            except PillarflowError:
                pass  # refused with its own message when the scenario is built
    check_run_directory(args.out, RUN_KIND, inputs=inputs, inputs_anywhere=True,
                        outputs=(MANIFEST, "summary.json", "members.csv", "report.html"))
