"""Benchmark of the transient solver: cell-updates per second, one core.

Prints, in one run and on the same 2D grid with a flowing layer (μ(I) friction, forest on
half the plane, periodic), the cell-updates per second (cells × time steps / wall time)
of the numba scheme at first and second order and of the NumPy oracle, their ratios, and
the machine's measured memory bandwidth (a large NumPy copy) with the bandwidth-bound
estimate of cell-updates/s for the arrays a step touches.

    .venv/bin/python benchmarks/bench_transient.py [--nx 512 --ny 256 --steps 40]

Targets: ≥ 60 M cell-updates/s at first order, ≥ 20 M at second order, ≥ 10× the
NumPy oracle.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from _targets import verdict

from pillarflow.transient import (
    Boundaries,
    ForestField,
    Grid,
    SchemeOptions,
    Solver,
    State,
    make_friction,
)


def memory_bandwidth_gb_s(n_bytes: int = 400_000_000, repeats: int = 5) -> float:
    """Copy bandwidth (read + write) of a large array [GB/s], best of ``repeats``."""
    a = np.ones(n_bytes // 8)
    b = np.empty_like(a)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        np.copyto(b, a)
        best = min(best, time.perf_counter() - t0)
    return 2 * a.nbytes / best / 1e9


def setup(nx: int, ny: int, order: int, backend: str) -> tuple[Solver, State]:
    grid = Grid(nx=nx, ny=ny, length_m=0.5, width_m=0.37 * ny / max(1, round(nx * 0.74)),
                dims=2)
    x, y = np.meshgrid(grid.x_m, grid.y_m)
    h = 4.5e-3 * (1 + 0.2 * np.sin(2 * np.pi * x / 0.5) * np.cos(2 * np.pi * y / grid.width_m))
    solver = Solver(grid, theta_rad=math.radians(29.5), friction=make_friction("mu_i"),
                    forest=ForestField.region(grid, 5100.0, 2e-3, x_range_m=(0.25, 0.5)),
                    boundaries=Boundaries.periodic(),
                    scheme=SchemeOptions(order=order, backend=backend))
    return solver, State.from_fields(grid, h, 0.15, 0.01)


def rate(nx: int, ny: int, order: int, backend: str, steps: int) -> float:
    solver, state = setup(nx, ny, order, backend)
    dt = 0.5 * solver.stable_dt(state)
    solver.step(state, dt)  # compile / warm up
    t0 = time.perf_counter()
    for _ in range(steps):
        solver.step(state, dt)
    wall = time.perf_counter() - t0
    return nx * ny * steps / wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nx", type=int, default=512)
    ap.add_argument("--ny", type=int, default=256)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--numpy-steps", type=int, default=3)
    args = ap.parse_args()
    nx, ny = args.nx, args.ny
    bw = memory_bandwidth_gb_s()
    r1 = rate(nx, ny, 1, "numba", args.steps)
    r2 = rate(nx, ny, 2, "numba", args.steps)
    rn1 = rate(nx, ny, 1, "numpy", args.numpy_steps)
    rn2 = rate(nx, ny, 2, "numpy", args.numpy_steps)
    # bytes per cell and step of the fused kernels: order 1 (in place) reads q (3 doubles)
    # and chi*D (1), writes q (3); order 2 stage 1 reads q, chi*D and writes q1 (7), stage 2
    # reads q1, chi*D, q and writes q (10)
    bytes_o1, bytes_o2 = 8 * 7, 8 * 17
    print(f"grid {nx} x {ny} = {nx * ny} cells, mu(I) + forest, flowing layer, 1 core")
    print(f"memory bandwidth (numpy copy, read+write): {bw:8.2f} GB/s")
    print(f"  bandwidth-bound estimate: order 1 {bw * 1e9 / bytes_o1 / 1e6:8.1f} M/s, "
          f"order 2 {bw * 1e9 / bytes_o2 / 1e6:8.1f} M/s")
    print(f"numba order 1: {verdict(r1 / 1e6, 60, 'M cell-updates/s', fmt='.1f')}"
          f"   ({1e9 / r1:.1f} ns/cell)")
    print(f"numba order 2: {verdict(r2 / 1e6, 20, 'M cell-updates/s', fmt='.1f')}"
          f"   ({1e9 / r2:.1f} ns/cell)")
    print(f"numpy order 1: {rn1 / 1e6:8.3f} M cell-updates/s")
    print(f"numpy order 2: {rn2 / 1e6:8.3f} M cell-updates/s")
    print(f"ratio numba/numpy: order 1 {verdict(r1 / rn1, 10, 'x', fmt='.1f')}; "
          f"order 2 {verdict(r2 / rn2, 10, 'x', fmt='.1f')}")
    print("(the targets are figures of one quiet core; on a shared machine the wall-clock "
          "rates fall with the load)")


if __name__ == "__main__":
    main()
