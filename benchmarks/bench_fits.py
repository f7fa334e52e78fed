"""Benchmark: the paper's whole fitting sequence on a campaign of the paper's size.

Synthetic campaign (PAPER parameters, 0.7 d noise on h_stop, 4 % on Q̃): 40 stopping
points over four densities and ~100 flow points. Runs, in the paper's order, the
per-density h_stop fit, the linear law, the global α fit, I0 then β (C_d = 0), I0 then
β and C_d (inertial), and Pouliquen's slope b, each with N bootstrap resamples
(default 1000), and prints the wall time of each and in total. Baseline measured in the
same run: one least-squares fit of each kind without bootstrap (the ratio is the cost of
a resample relative to the first fit).

    .venv/bin/python benchmarks/bench_fits.py [--n-boot 1000]
"""

from __future__ import annotations

import argparse
import time

from pillarflow.fitting import (
    fit_flow_sequence,
    fit_hstop,
    fit_scaling,
    synthetic_flow,
    synthetic_stopping,
)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n-boot", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    stop = synthetic_stopping(seed=args.seed)
    flow = synthetic_flow(seed=args.seed, h_scan_over_d=tuple(range(5, 15)),
                          theta_scan_deg=tuple(x / 2 for x in range(53, 68)))
    print(f"campaign: {len(stop)} stopping points, {len(flow)} flow points, "
          f"{args.n_boot} bootstrap resamples")
    fit_flow_sequence(flow, n_boot=0)  # warm the numba kernel
    rows = []

    def timed(name, fn):
        t0 = time.perf_counter()
        fn(0)
        t1 = time.perf_counter()
        res = fn(args.n_boot)
        t2 = time.perf_counter()
        rows.append((name, t1 - t0, t2 - t1))
        return res

    hs = timed("h_stop (per density + linear law + global alpha)",
               lambda n: fit_hstop(stop, n_boot=n, seed=args.seed))
    timed("flow: I0 then beta (C_d = 0)",
          lambda n: fit_flow_sequence(flow, inertial=False, params=hs.params, n_boot=n,
                                      seed=args.seed))
    fl = timed("flow: I0 then beta and C_d (inertial)",
               lambda n: fit_flow_sequence(flow, params=hs.params, n_boot=n, seed=args.seed))
    timed("scaling: Pouliquen slope b (chi = 0)",
          lambda n: fit_scaling(flow, params=hs.params, densities=[0.0], n_boot=n,
                                seed=args.seed))
    print(f"{'fit':<52}{'no bootstrap [s]':>18}{'with bootstrap [s]':>20}{'per resample [ms]':>19}")
    for name, t0, t1 in rows:
        per = 1e3 * (t1 - t0) / max(args.n_boot, 1)
        print(f"{name:<52}{t0:>18.4f}{t1:>20.3f}{per:>19.3f}")
    total = sum(r[2] for r in rows)
    print(f"{'total (whole sequence with bootstrap)':<52}{'':>18}{total:>20.3f}")
    print(f"inertial fit: beta = {fl.value('beta'):.4f} ± {fl['beta'].std:.4f}, "
          f"cd = {fl.value('cd'):.3f} ± {fl['cd'].std:.3f}, "
          f"corr(beta, cd) = {fl.extra['corr_beta_cd']:+.3f}")


if __name__ == "__main__":
    main()
