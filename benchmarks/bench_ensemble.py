"""Benchmark: ensemble throughput on 1 and 2 dask workers, and dask's cost per member.

Measured in one run, on one LocalCluster per worker count (one single-threaded worker
process per core, started and warmed up before the clock starts):

1. members of ≳ 1 s (the virtual lab chute, nx = 250): N members on 1 worker and on 2
   workers — throughput (members/s) and the speed-up T1/T2 (target ≥ 1.7 on 2 cores);
   ``--member field --case CASE.toml``: a terrain case instead (varying μ and the stem
   density); ``--member busy``: a fixed CPU load (the executor without the physics);
   ``--member sleep``: members that wait 1 s on no core (the executor's concurrency alone);
2. dask's overhead per member on 1 worker: (wall − Σ member compute time)/N, as a share
   of the mean member time (target ≤ 2 %); it includes scheduling, transfer of inputs and
   results, and the streaming reduction in the client;
3. small members (steady-model points, ~10 µs each) with and without batching into chunks:
   the same overhead share per member, to show why chunks are needed;
4. ``steady_cpu``: the steady members' overhead counted in CPU time, which a loaded machine
   does not inflate as it does wall time: CPU of the client and the worker processes
   (``getrusage``) minus the CPU of the same number of members run by the scenario's
   ``run_batch`` in this process, per member and as a share of it, for the chunk size of
   the rule before issue 25 (min(0.2 s, N/8) of members: 500 for N = 4000) and for the
   default now (:func:`pillarflow.ensemble.execute.chunk_size_for`).

``--only-steady`` runs 4. alone (seconds, no lab members).

The load of the machine (shared) is printed with the numbers: a 2-core machine running
other jobs cannot show the 2-worker speed-up. Prints one JSON document on stdout.

Run: ``python benchmarks/bench_ensemble.py [--members 8] [--nx 250] [--steady 4000]``
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from _targets import verdict  # noqa: E402


class BusyMember:
    """A CPU-bound member of a fixed amount of work (sorting random arrays, one thread):
    the executor measured without the physics (for when a solver is being rebuilt)."""

    name = "busy"
    member_cost_s = 1.0
    parameters = ("k",)
    scalar_names = ("checksum",)
    field_names = ()
    thresholds: dict = {}
    grid = None

    def __init__(self, repeats: int) -> None:
        self.repeats = repeats

    def describe(self) -> dict:
        return {"scenario": "busy", "repeats": self.repeats}

    def run(self, inputs: dict):
        from pillarflow.ensemble.members import MemberOutput

        rng = np.random.default_rng(int(1e6 * float(inputs.get("k", 0.5))))
        total = 0.0
        for _ in range(self.repeats):
            total += float(np.sort(rng.random(200_000))[100_000])
        return MemberOutput({"checksum": total})


class SleepMember(BusyMember):
    """A member that waits ``seconds`` without using a core: shows the executor's
    concurrency apart from the cores a loaded machine has left."""

    name = "sleep"

    def describe(self) -> dict:
        return {"scenario": "sleep", "seconds": self.repeats}

    def run(self, inputs: dict):
        from pillarflow.ensemble.members import MemberOutput

        time.sleep(float(self.repeats))
        return MemberOutput({"checksum": float(inputs.get("k", 0.0))})


def _warm() -> float:
    """Import and load the compiled kernels in a worker (not timed)."""
    from pillarflow.ensemble.members import LabScenario, SteadyScenario

    t0 = time.perf_counter()
    SteadyScenario().run({})
    try:
        LabScenario(config=(("theta_deg", 29.5), ("chi_per_cm2", 0.51), ("nx", 20),
                            ("reservoir_kg", 0.5))).run({})
    except Exception:  # noqa: BLE001 - the lab is only warmed up when it is used
        pass
    return time.perf_counter() - t0


NORWAY = Path(__file__).resolve().parents[2] / "shared" / "data" / "field" / "norway_forest"


def _norway_case() -> str:
    """A case file of the forested Norwegian path (1 m release, n D raster, Voellmy
    μ = 0.155, ξ = 4000 m/s², 200 s), as bench_terrain.py runs it: the 354 × 354 cells of
    5 m of ``../shared`` when present, else the package's bundled 85 × 85 cells of 20 m."""
    if (NORWAY / "dem_5m_sn1.asc").is_file():
        files = [NORWAY / f for f in ("dem_5m_sn1.asc", "rel_sn1.asc", "nD.asc")]
    else:
        from pillarflow.terrain.bundled import field_data_path

        base = field_data_path("norway_forest_20m")
        files = [base / f for f in ("dem.asc", "release.asc", "nd_per_m.asc")]
    print(f"bench_ensemble.py: terrain members on {files[0].parent}", file=sys.stderr)
    path = Path(tempfile.mkdtemp(prefix="bench_ensemble_case_")) / "case.toml"
    path.write_text(f'dem = "{files[0]}"\n'
                    f'release = "{files[1]}"\n'
                    f'forest_nd_per_m = "{files[2]}"\n'
                    't_end_s = 200.0\n[friction_params]\nmu = 0.155\nxi_m_s2 = 4000.0\n')
    return str(path)


def _warm_member(scenario) -> float:
    t0 = time.perf_counter()
    scenario.run({})
    return time.perf_counter() - t0


def _cluster(n: int):
    import logging

    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=logging.ERROR)
    client = Client(cluster, set_as_default=False)
    client.run(_warm)
    return cluster, client


def _run(scenario, vary, n, seed, client, chunk_size=None, out=None):
    from pillarflow.ensemble import run_ensemble

    res = run_ensemble(scenario, members=n, seed=seed, vary=vary, client=client,
                       chunk_size=chunk_size, progress=None, report=False, out=out)
    wall = res.run.wall_s  # the members' execution and reduction, not the final files
    member = float(np.sum(res.run.member_wall_s))
    return {"members": n, "wall_s": wall, "members_per_s": n / wall,
            "member_compute_s": member, "mean_member_s": member / n,
            "overhead_per_member_s": (wall - member / max(res.workers, 1)) / n,
            "client_reduce_cache_per_member_s": res.run.client_s / n,
            "failed": res.members_failed, "chunk_size": res.chunk_size}


def _worker_cpu() -> float:
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _steady_compute_cpu_s(n: int, seed: int = 3) -> float:
    """CPU of ``n`` steady members by ``run_batch`` alone, in this process (inputs drawn
    in the ranges of the benchmark's --vary; the model's cost hardly depends on them)."""
    from pillarflow.ensemble.members import SteadyScenario

    rng = np.random.default_rng(seed)
    inputs = [{"theta_deg": float(a), "beta": float(b), "cd": float(c)}
              for a, b, c in zip(rng.uniform(28, 31, n), rng.uniform(1.3, 1.7, n),
                                 rng.uniform(2, 4, n), strict=True)]
    scen = SteadyScenario()
    scen.run_batch(inputs[:50])
    best = float("inf")
    for _ in range(3):
        c0 = time.process_time()
        scen.run_batch(inputs)
        best = min(best, time.process_time() - c0)
    return best


def steady_cpu(n: int, client) -> dict:
    """Item 4 of the module docstring, on ``client`` (one worker)."""
    import math

    from pillarflow.ensemble import run_ensemble
    from pillarflow.ensemble.execute import TASK_TARGET_S, chunk_size_for
    from pillarflow.ensemble.members import SteadyScenario

    svary = ["theta_deg=28:31", "beta=1.3:1.7", "cd=2:4"]
    cost = SteadyScenario.member_cost_s
    before = max(1, min(math.ceil(TASK_TARGET_S / cost), math.ceil(n / 8)))
    compute = _steady_compute_cpu_s(n)
    out: dict = {"members": n, "compute_cpu_per_member_s": compute / n}
    for label, size in (("chunk_rule_before", before),
                        ("chunk_default_now", chunk_size_for(SteadyScenario(), n))):
        rows = []
        for _ in range(3):
            w0 = sum(client.run(_worker_cpu).values())
            c0 = time.process_time()
            t0 = time.perf_counter()
            res = run_ensemble("steady", members=n, seed=2, vary=svary, client=client,
                               chunk_size=size, progress=None, report=False)
            wall = time.perf_counter() - t0
            cpu = time.process_time() - c0 + sum(client.run(_worker_cpu).values()) - w0
            rows.append((cpu, wall, res.run.wall_s))
        cpu, wall, run_wall = min(rows)
        out[label] = {"chunk_size": size, "tasks": math.ceil(n / size), "cpu_s": cpu,
                      "wall_s": wall, "execute_wall_s": run_wall,
                      "overhead_cpu_per_member_s": (cpu - compute) / n,
                      "overhead_share_cpu": (cpu - compute) / compute}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--members", type=int, default=8, help="lab members per run")
    ap.add_argument("--nx", type=int, default=250, help="cells of the lab chute")
    ap.add_argument("--steady", type=int, default=4000, help="steady members")
    ap.add_argument("--member", choices=["lab", "busy", "field", "sleep"], default="lab",
                    help="long members: the virtual lab (default), a fixed CPU load, or "
                         "the terrain case --case (cached to a temporary directory)")
    ap.add_argument("--case", default=None,
                    help="terrain case file for --member field (default: the forested "
                         "Norwegian path of shared/data/field/norway_forest)")
    ap.add_argument("--busy-repeats", type=int, default=25,
                    help="work of a busy member (25 ~ 1 s here)")
    ap.add_argument("--only-steady", action="store_true",
                    help="only the steady members' CPU overhead (item 4)")
    args = ap.parse_args()
    out: dict = {"load_average_before": os.getloadavg(), "cores": os.cpu_count()}
    if args.only_steady:
        cluster, client = _cluster(1)
        try:
            out["steady_cpu"] = steady_cpu(args.steady, client)
        finally:
            client.close()
            cluster.close()
        out["load_average_after"] = os.getloadavg()
        s = out["steady_cpu"]
        for k in ("chunk_rule_before", "chunk_default_now"):
            print(f"bench_ensemble.py: steady {k} (chunk {s[k]['chunk_size']}): overhead "
                  f"{1e6 * s[k]['overhead_cpu_per_member_s']:.2f} us CPU per member = "
                  f"{100 * s[k]['overhead_share_cpu']:.1f} % of "
                  f"{1e6 * s['compute_cpu_per_member_s']:.2f} us", file=sys.stderr)
        print(json.dumps(out, indent=2))
        return
    from pillarflow.ensemble.members import LabScenario

    if args.member == "lab":
        lab = LabScenario(config=(("theta_deg", 29.5), ("chi_per_cm2", 0.51),
                                  ("nx", args.nx)))
        vary = ["theta_deg=28.5:30.5", "gate_mm=5:6"]
    elif args.member == "field":
        from pillarflow.ensemble.members import make_scenario

        case = args.case or _norway_case()
        lab, vary = make_scenario("terrain", case), ["mu=0.14:0.2", "forest_scale=0.5:1.5"]
    elif args.member == "sleep":
        lab, vary = SleepMember(1), ["k=0:1"]
    else:
        lab, vary = BusyMember(args.busy_repeats), ["k=0:1"]
    out["long_member"] = args.member
    for w in (1, 2):
        cluster, client = _cluster(w)
        try:
            client.run(_warm_member, lab)  # compile / load the member's kernels everywhere
            tmp = tempfile.mkdtemp(prefix="bench_ensemble_")
            try:  # with the cache on disk, as a real run
                out[f"lab_{w}_workers"] = _run(lab, vary, args.members, 1, client,
                                               out=Path(tmp) / "ens")
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
            if w == 1:
                svary = ["theta_deg=28:31", "beta=1.3:1.7", "cd=2:4"]
                out["steady_chunked"] = _run("steady", svary, args.steady, 2, client)
                out["steady_unchunked"] = _run("steady", svary, args.steady // 10, 2,
                                               client, chunk_size=1)
                out["steady_cpu"] = steady_cpu(args.steady, client)
        finally:
            client.close()
            cluster.close()
    l1, l2 = out["lab_1_workers"], out["lab_2_workers"]
    out["speedup_2_vs_1"] = l1["wall_s"] / l2["wall_s"]
    out["overhead_share_lab"] = l1["overhead_per_member_s"] / l1["mean_member_s"]
    for k in ("steady_chunked", "steady_unchunked"):
        out[f"overhead_share_{k}"] = (out[k]["overhead_per_member_s"]
                                      / out[k]["mean_member_s"])
    out["load_average_after"] = os.getloadavg()
    out["targets"] = {
        "speedup_2_vs_1": verdict(out["speedup_2_vs_1"], 1.7, "x", fmt=".2f"),
        "overhead_share_lab": verdict(100 * out["overhead_share_lab"], 2.0, "%",
                                      higher_is_better=False, fmt=".2f")}
    for k, v in out["targets"].items():
        print(f"bench_ensemble.py: {k}: {v}", file=sys.stderr)
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
