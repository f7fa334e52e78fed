"""Benchmark of the terrain solver on the forested Norwegian path.

Case: ``shared/data/field/norway_forest`` (354 × 354 cells of 5 m, the project's working
copy of the source data) when it is there, else the copy bundled with the package,
``pillarflow/data/field/norway_forest_20m`` (85 × 85 cells of 20 m; see
:mod:`pillarflow.terrain.bundled`); 1 m release, forest n D per map area (1/m), Voellmy μ = 0.155,
ξ = 4000 m/s², ρ = 200 kg/m³, paper drag (β = 1.5, C_d = 3), t_end = 200 s, stop at 1 % of
the peak kinetic energy. Runs on one and on two threads in the same process (after a warm-up
that compiles the kernels), checks that both give the same result bitwise, and prints wall
times, the speed-up, cell-updates per second (active cells, see ``docs/terrain.md``) and,
for each target, whether it was met (≤ 4 s on one core and ≥ 20 M cell-updates/s per core
on the 5 m path; ≥ 1.6× on two threads; the wall-time target is not applied to the 16 ×
smaller bundled grid).

The wall times are those of a quiet machine only: on a shared one (load average above the
number of cores) the process is descheduled, and with OpenMP's default active waiting the
two threads spin at every barrier (three per step). The script therefore also prints the
CPU time of each run (``time.process_time``) and the load average, and ``--passive-wait``
sets ``OMP_WAIT_POLICY=PASSIVE`` (threads sleep at barriers; better on a loaded machine).

Usage: ``.venv/bin/python benchmarks/bench_terrain.py [--data DIR] [--t-end-s 200]
[--ke-stop-fraction 0.01] [--no-forest] [--passive-wait] [--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

if "--passive-wait" in sys.argv:  # before the OpenMP runtime starts
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numba
import numpy as np
from _targets import verdict

from pillarflow.terrain import run_terrain
from pillarflow.transient.friction import VoellmyFriction

SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "field" / "norway_forest"
#: file names of the 5 m source copy and of the bundled 20 m copy: (dem, release, n D)
FILES_5M = ("dem_5m_sn1.asc", "rel_sn1.asc", "nD.asc")
FILES_BUNDLED = ("dem.asc", "release.asc", "nd_per_m.asc")


def case_files(data: Path | None) -> tuple[Path, Path, Path, str]:
    """(dem, release, n D, label) of the 5 m copy in ``data`` / ``../shared``, else bundled."""
    if data is None:
        data = SHARED_DATA if (SHARED_DATA / FILES_5M[0]).is_file() else None
    if data is None:
        from pillarflow.terrain.bundled import field_data_path

        base = field_data_path("norway_forest_20m")
        return (*(base / f for f in FILES_BUNDLED), "bundled norway_forest_20m")
    for names in (FILES_5M, FILES_BUNDLED):
        if all((data / f).is_file() for f in names):
            return (*(data / f for f in names), str(data))
    raise SystemExit(f"bench_terrain.py: --data {data} holds neither {', '.join(FILES_5M)} "
                     f"nor {', '.join(FILES_BUNDLED)}")


def read_asc(path: Path) -> tuple[np.ndarray, float]:
    """A tiny ESRI ASCII reader (header of 6 lines; NODATA → NaN)."""
    head = {}
    with open(path) as fh:
        for _ in range(6):
            k, v = fh.readline().split()
            head[k.lower()] = float(v)
    a = np.loadtxt(path, skiprows=6)
    a[a == head.get("nodata_value", -9999.0)] = np.nan
    return a, head["cellsize"]


def run(z, dx, rel, nd, t_end, threads, ke_stop=0.01):
    numba.set_num_threads(threads)
    cpu0 = time.process_time()
    r = run_terrain(z, dx, rel, friction=VoellmyFriction(mu_coulomb=0.155, xi_m_s2=4000.0),
                    forest_nd_per_m=nd, drag="paper", density_kg_m3=200.0, t_end_s=t_end,
                    ke_stop_fraction=ke_stop, snapshot_every_s=None)
    return r, time.process_time() - cpu0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None,
                    help="folder of the rasters (default ../shared/data/field/norway_forest "
                         "when present, else the bundled 20 m copy)")
    ap.add_argument("--t-end-s", type=float, default=200.0)
    ap.add_argument("--ke-stop-fraction", type=float, default=0.01)
    ap.add_argument("--no-forest", action="store_true")
    ap.add_argument("--passive-wait", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    f_dem, f_rel, f_nd, label = case_files(a.data)
    z, dx = read_asc(f_dem)
    rel, _ = read_asc(f_rel)
    nd, _ = read_asc(f_nd)
    nd = np.where(np.isfinite(nd), nd, 0.0)
    if a.no_forest:
        nd = None
    # warm-up (compilation) on a small crop of the middle of the grid
    r0, c0 = z.shape[0] // 2 - 20, z.shape[1] // 2 - 20
    crop = (slice(max(r0, 0), r0 + 40), slice(max(c0, 0), c0 + 40))
    run(z[crop], dx, np.where(rel[crop] > 0, 1.0, 0.5), None, 2.0, 1)
    max_threads = numba.config.NUMBA_NUM_THREADS
    load0 = os.getloadavg()[0]
    r1, cpu1 = run(z, dx, rel, nd, a.t_end_s, 1, a.ke_stop_fraction)
    r2 = cpu2 = None
    if max_threads >= 2:
        r2, cpu2 = run(z, dx, rel, nd, a.t_end_s, 2, a.ke_stop_fraction)
    out = {
        "data": label,
        "load_average_1min": [load0, os.getloadavg()[0]], "cores": os.cpu_count(),
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", "default"),
        "grid": list(z.shape), "cell_size_m": dx, "t_end_s": a.t_end_s,
        "forest": not a.no_forest, "t_stop_s": r1.t_stop_s, "stop_reason": r1.stop_reason,
        "n_steps": r1.n_steps, "cell_updates": r1.cell_updates,
        "mean_active_cells": r1.cell_updates / max(r1.n_steps, 1),
        "wall_1_thread_s": r1.wall_s, "cpu_1_thread_s": cpu1,
        "cell_updates_per_s_1_thread": r1.cell_updates_per_s,
        "cell_updates_per_cpu_s_1_thread": r1.cell_updates / cpu1,
        "max_speed_m_s": r1.max_speed_m_s, "max_thickness_m": r1.max_thickness_m,
        "affected_area_m2": r1.affected_area_m2(), "mass_balance_rel_error":
            r1.mass_balance_rel_error, "energy_forest_J": r1.energy_forest_J,
        "energy_bed_J": r1.energy_bed_J,
    }
    if r2 is not None:
        same = (np.array_equal(r1.peak_thickness_m, r2.peak_thickness_m)
                and np.array_equal(r1.final_thickness_m, r2.final_thickness_m)
                and r1.n_steps == r2.n_steps)
        out.update({"wall_2_threads_s": r2.wall_s, "cpu_2_threads_s": cpu2,
                    "speedup_2_threads": r1.wall_s / r2.wall_s,
                    "cell_updates_per_s_2_threads": r2.cell_updates_per_s,
                    "bitwise_equal_1_vs_2_threads": bool(same)})
    five_m = z.shape[0] > 200  # the targets are stated for the 354 x 354 grid of 5 m
    speedup = None if r2 is None else r1.wall_s / r2.wall_s
    out["targets"] = {
        "wall_1_thread_le_4_s": r1.wall_s <= 4.0,
        "cpu_1_thread_le_4_s": cpu1 <= 4.0,
        "speedup_ge_1_6": None if speedup is None else speedup >= 1.6,
        "cell_updates_per_s_ge_20M": r1.cell_updates_per_s >= 20e6,
        "cell_updates_per_cpu_s_ge_20M": r1.cell_updates / cpu1 >= 20e6}
    if not five_m:
        out["targets"] = {k: None for k in out["targets"]}
    if a.json:
        print(json.dumps(out))
        return 0
    for k, v in out.items():
        if k != "targets":
            print(f"{k:32s} {v}")
    if not five_m:
        print(f"targets: stated for the 354 x 354 grid of 5 m (<= 4 s on one thread, >= 20 M "
              f"cell-updates/s, >= 1.6x on two threads); not applied to this {z.shape[0]} x "
              f"{z.shape[1]} grid of {dx:g} m, whose per-step overhead dominates "
              f"({r1.cell_updates_per_s / 1e6:.3g} M cell-updates/s"
              + ("" if speedup is None else f", {speedup:.2f}x on two threads") + ")")
        return 0
    print("targets:")
    print(f"  wall, 1 thread: {verdict(r1.wall_s, 4.0, 's', higher_is_better=False)}")
    print(f"  cell-updates/s, 1 thread: {verdict(r1.cell_updates_per_s / 1e6, 20, 'M/s')}")
    if speedup is not None:
        print(f"  speed-up 2 threads / 1: {verdict(speedup, 1.6, 'x', fmt='.2f')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
