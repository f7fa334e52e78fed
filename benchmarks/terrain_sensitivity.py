"""Grid and order sensitivity of the terrain solver: a convergence table in Markdown.

Two cases, each run at three cell sizes and with ``--order 1`` and ``--order 2``:

* **the demo** (``pillarflow simulate terrain --demo``), generated at 10, 5 and 2.5 m
  (the terrain is an analytic surface, so each grid samples the same terrain);
* **the bundled Norwegian path** (``pillarflow/data/field/norway_forest_20m``: 85 × 85
  cells of 20 m, the block means of the 5 m source, see ``pillarflow.terrain.bundled``),
  run at 20 m and on the same inputs refined to 10 and 5 m: the elevation interpolated
  bilinearly (rasterio), the release thickness, stems/ha and trunk diameter copied into
  each sub-cell (so the released volume and the stem count are exactly those of 20 m).
  Voellmy μ = 0.155, ξ = 4000 m/s², paper drag, 200 s, as in ``docs/terrain.md``.
  This is the numerical convergence on one terrain; a finer *survey* (the 5 m source
  itself) would also change the terrain and is not what is measured here.

Runout is measured along one fixed path per case, the thalweg of the coarsest grid
(``path.geojson`` of its first run, passed to the others as ``--path-line``), so that rows
differ by the solver only. Each row is one ``pillarflow simulate terrain ... --no-maps
--json`` run in this process (the kernels compile once). Columns: runout (1 kPa), affected
area (peak pressure > 1 kPa), the largest peak pressure and speed, the change of runout
and area against the finest grid of the same order, and the time loop's wall time.

Usage: ``NUMBA_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/terrain_sensitivity.py
[--quick] [--case demo|norway|both] [--json OUT.json]``. ``--quick`` leaves out the finest
grid (2.5 m demo, 5 m Norway); the full table takes 1–6 minutes niced on a shared 2-core
machine, the 5 m Norwegian runs most of it.
"""

from __future__ import annotations

import argparse
import io
import json
import subprocess
import sys
import tempfile
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np

from pillarflow.cli import main as cli_main

KEYS = ("runout_m", "affected_area_m2", "max_pressure_kPa", "max_speed_m_s", "n_steps",
        "wall_s", "mass_balance_rel_error", "energy_bound_ratio_max",
        "energy_bound_ratio_max_far")
SOLVER_FILES = ("src/pillarflow/terrain/kernel_numba.py", "src/pillarflow/terrain/solver.py",
                "src/pillarflow/terrain/forest.py", "src/pillarflow/terrain/_laws.py",
                "src/pillarflow/transient")
"""The files whose uncommitted changes would make the table's commit a lie."""
NORWAY_FLAGS = ("--friction", "voellmy", "--mu", "0.155", "--xi-m-s2", "4000",
                "--t-end-s", "200")


def run_cli(argv: list[str]) -> dict:
    """One ``pillarflow`` run in this process; its ``--json`` document (error on exit ≠ 0)."""
    so, se = io.StringIO(), io.StringIO()
    with redirect_stdout(so), redirect_stderr(se):
        code = cli_main(argv)
    if code != 0:
        raise RuntimeError(f"pillarflow {' '.join(argv)} exited {code}: {se.getvalue()[-800:]}")
    return json.loads(so.getvalue())


def refine_norway(k: int, out: Path) -> dict[str, Path]:
    """The bundled 20 m inputs on cells k times smaller (see the module); file paths."""
    from pillarflow.terrain.bundled import field_data_path
    from pillarflow.terrain.rasters import Grid, Raster, read_raster, resample_to, write_raster

    base = field_data_path("norway_forest_20m")
    files = {"dem": "dem.asc", "release": "release.asc", "stems": "stems_per_ha.asc",
             "diameter": "diameter_cm.asc"}
    if k == 1:
        return {key: base / name for key, name in files.items()}
    out.mkdir(parents=True, exist_ok=True)
    dem = read_raster(base / files["dem"])
    g = dem.grid
    fine = Grid(g.nrows * k, g.ncols * k, g.cell_size_m / k, g.x_west_m, g.y_north_m,
                g.crs_wkt)
    copied = np.kron(dem.values, np.ones((k, k)))
    z = resample_to(Raster(dem.values, g), fine, method="bilinear").values
    z = np.where(np.isfinite(z), z, copied)           # the outer half-cell ring: copied
    paths = {"dem": write_raster(out / "dem.asc", z, fine)}
    for key in ("release", "stems", "diameter"):
        r = read_raster(base / files[key])
        paths[key] = write_raster(out / files[key], np.kron(r.values, np.ones((k, k))), fine)
    return paths


def norway_args(paths: dict[str, Path]) -> list[str]:
    return ["simulate", "terrain", "--dem", str(paths["dem"]), "--release",
            str(paths["release"]), "--forest-stems-per-ha", str(paths["stems"]),
            "--tree-diameter-cm", str(paths["diameter"]), *NORWAY_FLAGS]


def cases(which: str, quick: bool, tmp: Path) -> list[tuple[str, float, list[str]]]:
    """(case, cell size, CLI arguments without --order/--out/--path-line), coarse first."""
    out = []
    if which in ("demo", "both"):
        for dx in (10.0, 5.0) if quick else (10.0, 5.0, 2.5):
            out.append(("demo", dx, ["simulate", "terrain", "--demo", "--demo-cell-size-m",
                                     f"{dx:g}"]))
    if which in ("norway", "both"):
        for k in (1, 2) if quick else (1, 2, 4):
            paths = refine_norway(k, tmp / f"norway_{k}")
            out.append(("Norwegian path", 20.0 / k, norway_args(paths)))
    return out


def measure(which: str, quick: bool) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory(prefix="pf_sens_") as d:
        tmp = Path(d)
        path_of: dict[str, Path] = {}
        for name, dx, argv in cases(which, quick, tmp):
            for order in (1, 2):
                out = tmp / f"run_{name[:4]}_{dx:g}_{order}"
                extra = ["--path-line", str(path_of[name])] if name in path_of else []
                t0 = time.perf_counter()
                doc = run_cli([*argv, "--order", str(order), "--out", str(out), "--no-maps",
                               "--json", *extra])
                total = time.perf_counter() - t0
                path_of.setdefault(name, out / "path.geojson")
                rows.append({"case": name, "cell_size_m": dx, "order": order,
                             **{k: doc.get(k) for k in KEYS}, "run_s": total})
                print(f"# {name} {dx:g} m order {order}: runout {doc.get('runout_m')} m, "
                      f"{total:.1f} s", file=sys.stderr, flush=True)
    return rows


def _pct(v: float | None, ref: float | None) -> str:
    if v is None or ref is None or ref == 0:
        return "–"
    return f"{100.0 * (v - ref) / ref:+.1f} %"


def _ratio(v: float | None) -> str:
    return "–" if v is None else f"{v:.2f}"


def markdown(rows: list[dict]) -> str:
    """The table: one row per run, changes against the finest grid of the same order.

    The last column is the summary's free-fall check (issue #19): the largest peak speed over
    √(2 g (z_top − z)) among the cells with peak h > 0.1 m, over all of them and over those
    more than 30 m below the release top; above 1 a cell ran faster than a frictionless fall
    from the top of the release allows.
    """
    head = ("| case | cell (m) | order | runout (m) | Δ runout | affected area (ha) | "
            "Δ area | max pressure (kPa) | max speed (m/s) | steps | loop (s) | "
            "speed / free fall (all; far) |")
    lines = [head, "|" + "---|" * 12]
    finest = {}
    for r in rows:
        key = (r["case"], r["order"])
        if key not in finest or r["cell_size_m"] < finest[key]["cell_size_m"]:
            finest[key] = r
    for r in rows:
        f = finest[(r["case"], r["order"])]
        ro = r["runout_m"]
        area = r["affected_area_m2"]
        lines.append(
            f"| {r['case']} | {r['cell_size_m']:g} | {r['order']} | "
            f"{'–' if ro is None else f'{ro:.0f}'} | {_pct(ro, f['runout_m'])} | "
            f"{area / 1e4:.1f} | {_pct(area, f['affected_area_m2'])} | "
            f"{r['max_pressure_kPa']:.0f} | {r['max_speed_m_s']:.1f} | {r['n_steps']} | "
            f"{r['wall_s']:.1f} | {_ratio(r.get('energy_bound_ratio_max'))}; "
            f"{_ratio(r.get('energy_bound_ratio_max_far'))} |")
    return "\n".join(lines)


def _commit() -> str:
    try:
        root = Path(__file__).resolve().parents[1]
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--",
                                *SOLVER_FILES],
                               capture_output=True, text=True, check=True).stdout.strip()
        return sha + (" (with uncommitted solver changes)" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="leave out the finest grid")
    ap.add_argument("--case", choices=("demo", "norway", "both"), default="both")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows as JSON")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = measure(args.case, args.quick)
    print(markdown(rows))
    print(f"\nMeasured on commit {_commit()}, {time.perf_counter() - t0:.0f} s in all.")
    if args.json is not None:
        args.json.write_text(json.dumps({"commit": _commit(), "rows": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
