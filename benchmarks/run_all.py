"""Run every benchmark in turn, each printing its figures, its ratios against a baseline
measured in the same run, and whether each target was met (DESIGN §5). One core unless a
benchmark says otherwise: NUMBA_NUM_THREADS=1 is set for all but the terrain benchmark
(which compares one and two threads).

Every benchmark runs on data that ships with the package (the terrain and ensemble ones
use the bundled Norwegian path, ``pillarflow/data/field/norway_forest_20m``, unless the
project's ``../shared`` copy of the 5 m source is there). A benchmark whose optional
dependency is missing (LAMMPS for the DEM driver, dask.distributed for the ensemble,
an AvaFrame venv for the comparison) is skipped with one line saying why.

Not run here: ``bench_ab.py`` (an A/B comparison against a given commit: ``--rev REV``)
and the AvaFrame helper scripts (``_avaframe_driver.py``, ``avaframe_ip_diagnosis.py``).

Run: python benchmarks/run_all.py [--skip-dem] [--only NAME ...] [--list]
(≈ 10–20 min on 2 shared cores, most of it the transient and ensemble benchmarks).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _needs_module(name: str, extra: str) -> Callable[[], str | None]:
    def check() -> str | None:
        if importlib.util.find_spec(name) is None:
            return f"needs the Python module {name!r} (pip install -e \".[{extra}]\")"
        return None
    return check


def _needs_lammps() -> str | None:
    if importlib.util.find_spec("lammps") is None:
        return "needs LAMMPS (pip install -e \".[dem]\")"
    try:
        from pillarflow.dem._lammps_loader import lammps_module

        lammps_module()
    except Exception as exc:  # noqa: BLE001 - any failure to load LAMMPS is a skip
        return f"LAMMPS does not load: {' '.join(str(exc).split())}"
    return None


#: (name, title, command, check): check returns None when the benchmark can run, else
#: the reason it is skipped
BENCHES: list[tuple[str, str, list[str], Callable[[], str | None] | None]] = [
    ("steady", "steady model vs a scipy brentq loop", ["bench_steady.py"], None),
    ("fits", "the paper's fits with bootstrap", ["bench_fits.py"], None),
    ("transient", "transient solver, cell-updates/s", ["bench_transient.py"], None),
    ("controller", "run controller: end to end vs kernel", ["bench_controller.py"], None),
    ("terrain", "terrain solver on the Norwegian path, 1 vs 2 threads",
     ["bench_terrain.py", "--passive-wait"], None),
    ("ensemble", "ensemble on dask: terrain members, 1 vs 2 workers",
     ["bench_ensemble.py", "--member", "field", "--members", "6", "--steady", "2000"],
     _needs_module("distributed", "dist")),
    ("dem", "DEM driver (LAMMPS)", ["bench_dem.py", "--np", "2", "--steps", "5000"],
     _needs_lammps),
    # exits 0 with a one-line message when no AvaFrame venv is found (AVAFRAME_PYTHON)
    ("avaframe", "terrain vs AvaFrame com1DFA (optional)", ["avaframe_compare.py"], None),
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-dem", action="store_true", help="leave out the LAMMPS benchmark")
    ap.add_argument("--only", nargs="+", metavar="NAME",
                    help=f"run these only ({', '.join(b[0] for b in BENCHES)})")
    ap.add_argument("--list", action="store_true", help="list the benchmarks and exit")
    args = ap.parse_args()
    names = [b[0] for b in BENCHES]
    if args.only:
        unknown = [n for n in args.only if n not in names]
        if unknown:
            print(f"run_all.py: --only {' '.join(unknown)}: unknown; valid: {', '.join(names)}",
                  file=sys.stderr)
            return 2
    if args.list:
        for name, title, cmd, _ in BENCHES:
            print(f"{name:11s} {title}: {' '.join(cmd)}")
        return 0
    status = 0
    summary: list[str] = []
    for name, title, cmd, check in BENCHES:
        if (args.skip_dem and name == "dem") or (args.only and name not in args.only):
            continue
        why = check() if check is not None else None
        if why:
            print(f"\n=== {title}: skipped ({why})", flush=True)
            summary.append(f"{name}: skipped ({why})")
            continue
        print(f"\n=== {title}: {' '.join(cmd)}", flush=True)
        env = dict(os.environ)
        if name != "terrain":
            env["NUMBA_NUM_THREADS"] = "1"
        try:
            res = subprocess.run([sys.executable, str(HERE / cmd[0]), *cmd[1:]], env=env)
        except KeyboardInterrupt:
            print("run_all.py: interrupted", file=sys.stderr)
            return 130
        outcome = "ok" if res.returncode == 0 else f"FAILED (exit {res.returncode})"
        summary.append(f"{name}: {outcome}")
        status = status or res.returncode
    print("\n=== summary: " + "; ".join(summary), flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
