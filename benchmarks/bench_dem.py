"""DEM driver benchmark: atom-steps per second and the share of wall time outside LAMMPS.

Runs the same short cell (χ = 1 cm⁻² lattice cell, Δ = 22.2 d, h ≈ 6 d, θ = 28°; settle
then flow, in chunks of 1000 steps) on 1 rank in-process and on N ranks under mpiexec, and
prints atom-steps/s (free grains × steps / time inside LAMMPS ``run``), the driver share
1 − t_LAMMPS/t_wall (target < 5 %), and the speed-up of N ranks over 1 measured here.

    nice -n 10 .venv/bin/python benchmarks/bench_dem.py [--np 2] [--steps 20000]
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from _targets import verdict

from pillarflow.dem.launch import execute
from pillarflow.dem.runner import RunControl
from pillarflow.dem.setup import cell_config


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--np", type=int, default=2)
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--h-over-d", type=float, default=6.0)
    args = ap.parse_args()
    cfg, units = cell_config(theta_deg=28.0, h_over_d=args.h_over_d, chi_per_cm2=1.0)
    control = RunControl(settle_steps=args.steps // 2 // 1000 * 1000, max_steps=args.steps,
                         checkpoint_every=0, progress_every=0)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in sorted({1, args.np}):
            res = execute(cfg, control, units, Path(tmp) / f"np{n}", nprocs=n, resume=False)
            rows[n] = res
            print(f"ranks {n}: {res['n_grains']} grains x {res['steps']} steps, "
                  f"{res['atom_steps_per_s']:.3g} atom-steps/s, wall {res['wall_s']:.2f} s, "
                  f"outside LAMMPS {100 * res['driver_share']:.2f} %")
    worst = max(r["driver_share"] for r in rows.values())
    print(f"time outside LAMMPS (worst of the runs): "
          f"{verdict(100 * worst, 5, '%', higher_is_better=False, fmt='.2f')}")
    if args.np > 1:
        print(f"speed-up {args.np} ranks / 1 rank: "
              f"{rows[args.np]['atom_steps_per_s'] / rows[1]['atom_steps_per_s']:.2f}")
    print(json.dumps({str(k): {kk: v[kk] for kk in ("atom_steps_per_s", "driver_share",
                                                     "wall_s", "n_grains", "steps")}
                      for k, v in rows.items()}))


if __name__ == "__main__":
    main()
