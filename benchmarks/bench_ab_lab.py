"""Same-process A/B of the lab chute end to end: the working tree against an older commit.

``run_lab`` of the default chute (θ = 29.5°, χ = 0.51 cm⁻², gate 5.5 mm, μ(I)) in 1D (100
cells, 6 s) and 2D (100 × 74 cells, 2 s), orders 1 and 2, for the working tree and for
``src/pillarflow`` of ``--rev`` exported by :func:`bench_ab.export_base` (package
``pillarflow_base``), in alternating runs in one process, best of ``--repeats`` in thread
CPU time (so that the load of a shared machine does not enter). Prints the cell-updates
per second of each and their ratio, and whether the two scale records and thickness
snapshots are identical::

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_ab_lab.py --rev b53ecc7 [--repeats 10]
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_ab import ROOT, export_base  # noqa: E402

CASES = ((1, 100, 74, 6.0), (2, 100, 74, 2.0))  # dims, nx, ny (2D), t_end_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", required=True)
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.rev],
                         check=True, capture_output=True, text=True).stdout.strip()
    where = Path(tempfile.gettempdir()) / f"pillarflow_ab_{rev}"
    if not (where / "pillarflow_base").is_dir():
        where.mkdir(parents=True, exist_ok=True)
        export_base(rev, where)
    sys.path.insert(0, str(where))
    from pillarflow_base.transient.scenarios import lab as old_lab

    from pillarflow.transient.scenarios import lab as new_lab

    for dims, nx, ny, t_end in CASES:
        cells = nx * (ny if dims == 2 else 1)
        for order in (1, 2):
            runs, res = {}, {}
            for name, mod in (("before", old_lab), ("after", new_lab)):
                cfg = mod.LabConfig(theta_deg=29.5, chi_per_cm2=0.51, gate_mm=5.5, dims=dims,
                                    nx=nx, order=order, t_end_s=t_end)
                mod.run_lab(cfg, progress=None)  # compile / warm up

                def run(mod=mod, cfg=cfg, name=name, res=res) -> float:
                    t0 = time.thread_time()
                    res[name] = mod.run_lab(cfg, progress=None)
                    return time.thread_time() - t0

                runs[name] = run
            best = dict.fromkeys(runs, math.inf)
            names = list(runs)
            for _ in range(args.repeats):
                names.reverse()
                for n in names:
                    best[n] = min(best[n], runs[n]())
            a, b = res["before"], res["after"]
            steps = a.summary["n_steps"]
            same = bool(np.array_equal(a.dataset["mass_kg"].values, b.dataset["mass_kg"].values)
                        and np.array_equal(a.dataset["h_m"].values, b.dataset["h_m"].values))
            dh = float(np.abs(a.dataset["h_m"].values - b.dataset["h_m"].values).max())
            rb, ra = cells * steps / best["before"] / 1e6, cells * b.summary["n_steps"] / best[
                "after"] / 1e6
            print(f"lab {dims}D {cells} cells order {order}: before {rb:6.2f} M cell-updates/s, "
                  f"after {ra:6.2f} M/s, after/before {ra / rb:5.3f} (steps {steps} / "
                  f"{b.summary['n_steps']}; records identical: {same}, max |dh| {dh:.1e} m)",
                  flush=True)


if __name__ == "__main__":
    main()
