"""``pillarflow reproduce``: the paper's study end to end on the virtual lab."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ._common import add_json_flag, add_threads_flag, print_json, threads_from


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "reproduce",
        help="replay the paper's whole study on the virtual lab and write a report",
        description="Runs the paper's protocol in the virtual lab (transient solver with the "
        "paper's parameters as truth: stopping curves, flow runs at 29.5° and h ≈ 10 d, "
        "repeats with scale noise), then the user pipeline (process, fit hstop, fit flow, "
        "scaling) and writes report.html, figures/*.png and the tables as CSV into --out. "
        "A killed run resumes from its cached records when started again with the same "
        "--out.",
    )
    p.add_argument("--out", type=Path, default=Path("reproduce_out"),
                   help="output directory (default: reproduce_out)")
    p.add_argument("--quick", action="store_true",
                   help="reduced campaign, the one the tests run (72 flow runs; measured 43 s "
                        "wall, 12 s CPU, on 2 shared cores under load)")
    p.add_argument("--jobs", type=int, default=1,
                   help=f"processes for the virtual runs (this machine has {os.cpu_count()})")
    p.add_argument("--n-boot", type=int, default=None,
                   help="bootstrap resamples (default 1000, 200 with --quick)")
    p.add_argument("--seed", type=int, default=2023, help="seed of the campaign")
    p.add_argument("--force", action="store_true",
                   help="empty a non-empty --out that is not a run of the same plan")
    add_threads_flag(p)
    add_json_flag(p)
    p.set_defaults(func=run)


class _Headed:
    """A text stream that prints a header line before the first thing written to it, so
    that a refusal before any progress stays one line."""

    def __init__(self, stream, header: str) -> None:
        self._stream = stream
        self._header: str | None = header

    def write(self, text: str) -> int:
        if self._header is not None and text:
            self._stream.write(self._header + "\n")
            self._header = None
        return self._stream.write(text)

    def flush(self) -> None:
        self._stream.flush()

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def run(args: argparse.Namespace) -> int:
    from .._fs import check_run_directory
    from ..reproduce.run import reproduce

    check_run_directory(args.out, "reproduce")
    threads = threads_from(args, share=args.jobs)  # per process of --jobs
    progress = _Headed(sys.stderr, f"pillarflow reproduce: {'quick' if args.quick else 'full'} "
                       f"campaign into {args.out} (progress below, on stderr)")
    doc = reproduce(args.out, quick=args.quick, jobs=args.jobs, force=args.force,
                    n_boot=args.n_boot, seed=args.seed, progress=progress)
    if args.json:
        print_json({**doc, "threads": threads})
    else:
        width = max(len(r["name"]) for r in doc["parameter_table"])
        print(f"{'parameter':<{width}}  {'published':>9}  {'recovered':>10}  {'± σ':>8}  "
              f"{'truth':>8}")
        for r in doc["parameter_table"]:
            def f(v, w=9, d=4):
                return f"{v:>{w}.{d}g}" if isinstance(v, float) else f"{'–':>{w}}"
            print(f"{r['name']:<{width}}  {f(r['published'])}  {f(r['recovered'], 10)}  "
                  f"{f(r['std'], 8, 2)}  {f(r['truth'], 8)}")
        print(f"report: {doc['paths']['report']}")
    return 0
