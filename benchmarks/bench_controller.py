"""Benchmark of the run controller: end-to-end lab runs against the raw step kernel.

Measures, in one run and on the same grids (the lab chute, μ(I), forest χ = 0.51 cm⁻², the
gate at 5.5 mm; 1D with 50 and 100 cells, 2D with 100 × 74 cells):

* **kernel alone**: the same run (CFL steps, the gate open) with nothing but the numba step
  kernel in a compiled loop (no bookkeeping, no recording, no Python per step): the
  cell-updates per second the scheme itself reaches on that run;
* **kernel from Python**: the same steps, one Python call per step (what a Python driver
  pays at least);
* **end to end**: ``run_lab`` (controller, compiled loop: CFL steps, supply, bookkeeping,
  the 50 Hz series, snapshots, progress checks), warm (compiled before the timing), as
  cells × steps / wall time;
* **end to end, Python loop**: the same controller with its loop run as Python (one kernel
  call per step from Python, the bookkeeping in Python): the driver's cost before the loop
  was compiled.

and prints the ratios end-to-end / kernel-alone. Targets: ≥ 0.5 in 1D (50–100
cells), ≥ 0.8 in 2D.

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_controller.py [--t-end-s 20] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

from numba import njit

from pillarflow.transient.controller import Controller
from pillarflow.transient.scenarios.lab import LabConfig, LabScenario, run_lab


def _bare_loop(step, args, fp, slot_dt, slot_q_in, slot_h_in, rate, cfl, dt_max, dx, q_in,
               h_in, gc, t_end):
    """The same run with nothing but the kernel: CFL steps with the inflow on, no supply
    bookkeeping, no recording, no checks. Returns the number of steps."""
    t = 0.0
    n = 0
    c = (gc * h_in) ** 0.5
    r_in = (q_in / h_in + 2.0 * c) / dx
    fp[slot_q_in] = q_in
    fp[slot_h_in] = h_in
    while t < t_end * (1 - 1e-14):
        r = max(rate, r_in)
        dt = min(cfl / r, dt_max, t_end - t)
        fp[slot_dt] = dt
        rate = step(*args)[2]
        t += dt
        n += 1
    return n


def _compiled_bare_loop(kernel, args):
    from numba import types

    from pillarflow.transient.advance_numba import _typeof

    arg_types = tuple(_typeof(a) for a in args)
    ft = types.FunctionType(types.UniTuple(types.float64, 3)(*arg_types))
    f8 = types.float64
    sig = types.int64(ft, types.Tuple(arg_types), types.Array(f8, 1, "C"), types.int64,
                      types.int64, types.int64, f8, f8, f8, f8, f8, f8, f8, f8)
    return njit(sig)(_bare_loop)


class Case:
    """One grid: the lab config, the bare loop and the timings."""

    def __init__(self, cfg: LabConfig) -> None:
        self.cfg = cfg
        self.n_cells = LabScenario(cfg).grid.n_cells
        self.loop = None
        self.kernel = self.kernel_py = self.e2e = self.e2e_py = 0.0
        self.steps = 0

    def time_kernel(self, compiled: bool = True) -> None:
        sc = LabScenario(self.cfg)
        state = sc.initial_state()
        cs = sc.compiled_step(state)
        sup = sc.supply()
        fn = _bare_loop
        if compiled:
            if self.loop is None:
                self.loop = _compiled_bare_loop(cs.kernel, cs.args)
            fn = self.loop
        t0 = time.perf_counter()
        n = fn(cs.kernel, cs.args, cs.fp, cs.slot_dt, cs.slot_q_in, cs.slot_h_in,
               cs.initial_rate, cs.cfl, cs.dt_max_s, cs.dx_m, sup.q_m2_s, sup.h_m,
               cs.g_cos_m_s2, float(self.cfg.t_end_s))
        rate = self.n_cells * n / (time.perf_counter() - t0)
        if compiled:
            self.kernel = max(self.kernel, rate)
        else:
            self.kernel_py = max(self.kernel_py, rate)

    def time_e2e(self, compiled: bool = True) -> None:
        Controller.COMPILED = compiled
        try:
            t0 = time.perf_counter()
            run = run_lab(self.cfg, progress=None)
            wall = time.perf_counter() - t0
        finally:
            Controller.COMPILED = True
        self.steps = run.summary["n_steps"]
        rate = self.n_cells * self.steps / wall
        if compiled:
            self.e2e = max(self.e2e, rate)
        else:
            self.e2e_py = max(self.e2e_py, rate)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end-s", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    cases = [("1D  50 cells", dict(dims=1, nx=50), 0.5),
             ("1D 100 cells", dict(dims=1, nx=100), 0.5),
             ("2D 100 x 74 ", dict(dims=2, nx=100), 0.8)]
    print("lab chute, mu(I), chi = 0.51 cm^-2, gate 5.5 mm, order 2, "
          f"t_end = {args.t_end_s:g} s, 1 core; best of {args.repeats}")
    print(f"{'grid':14s} {'kernel':>9s} {'kernel py':>10s} {'end-to-end':>11s} "
          f"{'e2e py':>9s} {'ratio':>6s} {'target':>7s} {'met':>4s} {'py/kernel':>10s}")
    for label, kw, target in cases:
        case = Case(LabConfig(theta_deg=29.5, chi_per_cm2=0.51, gate_mm=5.5,
                              reservoir_kg=5.0, t_end_s=args.t_end_s, **kw))
        case.time_kernel()  # compile / warm up
        case.time_e2e()
        for _ in range(args.repeats):  # alternate, so that both see the same load
            case.time_kernel()
            case.time_e2e()
        for _ in range(max(1, args.repeats - 1)):
            case.time_kernel(compiled=False)
            case.time_e2e(compiled=False)
        kc = case.kernel
        print(f"{label:14s} {kc / 1e6:7.2f} M {case.kernel_py / 1e6:8.2f} M "
              f"{case.e2e / 1e6:9.2f} M {case.e2e_py / 1e6:7.2f} M {case.e2e / kc:6.2f} "
              f">={target:5.2f} {'yes' if case.e2e / kc >= target else 'NO':>4s} "
              f"{case.e2e_py / kc:10.2f}   ({case.steps} steps)")
    print("kernel: the same run (CFL steps, inflow on) with nothing but the step kernel, in a "
          "compiled loop;\nkernel py: that bare loop in Python (one call per step); "
          "end-to-end: run_lab, warm (controller,\ncompiled loop, bookkeeping, 50 Hz series,"
          " snapshots, dataset, plateau analysis); e2e py: the same with the\ncontroller's "
          "loop run as Python (the driver before); ratio = end-to-end / kernel")


if __name__ == "__main__":
    main()
