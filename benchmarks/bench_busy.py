"""Benchmark: the default thread count against one thread, on a busy machine (issue 25).

The benchmark makes the machine busy itself: it starts ``--competitors`` CPU-bound
processes (default 2: pure-Python loops, one core each), waits ``--settle-s`` for them to
run, then runs, alternating, each variant ``--repeats`` times as a user would (one
``pillarflow`` process per run, ``--json``):

- ``default``: no ``--threads`` (the policy of :mod:`pillarflow._threads`: cores not busy);
- ``threads1``: ``--threads 1``;
- ``threadsN``: ``--threads`` = all cores (what numba does by default, with the passive wait
  policy pillarflow sets);
- ``threadsN_omp_default`` (``--wait-policies``): all cores with ``OMP_WAIT_POLICY`` empty
  (GNU OpenMP's own default: spin, then sleep) and ``threadsN_active`` (spin): the wait
  policies before issue 25. Measured here once at load 8 (terrain demo, 2 threads): ACTIVE
  33.9 s and 0.54 s in two runs, GNU default 5.4 and 8.1 s, PASSIVE 0.47 and 0.18 s, one
  thread 0.50 and 0.26 s (the solver's wall_s; warm cache).

for two runs: the terrain demo (``simulate terrain --demo``) and the virtual lab
(``simulate lab``, 2D). Per run it records the solver's ``wall_s`` (from ``--json``), the
process wall and CPU time and the ``threads`` the run chose; it prints medians and the
ratios ``default / threads1`` (target <= 1.10 busy) and ``threads1 / threadsN`` (the
speed-up of all cores; >= 1.7 on two free cores), with the load before and after.

``--competitors 0`` measures the free machine (rerun it where the cores are free). The
numbers depend on what else runs: the load average is printed with them. Not a test.

Run: ``python benchmarks/bench_busy.py [--competitors 2] [--repeats 3] [--only terrain]``
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PILLARFLOW = [sys.executable, "-m", "pillarflow.cli"]

RUNS = {
    "terrain": ["simulate", "terrain", "--demo", "--no-maps", "--force"],
    "lab": ["simulate", "lab", "--theta-deg", "29.5", "--chi-per-cm2", "0.51", "--dims", "2",
            "--nx", "60", "--ny", "12", "--reservoir-kg", "1"],
}

SPIN = "while True:\n    pass\n"


def _cores() -> int:
    sys.path.insert(0, str(ROOT / "src"))
    from pillarflow._threads import available_cores

    return available_cores()


def _one(run: str, threads: int | None, tmp: Path, wait: str | None = None) -> dict:
    argv = [*PILLARFLOW, *RUNS[run], "--json"]
    if run == "terrain":
        argv += ["--out", str(tmp / "terrain")]
    if threads is not None:
        argv += ["--threads", str(threads)]
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_NUM_THREADS", "OMP_WAIT_POLICY")}
    if wait is not None:
        env["OMP_WAIT_POLICY"] = wait
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, env=env, capture_output=True, text=True, cwd=tmp)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"bench_busy.py: {' '.join(argv)} failed: {proc.stderr.strip()[-400:]}")
    doc = json.loads(proc.stdout)
    return {"solver_wall_s": doc["wall_s"], "process_wall_s": wall,
            "process_cpu_s": (after.ru_utime - before.ru_utime)
            + (after.ru_stime - before.ru_stime),
            "threads": doc.get("threads"), "compile_s": doc.get("compile_s")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--competitors", type=int, default=2,
                    help="CPU-bound processes started by the benchmark (0: free machine)")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each variant")
    ap.add_argument("--settle-s", type=float, default=2.0,
                    help="wait after starting the competitors [s]")
    ap.add_argument("--only", choices=sorted(RUNS), default=None, help="one run only")
    ap.add_argument("--wait-policies", action="store_true",
                    help="also all cores with GNU OpenMP's default and ACTIVE wait policies")
    args = ap.parse_args()
    cores = _cores()
    variants: dict[str, tuple[int | None, str | None]] = {
        "default": (None, None), "threads1": (1, None), f"threads{cores}": (cores, None)}
    if args.wait_policies:
        variants[f"threads{cores}_omp_default"] = (cores, "")
        variants[f"threads{cores}_active"] = (cores, "ACTIVE")
    runs = [args.only] if args.only else list(RUNS)
    out: dict = {"cores": cores, "competitors": args.competitors,
                 "load_average_before": os.getloadavg()}
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # competitors stopped below
    spinners = [subprocess.Popen([sys.executable, "-c", SPIN]) for _ in range(args.competitors)]
    tmp = Path(tempfile.mkdtemp(prefix="bench_busy_"))
    try:
        time.sleep(args.settle_s)
        for run in runs:
            _one(run, 1, tmp)  # compile / load the kernels into the cache (not counted)
            rec: dict[str, list[dict]] = {v: [] for v in variants}
            for _ in range(args.repeats):
                for v, (n, wait) in variants.items():
                    rec[v].append(_one(run, n, tmp, wait))
            res: dict = {}
            for v, rows in rec.items():
                res[v] = {k: statistics.median(r[k] for r in rows)
                          for k in ("solver_wall_s", "process_wall_s", "process_cpu_s")}
                res[v]["threads"] = sorted({r["threads"] for r in rows})
                res[v]["solver_wall_s_all"] = [r["solver_wall_s"] for r in rows]
                # a run that compiled (the kernel's source changed meanwhile) shows here
                res[v]["compile_s_all"] = [r["compile_s"] for r in rows]
            full = f"threads{cores}"
            res["ratio_default_over_threads1"] = (res["default"]["solver_wall_s"]
                                                  / res["threads1"]["solver_wall_s"])
            res["ratio_default_over_threads1_process"] = (res["default"]["process_wall_s"]
                                                          / res["threads1"]["process_wall_s"])
            res[f"speedup_{full}_vs_threads1"] = (res["threads1"]["solver_wall_s"]
                                                   / res[full]["solver_wall_s"])
            out[run] = res
            print(f"bench_busy.py: {run}: default/threads1 = "
                  f"{res['ratio_default_over_threads1']:.2f} (solver), "
                  f"{res['ratio_default_over_threads1_process']:.2f} (process); "
                  f"threads1/{full} = {res[f'speedup_{full}_vs_threads1']:.2f}; default chose "
                  f"{res['default']['threads']} threads", file=sys.stderr)
    finally:
        for p in spinners:
            p.kill()
            p.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    out["load_average_after"] = os.getloadavg()
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
