"""Same-process A/B benchmark: the working tree against an older commit of ``pillarflow``.

Exports ``src/pillarflow`` of ``--rev`` (``git archive``) into a directory of the system's
temporary folder (kept, so that numba's disk cache of the old kernels is reused) as the
package ``pillarflow_base``, imports both, and times them in alternating blocks in one
process (which goes first alternates), keeping the best block of each, timed in CPU time
of the thread (``time.thread_time``: the time the thread ran, not the time it waited for a
core): on a shared, loaded machine this ratio is far steadier than two separate runs.

- ``transient``: the numba step on the grid of ``bench_transient.py`` (512 × 256, a flowing
  layer, a forest on half the plane, periodic), per friction law and order;
- ``steady``: ``solve_steady`` on the 10⁶ points of ``bench_steady.py``.

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/bench_ab.py --rev 8af41c5 \\
        [--what transient steady] [--law mu_i] [--orders 1 2] [--repeats 20]

The first run compiles the old kernels (a minute or two); ``--law`` must exist in both.

"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def export_base(rev: str, where: Path) -> None:
    """``src/pillarflow`` of ``rev`` as the package ``where/pillarflow_base``."""
    tar = where / "src.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(tar), rev,
                    "src/pillarflow"], check=True)
    with tarfile.open(tar) as tf:
        tf.extractall(where, filter="data")
    (where / "src" / "pillarflow").rename(where / "pillarflow_base")


def _solver(mod, law: str, order: int, nx: int = 512, ny: int = 256):
    grid = mod.Grid(nx=nx, ny=ny, length_m=0.5, width_m=0.37 * ny / max(1, round(nx * 0.74)),
                    dims=2)
    x, y = np.meshgrid(grid.x_m, grid.y_m)
    h = 4.5e-3 * (1 + 0.2 * np.sin(2 * np.pi * x / 0.5) * np.cos(2 * np.pi * y / grid.width_m))
    solver = mod.Solver(grid, theta_rad=math.radians(29.5), friction=mod.make_friction(law),
                        forest=mod.ForestField.region(grid, 5100.0, 2e-3,
                                                      x_range_m=(0.25, 0.5)),
                        boundaries=mod.Boundaries.periodic(),
                        scheme=mod.SchemeOptions(order=order, backend="numba"))
    return solver, mod.State.from_fields(grid, h, 0.15, 0.01), nx * ny


def _alternate(runs: dict, repeats: int) -> dict[str, float]:
    best = dict.fromkeys(runs, math.inf)
    names = list(runs)
    for _ in range(repeats):
        names.reverse()
        for name in names:
            best[name] = min(best[name], runs[name]())
    return best


def transient(old, new, law: str, order: int, repeats: int, block: int = 3) -> None:
    runs, states, n_cells = {}, {}, 0
    for name, mod in (("before", old), ("after", new)):
        solver, state, n_cells = _solver(mod, law, order)
        dt = 0.5 * solver.stable_dt(state)
        solver.step(state, dt)  # compile / warm up
        states[name] = state

        def run(solver=solver, state=state, dt=dt) -> float:
            t0 = time.thread_time()
            for _ in range(block):
                solver.step(state, dt)
            return (time.thread_time() - t0) / block

        runs[name] = run
    best = _alternate(runs, repeats)
    qa, qb = states["before"].q, states["after"].q
    diff = float(np.max(np.abs(qa - qb).max(axis=(1, 2)) / np.abs(qa).max(axis=(1, 2))))
    rb, ra = n_cells / best["before"] / 1e6, n_cells / best["after"] / 1e6
    print(f"transient {law} order {order}: before {rb:6.2f} M cell-updates/s, after "
          f"{ra:6.2f} M/s, after/before {ra / rb:5.3f} (states differ by {diff:.1e})")


def steady(old, new, repeats: int, n: int = 1_000_000) -> None:
    rng = np.random.default_rng(0)
    theta = np.radians(rng.uniform(25.0, 40.0, n))
    h = rng.uniform(3, 20, n) * 450e-6
    chi = rng.uniform(0.05, 1.0, n) * 1e4
    out = {}
    runs = {}
    for name, mod in (("before", old), ("after", new)):
        mod.solve_steady(theta[:10], h[:10], chi[:10])

        def run(mod=mod, name=name) -> float:
            t0 = time.thread_time()
            out[name] = mod.solve_steady(theta, h, chi)
            return time.thread_time() - t0

        runs[name] = run
    best = _alternate(runs, repeats)
    rb, ra = n / best["before"], n / best["after"]
    same = np.array_equal(out["before"].U_m_s, out["after"].U_m_s)
    print(f"steady: before {rb:,.0f} points/s, after {ra:,.0f} points/s, after/before "
          f"{ra / rb:.3f} (U identical: {same})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", required=True, help="the commit to compare against")
    ap.add_argument("--what", nargs="+", default=["transient", "steady"],
                    choices=["transient", "steady"])
    ap.add_argument("--law", default="mu_i")
    ap.add_argument("--orders", nargs="+", type=int, default=[1, 2])
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", args.rev],
                         check=True, capture_output=True, text=True).stdout.strip()
    # kept between runs, so that numba's disk cache of the old kernels is reused
    where = Path(tempfile.gettempdir()) / f"pillarflow_ab_{rev}"
    if not (where / "pillarflow_base").is_dir():
        where.mkdir(parents=True, exist_ok=True)
        export_base(rev, where)
    sys.path.insert(0, str(where))
    import pillarflow_base

    import pillarflow

    if "transient" in args.what:
        import pillarflow_base.transient as old_t

        import pillarflow.transient as new_t

        for order in args.orders:
            transient(old_t, new_t, args.law, order, args.repeats)
    if "steady" in args.what:
        steady(pillarflow_base, pillarflow, args.repeats)


if __name__ == "__main__":
    main()
