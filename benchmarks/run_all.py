"""Run every benchmark in turn, each printing its figures and ratios against a baseline
measured in the same run (DESIGN §5). One core: NUMBA_NUM_THREADS=1 is set for all.

Run: python benchmarks/run_all.py [--skip-dem]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BENCHES = [
    ("steady model (issue 2)", ["bench_steady.py"]),
    ("fits (issue 4)", ["bench_fits.py"]),
    ("transient solver (issue 5)", ["bench_transient.py"]),
    ("run controller: end to end vs kernel (issue 12)", ["bench_controller.py"]),
    ("DEM driver (issue 7, needs the dem extra)", ["bench_dem.py", "--np", "2",
                                                   "--steps", "5000"]),
    # optional: exits 0 with a message when no AvaFrame venv is found (AVAFRAME_PYTHON)
    ("terrain vs AvaFrame com1DFA (issue 13, optional)", ["avaframe_compare.py"]),
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-dem", action="store_true", help="leave out the LAMMPS benchmark")
    args = ap.parse_args()
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    status = 0
    for title, cmd in BENCHES:
        if args.skip_dem and cmd[0] == "bench_dem.py":
            continue
        print(f"\n=== {title}: {' '.join(cmd)}", flush=True)
        res = subprocess.run([sys.executable, str(HERE / cmd[0]), *cmd[1:]], env=env)
        status = status or res.returncode
    return status


if __name__ == "__main__":
    sys.exit(main())
