"""pillarflow ``simulate terrain`` side by side with AvaFrame 2.1 com1DFA (issue #13).

Identical generated cases, built by AvaFrame's own ``in3Utils.generateTopo`` (an inclined
plane ``IP`` and a hockey stick ``HS``, no channel, 5 m cells), a rectangular release of 1 m
(bed-normal), and for the forest case a rectangular forest band across the track. Both models
run Voellmy friction with the same μ, ξ and density on the SAME grid: AvaFrame in its own
virtual environment (``benchmarks/_avaframe_driver.py``, a subprocess; AvaFrame pins NumPy < 2
and is never a pillarflow dependency), pillarflow through its CLI (``pillarflow simulate
terrain --friction voellmy --mu --xi-m-s2 --flow-density-kg-m3``) on the DEM that AvaFrame
wrote, the release and forest written here as ESRI ASCII grids on that DEM's grid.

Compared, each computed HERE from the two models' rasters by one function (apples to apples):

- runout: the farthest point along the path (the straight centre line of the generated
  topography, down-slope +x, s measured in the horizontal from the release's upper edge) of
  the cells whose peak pressure exceeds 1 kPa (AIMEC's ``pressureLimit``);
- affected area: map area of the cells with peak pressure > 1 kPa;
- peak speed: the maximum of the peak-speed raster;
- wall time (and CPU time) of the run, one core each (``NUMBA_NUM_THREADS=1``; AvaFrame with
  ``nCPU = 1``, ``OMP_NUM_THREADS=1``).

Forest: AvaFrame 2.1's resistance force per particle is ρ A cResH |u|² (``DFAfunctionsCython.
computeResForce``), i.e. τ_res = ρ cResH |u|² per unit bed area with cResH = 0.01 by default,
applied only where the cell's flow speed and thickness exceed ``forestVMin`` = 6 m/s and
``forestThMin`` = 0.6 m (below them: detrainment K = 5 Pa instead; above 40 m/s or 10 m: the
forest is destroyed), ``com1DFATools.updateResCoeffFields``. Runs: AvaFrame default, AvaFrame
drag-only (no detrainment, no lower thresholds), and pillarflow with (a) that drag emulated
exactly (``ForestDrag(beta=0, cd=1, h_cap_m=H)`` and n_b D = cResH/H per cell: τ_f/ρ = cResH
|u|² wherever h ≥ H), (b) the ``avaframe`` preset, (c) the paper's drag (β = 1.5, C_d = 3),
(d) the ``mot-voellmy`` preset, the last three with the forest's stems and diameter. See
``docs/terrain_avaframe.md``.

Usage::

    nice -n 10 .venv/bin/python benchmarks/avaframe_compare.py [--avaframe-python PATH]
        [--out DIR] [--store] [--stored] [--order {1,2}] [--grid-dx-m DX ...] [--json]

``--order 2`` runs pillarflow's terrain solver at second order (MUSCL + Heun,
``run_terrain(order=2)``). ``pillarflow simulate terrain`` has no order flag and a case file
does not record one, so at order 2 the CLI runs are replaced by ``run_case`` in this process
with the same case and a solver that passes ``order=2`` to ``run_terrain`` (same products,
same rasters read back).

Without AvaFrame (no interpreter that imports ``avaframe``) it prints why and exits 0, unless
``--stored`` is given: then pillarflow runs and is compared with the AvaFrame results stored in
``docs/data/avaframe_compare/`` (written by ``--store``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def use_one_core() -> None:
    """One core for pillarflow in this process too (numba reads NUMBA_NUM_THREADS when it is
    first imported; pillarflow is imported lazily, after this is called by ``main``): with two
    threads on a loaded machine the threads spin at every barrier and both wall and CPU time
    mean little. Only the scripts' ``main`` calls it: importing this module (the tests do)
    must leave the importer's environment alone, or numba refuses every later parallel
    kernel of that process."""
    os.environ["NUMBA_NUM_THREADS"] = "1"
    os.environ.setdefault("OMP_NUM_THREADS", "1")

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DRIVER = HERE / "_avaframe_driver.py"
STORED = REPO / "docs" / "data" / "avaframe_compare"
IMG = REPO / "docs" / "img" / "terrain"
DEFAULT_AVAFRAME_PYTHON = Path("/work/avaframe_venv/bin/python")

MU, XI_M_S2, RHO_KG_M3, H0_M = 0.155, 4000.0, 200.0, 1.0
DX_M = 5.0
PRESSURE_LIMIT_KPA = 1.0
CRESH = 0.01            # AvaFrame 2.1 com1DFACfg.ini default
EMULATION_H_CAP_M = 0.005
FOREST_STEMS_PER_HA, FOREST_D_M = 400.0, 0.25

# topography (generateTopo, lower-left cell centre at (0, 0)); boxes (x0, x1, y0, y1) on cell
# edges, so "cell centre inside" is unambiguous for both models
TOPO = {
    "IP": {"demType": "IP", "dx": DX_M, "xEnd": 800, "yEnd": 300, "meanAlpha": 30, "z0": 500,
           "channel": "False"},
    "HS": {"demType": "HS", "dx": DX_M, "xEnd": 1000, "yEnd": 300, "meanAlpha": 30, "z0": 250,
           "rCirc": 100, "channel": "False"},
}
RELEASE_BOX_M = (47.5, 97.5, 97.5, 202.5)
FOREST_BOX_M = (297.5, 447.5, 47.5, 252.5)
T_END_S = {"IP": 20.0, "HS": 200.0}

# AvaFrame runs: (name, topography, forest?, com1DFA overrides beyond the common ones)
AVA_RUNS = [
    ("ip_bare", "IP", False, {}, DX_M),
    ("hs_bare", "HS", False, {}, DX_M),
    ("hs_forest_default", "HS", True, {}, DX_M),
    ("hs_forest_dragonly", "HS", True, {"detrainment": "False", "forestVMin": 0.0,
                                        "forestThMin": 0.0}, DX_M),
    ("hs_bare_2.5m", "HS", False, {}, 2.5),
]
REFINED_DX_M = (5.0, 2.5, 1.25)  # pillarflow's grid study (bare cases, in-process API)
# pillarflow runs: (name, topography, forest: None | 'emulate' | preset name)
PF_RUNS = [
    ("ip_bare", "IP", None),
    ("hs_bare", "HS", None),
    ("hs_forest_emulate_cresh", "HS", "emulate"),
    ("hs_forest_avaframe_preset", "HS", "avaframe"),
    ("hs_forest_paper", "HS", "paper"),
    ("hs_forest_mot_voellmy", "HS", "mot-voellmy"),
]
PAIRS = [  # (label, AvaFrame run, pillarflow run)
    ("inclined plane, bare (t_end 20 s)", "ip_bare", "ip_bare"),
    ("hockey stick, bare", "hs_bare", "hs_bare"),
    ("hockey stick, forest: cResH drag only", "hs_forest_dragonly", "hs_forest_emulate_cresh"),
    ("hockey stick, forest: AvaFrame default vs paper drag", "hs_forest_default",
     "hs_forest_paper"),
]


def cpu_children_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def avaframe_available(python: Path) -> str | None:
    """None when ``python`` imports avaframe, else the reason."""
    if not python.exists():
        return f"no AvaFrame interpreter at {python}"
    res = subprocess.run([str(python), "-c", "import avaframe"], capture_output=True, text=True)
    if res.returncode != 0:
        return f"{python} cannot import avaframe ({res.stderr.strip().splitlines()[-1:]})"
    return None


# ---------------------------------------------------------------- AvaFrame side

def run_avaframe(python: Path, work: Path, name: str, topo: str, forest: bool,
                 extra: dict, dx_m: float = DX_M) -> dict:
    """Run one AvaFrame case through the driver; its metadata (times, file paths).

    On a grid finer than 5 m the lower-left cell centre moves to (−dx/2, −dx/2) so that the
    release and forest edges stay between cell centres; generateTopo then shifts the terrain
    by dx/2 (z(x) = f(x + dx/2)), 1.25 m at dx = 2.5 m, said in the docs.
    """
    xl = 0.0 if dx_m == DX_M else -0.5 * dx_m
    spec = {
        "avalanche_dir": str(work / f"ava_{name}"),
        "topo": {**TOPO[topo], "dx": dx_m}, "demdata": {"xl": xl, "yl": xl},
        "release_box_m": list(RELEASE_BOX_M), "release_thickness_m": H0_M,
        "forest_box_m": list(FOREST_BOX_M) if forest else None,
        "com1dfa": {"frictModel": "Voellmy", "muvoellmy": MU, "xsivoellmy": XI_M_S2,
                    "rho": RHO_KG_M3, "tEnd": T_END_S[topo], "meshCellSize": dx_m,
                    "simTypeList": "res" if forest else "null", "resType": "ppr|pft|pfv",
                    "secRelArea": "False", "cResH": CRESH, **extra},
    }
    spec_path = work / f"spec_{name}.json"
    spec_path.write_text(json.dumps(spec, indent=1))
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env.pop("PYTHONPATH", None)
    wall0, cpu0 = time.perf_counter(), cpu_children_s()
    res = subprocess.run([str(python), str(DRIVER), str(spec_path)], capture_output=True,
                         text=True, env=env, cwd=work)
    wall, cpu = time.perf_counter() - wall0, cpu_children_s() - cpu0
    (work / f"avaframe_{name}.log").write_text(res.stdout + res.stderr)
    if res.returncode != 0:
        raise RuntimeError(f"AvaFrame run {name} failed:\n{res.stderr[-3000:]}")
    meta = json.loads(res.stdout.strip().splitlines()[-1])
    meta.update(process_wall_s=wall, process_cpu_s=cpu, spec=spec)
    for line in (res.stdout + res.stderr).splitlines():
        if "com1DFA computation took" in line:
            meta["computation_s"] = float(line.split("took:")[1].split()[0])
        elif "Ending computation at time t =" in line:
            meta["t_stop_s"] = float(line.split("t =")[1].split()[0])
        elif "Initialized particles. MTot =" in line:
            meta["released_mass_kg"] = float(line.split("MTot =")[1].split()[0])
            meta["particles"] = int(line.split("kg,")[1].split()[0])
    return meta


# ---------------------------------------------------------------- rasters and metrics

def read_grid(path: Path):
    from pillarflow.terrain.rasters import read_raster

    r = read_raster(path)
    return np.where(np.isnan(r.values), 0.0, r.values), r.grid


def box_mask(grid, box) -> np.ndarray:
    """Cells whose centre lies inside the box (x0, x1, y0, y1)."""
    x, y = np.meshgrid(grid.x_centres_m(), grid.y_centres_m())
    return (x > box[0]) & (x < box[1]) & (y > box[2]) & (y < box[3])


def footprint(ppr_kpa: np.ndarray, pfv: np.ndarray, grid) -> dict:
    """Runout, area, peak speed from peak-pressure [kPa] and peak-speed [m/s] rasters.

    The path is the centre line y = const of the generated topography, running down-slope in
    +x; s is the horizontal distance from the release's upper edge x = RELEASE_BOX_M[0]. The
    runout is the largest s of a cell centre with peak pressure > 1 kPa (AIMEC's
    ``pressureLimit``), the area the map area of those cells.
    """
    x, _ = np.meshgrid(grid.x_centres_m(), grid.y_centres_m())
    hit = ppr_kpa > PRESSURE_LIMIT_KPA
    runout = float((x[hit] - RELEASE_BOX_M[0]).max()) if hit.any() else 0.0
    return {"runout_m": runout, "affected_area_m2": float(hit.sum() * grid.cell_size_m**2),
            "max_speed_m_s": float(pfv.max()), "max_pressure_kPa": float(ppr_kpa.max())}


# ---------------------------------------------------------------- pillarflow side

def pillarflow_cmd() -> list[str]:
    exe = Path(sys.executable).parent / "pillarflow"
    if exe.exists():
        return [str(exe)]
    return [sys.executable, "-c", "import sys; from pillarflow.cli import main; sys.exit(main())"]


def write_inputs(work: Path, dem_path: Path) -> dict[str, Path]:
    """Release (1 m) and forest mask on the DEM's grid, ESRI ASCII."""
    from pillarflow.terrain.rasters import write_raster

    _, grid = read_grid(dem_path)
    rel = np.where(box_mask(grid, RELEASE_BOX_M), H0_M, 0.0)
    forest = box_mask(grid, FOREST_BOX_M).astype(float)
    paths = {"release": work / "release_m.asc", "forest_mask": work / "forest_mask.asc"}
    write_raster(paths["release"], rel, grid)
    write_raster(paths["forest_mask"], forest, grid)
    return paths


def solver_with_order(order: int):
    """A ``run_case`` solver: :func:`pillarflow.terrain.pipeline.solve` with ``order`` passed
    to ``run_terrain`` (the CLI and the case file have no order)."""
    import functools

    from pillarflow.terrain import pipeline
    from pillarflow.terrain import solver as terrain_solver

    def solve(case, inputs, **kwargs):
        plain = terrain_solver.run_terrain
        terrain_solver.run_terrain = functools.partial(plain, order=order)
        try:
            return pipeline.solve(case, inputs, **kwargs)
        finally:
            terrain_solver.run_terrain = plain

    return solve


def run_pillarflow_case(work: Path, name: str, dem: Path, inputs: dict, topo: str,
                        forest: str | None, order: int) -> dict:
    """The CLI run of :func:`run_pillarflow_cli` as ``run_case`` in this process, at
    ``order``; the case's parameters are the CLI's."""
    from pillarflow.terrain import TerrainCase, run_case

    out = work / f"pf_{name}"
    if out.exists():
        shutil.rmtree(out)
    kw = {}
    if forest is not None:
        kw = {"forest_mask": str(inputs["forest_mask"]), "stems_per_ha": FOREST_STEMS_PER_HA,
              "tree_diameter_m": FOREST_D_M, "forest_drag": forest}
    case = TerrainCase(dem=str(dem), release=str(inputs["release"]), friction="voellmy",
                       friction_params={"mu": MU, "xi_m_s2": XI_M_S2},
                       flow_density_kg_m3=RHO_KG_M3, t_end_s=T_END_S[topo],
                       ke_stop_fraction=0.01, **kw)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    run = run_case(case, out, progress=None, maps=False, solver=solver_with_order(order))
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    summary = run.summary
    ppr, grid = read_grid(out / "peak_pressure_kPa.asc")
    pfv, _ = read_grid(out / "peak_speed_m_s.asc")
    pft, _ = read_grid(out / "peak_thickness_m.asc")
    return {"command": f"run_case(TerrainCase(..., forest_drag={forest!r}), solver=order "
                       f"{order})", "summary": summary, "process_wall_s": wall,
            "process_cpu_s": cpu, "ppr": ppr, "pfv": pfv, "pft": pft, "grid": grid}


def run_pillarflow_cli(work: Path, name: str, dem: Path, inputs: dict, topo: str,
                       forest: str | None, order: int = 1) -> dict:
    if order != 1:
        return run_pillarflow_case(work, name, dem, inputs, topo, forest, order)
    out = work / f"pf_{name}"
    if out.exists():
        shutil.rmtree(out)
    cmd = [*pillarflow_cmd(), "simulate", "terrain", "--dem", str(dem),
           "--release", str(inputs["release"]), "--friction", "voellmy", "--mu", str(MU),
           "--xi-m-s2", str(XI_M_S2), "--flow-density-kg-m3", str(RHO_KG_M3),
           "--t-end-s", str(T_END_S[topo]), "--ke-stop-fraction", "0.01",
           "--out", str(out), "--no-maps", "--json"]
    if forest is not None:
        cmd += ["--forest-mask", str(inputs["forest_mask"]), "--stems-per-ha",
                str(FOREST_STEMS_PER_HA), "--tree-diameter-m", str(FOREST_D_M),
                "--forest-drag", forest]
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    wall0, cpu0 = time.perf_counter(), cpu_children_s()
    res = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall, cpu = time.perf_counter() - wall0, cpu_children_s() - cpu0
    if res.returncode != 0:
        raise RuntimeError(f"pillarflow run {name} failed: {res.stderr[-2000:]}")
    summary = json.loads(res.stdout)
    ppr, grid = read_grid(out / "peak_pressure_kPa.asc")
    pfv, _ = read_grid(out / "peak_speed_m_s.asc")
    pft, _ = read_grid(out / "peak_thickness_m.asc")
    return {"command": " ".join(cmd[len(pillarflow_cmd()) - 1:]), "summary": summary,
            "process_wall_s": wall, "process_cpu_s": cpu, "ppr": ppr, "pfv": pfv, "pft": pft,
            "grid": grid}


def run_pillarflow_emulation(dem: Path, inputs: dict, topo: str, order: int = 1) -> dict:
    """AvaFrame's τ_res = ρ cResH |u|² in the forest, exactly for h ≥ EMULATION_H_CAP_M:
    ForestDrag(β = 0, C_d = 1, h_cap = H) with n_b D = n D cos θ = cResH / H per cell."""
    from pillarflow.terrain import ForestDrag, run_terrain
    from pillarflow.transient.friction import VoellmyFriction

    z, grid = read_grid(dem)
    rel, _ = read_grid(inputs["release"])
    mask, _ = read_grid(inputs["forest_mask"])
    gy, gx = np.gradient(z, grid.cell_size_m)  # centred, one-sided at the edges (as the solver)
    cos_theta = 1.0 / np.sqrt(1.0 + gx**2 + gy**2)
    nd_map = mask * CRESH / (EMULATION_H_CAP_M * cos_theta)
    drag = ForestDrag(beta=0.0, cd=1.0, h_cap_m=EMULATION_H_CAP_M, name="avaframe-cResH")
    wall0, cpu0 = time.perf_counter(), time.process_time()
    res = run_terrain(z, grid.cell_size_m, rel, friction=VoellmyFriction(mu_coulomb=MU,
                      xi_m_s2=XI_M_S2), forest_nd_per_m=nd_map, drag=drag,
                      density_kg_m3=RHO_KG_M3, t_end_s=T_END_S[topo], ke_stop_fraction=0.01,
                      progress=False, snapshot_every_s=None, order=order)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    summary = {"wall_s": res.wall_s, "t_stop_s": res.t_stop_s,
               "mass_balance_rel_error": res.mass_balance_rel_error,
               "released_volume_m3": res.released_volume_m3,
               "energy_forest_J": float(res.energy_forest_J),
               "energy_bed_J": float(res.energy_bed_J)}
    return {"command": "run_terrain(..., drag=ForestDrag(beta=0, cd=1, h_cap_m="
                       f"{EMULATION_H_CAP_M}), forest_nd_per_m=cResH/(h_cap cos θ) in the mask)",
            "summary": summary, "process_wall_s": wall, "process_cpu_s": cpu,
            "ppr": res.peak_pressure_kPa, "pfv": res.peak_speed_m_s,
            "pft": res.peak_thickness_m, "grid": grid}


def generated_elevation(topo: str, x_m: np.ndarray) -> np.ndarray:
    """generateTopo's IP and HS (no channel) as functions of the down-slope x [m]
    (``in3Utils/generateTopo.py``: ``inclinedplane``, ``hockey``); checked against the DEM
    that AvaFrame writes when it is run."""
    t = TOPO[topo]
    tan_a = np.tan(np.radians(t["meanAlpha"]))
    if topo == "IP":
        return t["z0"] - tan_a * x_m
    r = t["rCirc"]
    x1 = t["z0"] / tan_a
    xc = r / np.tan(np.radians(0.5 * (180.0 - t["meanAlpha"])))
    yc = xc * np.cos(np.radians(t["meanAlpha"]))
    z = np.where(x_m < x1 - yc, t["z0"] - tan_a * x_m, 0.0)
    arc = (x_m >= x1 - yc) & (x_m <= x1 + xc)
    return np.where(arc, r - np.sqrt(np.abs(r**2 - (x1 + xc - x_m) ** 2)), z)


def grid_study(log, order: int = 1, dx_list=REFINED_DX_M) -> dict:
    """pillarflow on the bare cases at 5, 2.5 and 1.25 m (cells tiling the 5 m cells, the
    release exactly the same area), through the API in this process (after a warm-up):
    footprint metrics and the solver's wall and CPU time."""
    from pillarflow.terrain import run_terrain
    from pillarflow.terrain.rasters import Grid
    from pillarflow.transient.friction import VoellmyFriction

    out: dict = {}
    friction = VoellmyFriction(mu_coulomb=MU, xi_m_s2=XI_M_S2)
    for topo in TOPO:
        for dx in dx_list:
            x_end, y_end = TOPO[topo]["xEnd"], TOPO[topo]["yEnd"]
            grid = Grid(nrows=int(round((y_end + DX_M) / dx)),
                        ncols=int(round((x_end + DX_M) / dx)), cell_size_m=dx,
                        x_west_m=-0.5 * DX_M, y_north_m=y_end + 0.5 * DX_M)
            xx, yy = np.meshgrid(grid.x_centres_m(), grid.y_centres_m())
            z = generated_elevation(topo, xx)
            rel = np.where(box_mask(grid, RELEASE_BOX_M), H0_M, 0.0)
            print(f"pillarflow grid study: {topo} at {dx} m ...", file=log, flush=True)
            wall0, cpu0 = time.perf_counter(), time.process_time()
            res = run_terrain(z, dx, rel, friction=friction, density_kg_m3=RHO_KG_M3,
                              t_end_s=T_END_S[topo], ke_stop_fraction=0.01, progress=False,
                              snapshot_every_s=None, order=order)
            wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
            m = footprint(res.peak_pressure_kPa, res.peak_speed_m_s, grid)
            m.update(order=order, solver_wall_s=res.wall_s, call_wall_s=wall, call_cpu_s=cpu,
                     t_stop_s=res.t_stop_s, n_steps=res.n_steps,
                     released_volume_m3=res.released_volume_m3,
                     mass_balance_rel_error=res.mass_balance_rel_error,
                     cell_updates_per_s=res.cell_updates_per_s)
            out[f"{topo}_{dx:g}m"] = m
    return out


def time_hs_bare(work: Path, dem: Path, inputs: dict, log, repeats: int = 3,
                 order: int = 1) -> dict:
    """The hockey stick, bare, timed in this process after the warm-ups: ``run_case`` (files
    in, products out, no maps: the counterpart of AvaFrame's ``com1DFAMain``) and
    ``run_terrain`` (the solver); the least wall and CPU time of ``repeats`` runs each."""
    from pillarflow.terrain import TerrainCase, run_case, run_terrain
    from pillarflow.transient.friction import VoellmyFriction

    case = TerrainCase(dem=str(dem), release=str(inputs["release"]), friction="voellmy",
                       friction_params={"mu": MU, "xi_m_s2": XI_M_S2},
                       flow_density_kg_m3=RHO_KG_M3, t_end_s=T_END_S["HS"])
    z, grid = read_grid(dem)
    rel, _ = read_grid(inputs["release"])
    rows: dict = {"run_case_wall_s": [], "run_case_cpu_s": [], "run_terrain_wall_s": [],
                  "run_terrain_cpu_s": [], "solver_wall_s": []}
    print("pillarflow timing: hockey stick, bare ...", file=log, flush=True)
    for i in range(repeats):
        out = work / f"timing_{i}"
        if out.exists():
            shutil.rmtree(out)
        w0, c0 = time.perf_counter(), time.process_time()
        run_case(case, out, progress=None, maps=False,
                 solver=None if order == 1 else solver_with_order(order))
        rows["run_case_wall_s"].append(time.perf_counter() - w0)
        rows["run_case_cpu_s"].append(time.process_time() - c0)
        w0, c0 = time.perf_counter(), time.process_time()
        res = run_terrain(z, grid.cell_size_m, rel, friction=VoellmyFriction(
            mu_coulomb=MU, xi_m_s2=XI_M_S2), density_kg_m3=RHO_KG_M3,
            t_end_s=T_END_S["HS"], progress=False, snapshot_every_s=None, order=order)
        rows["run_terrain_wall_s"].append(time.perf_counter() - w0)
        rows["run_terrain_cpu_s"].append(time.process_time() - c0)
        rows["solver_wall_s"].append(res.wall_s)
    best = {k: min(v) for k, v in rows.items()}
    best.update(order=order, repeats=repeats, cell_updates=res.cell_updates, n_steps=res.n_steps,
                cell_updates_per_s=res.cell_updates_per_s, all=rows)
    return best


def warm_up_in_process(order: int = 1) -> None:
    """Compile (or load from numba's cache) the terrain kernels in this process."""
    from pillarflow.terrain import ForestDrag, run_terrain
    from pillarflow.transient.friction import VoellmyFriction

    z = np.add.outer(np.zeros(12), -0.5 * DX_M * np.arange(12))
    rel = np.zeros_like(z)
    rel[4:8, 2:5] = 1.0
    for nd, drag in ((None, "paper"), (0.01, ForestDrag(beta=0.0, cd=1.0, h_cap_m=0.005))):
        run_terrain(z, DX_M, rel, friction=VoellmyFriction(mu_coulomb=MU, xi_m_s2=XI_M_S2),
                    forest_nd_per_m=nd, drag=drag, t_end_s=2.0, progress=False,
                    snapshot_every_s=None, order=order)


# ---------------------------------------------------------------- drag-law mapping

def drag_table(h_m: float, u_m_s: float, theta_deg: float) -> dict:
    """Forest drag per unit bed area over ρ [m²/s²] of each law at one (h, u, θ), and the
    basal Voellmy friction, for the forest of the comparison (n, D per map area)."""
    from pillarflow.terrain.forest import AVAFRAME_DRAG, MOT_VOELLMY_DRAG, PAPER_DRAG

    g, c = 9.81, np.cos(np.radians(theta_deg))
    nb_d = FOREST_STEMS_PER_HA / 1e4 * FOREST_D_M * c
    rows = {"avaframe_2.1_cResH": CRESH * u_m_s**2}
    for d in (AVAFRAME_DRAG, PAPER_DRAG, MOT_VOELLMY_DRAG):
        rows[f"pillarflow_{d.name}"] = nb_d * (d.beta * g * c * h_m**2
                                               + d.cd * min(h_m, d.h_cap_m) * u_m_s**2)
    basal = MU * g * c * h_m + g * u_m_s**2 / XI_M_S2
    return {"h_m": h_m, "u_m_s": u_m_s, "theta_deg": theta_deg,
            "basal_voellmy_m2_s2": basal,
            "drag_m2_s2": rows, "drag_over_basal": {k: v / basal for k, v in rows.items()}}


# ---------------------------------------------------------------- maps

def draw_maps(pairs: list, path: Path, forest_grid=None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(len(pairs), 2, figsize=(11, 2.3 * len(pairs) + 0.6),
                             squeeze=False, constrained_layout=True)
    for row, (title_l, a, title_r, b, grid, forest) in enumerate(pairs):
        ext = (grid.x_west_m, grid.x_west_m + grid.ncols * grid.cell_size_m,
               grid.y_north_m - grid.nrows * grid.cell_size_m, grid.y_north_m)
        for col, (title, field) in enumerate(((title_l, a), (title_r, b))):
            ax = axes[row, col]
            im = ax.imshow(np.where(field > 0.1, field, np.nan), extent=ext,
                           norm=LogNorm(0.1, 300), cmap="viridis", origin="upper")
            x, y = grid.x_centres_m(), grid.y_centres_m()
            ax.contour(x, y, field, levels=[PRESSURE_LIMIT_KPA], colors="red", linewidths=0.8)
            if forest:
                x0, x1, y0, y1 = FOREST_BOX_M
                ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="darkgreen", lw=1.2)
            x0, x1, y0, y1 = RELEASE_BOX_M
            ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="k", lw=0.8)
            ax.set_title(title, fontsize=9)
            ax.set_aspect("equal")
            ax.set_xlim(0, 800 if grid.ncols * grid.cell_size_m > 800 else ext[1])
            ax.tick_params(labelsize=7)
            if row == len(pairs) - 1:
                ax.set_xlabel("x [m] (down-slope)", fontsize=8)
            if col == 0:
                ax.set_ylabel("y [m]", fontsize=8)
    fig.colorbar(im, ax=axes, shrink=0.8, label="peak pressure [kPa] (red: 1 kPa)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------- storing AvaFrame results

def store_avaframe(ava: dict, ava_rasters: dict, path: Path) -> None:
    from pillarflow.terrain.rasters import write_raster

    path.mkdir(parents=True, exist_ok=True)
    for name, (ppr, pfv, grid) in ava_rasters.items():
        if grid.cell_size_m != DX_M:
            continue  # the refined run: metrics only
        for kind, arr in (("ppr_kPa", ppr), ("pfv_m_s", pfv)):
            p = path / f"{name}_{kind}.asc"
            write_raster(p, np.round(arr, 3), grid)
    (path / "avaframe_metrics.json").write_text(json.dumps(ava, indent=1, sort_keys=True))


def load_stored(path: Path) -> tuple[dict, dict]:
    ava = json.loads((path / "avaframe_metrics.json").read_text())
    rasters = {}
    for name in ava:
        if not (path / f"{name}_ppr_kPa.asc").exists():
            continue
        ppr, grid = read_grid(path / f"{name}_ppr_kPa.asc")
        pfv, _ = read_grid(path / f"{name}_pfv_m_s.asc")
        rasters[name] = (ppr, pfv, grid)
    return ava, rasters


# ---------------------------------------------------------------- main

def pillarflow_source() -> dict:
    """Where the pillarflow that ran comes from (the package folder, the checkout's commit)."""
    import pillarflow

    src = Path(pillarflow.__file__).resolve().parent
    commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    snapshot = src.parent.parent / "COMMIT"  # a `git archive` export run via PYTHONPATH
    return {"package": str(src), "checkout_head": commit,
            "snapshot_commit": snapshot.read_text().strip() if snapshot.exists() else None}


def rel_diff(a: float, b: float) -> float:
    return (a - b) / b if b else float("nan")


def main(argv: list[str] | None = None) -> int:
    use_one_core()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--avaframe-python", type=Path,
                    default=Path(os.environ.get("AVAFRAME_PYTHON", DEFAULT_AVAFRAME_PYTHON)),
                    help="python of the virtual environment where avaframe is installed")
    ap.add_argument("--out", type=Path, default=None,
                    help="work folder (default: a temporary folder, removed at the end)")
    ap.add_argument("--store", action="store_true",
                    help="write AvaFrame's metrics and peak rasters into docs/data/"
                         "avaframe_compare and the maps into docs/img/terrain")
    ap.add_argument("--stored", action="store_true",
                    help="compare with the stored AvaFrame results instead of running it")
    ap.add_argument("--order", type=int, choices=(1, 2), default=1,
                    help="order of pillarflow's terrain scheme (2: MUSCL + Heun; default 1)")
    ap.add_argument("--grid-dx-m", type=float, nargs="+", default=list(REFINED_DX_M),
                    metavar="DX", help="cell sizes of pillarflow's grid study [m] (default "
                                       "5 2.5 1.25; each must tile the 5 m cells)")
    ap.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    args = ap.parse_args(argv)
    bad = [d for d in args.grid_dx_m if not (d > 0 and abs(DX_M / d - round(DX_M / d)) < 1e-9)]
    if bad:
        print(f"avaframe_compare: --grid-dx-m = {bad[0]!r}; valid: positive, 5 m / DX an "
              f"integer (5, 2.5, 1.25, ...)", file=sys.stderr)
        return 2
    order = args.order

    reason = None if args.stored else avaframe_available(args.avaframe_python)
    if reason is not None:
        print(f"avaframe_compare: skipped: {reason} (install AvaFrame 2.1 in its own venv and "
              f"pass --avaframe-python, or use --stored)", file=sys.stderr)
        return 0

    tmp = None
    if args.out is None:
        tmp = tempfile.TemporaryDirectory(prefix="avaframe_compare_")
        work = Path(tmp.name)
    else:
        work = args.out
        work.mkdir(parents=True, exist_ok=True)
    load0 = os.getloadavg()
    log = sys.stderr

    # ---- AvaFrame (or the stored results)
    dem_for = {}
    if args.stored:
        ava, ava_rasters = load_stored(STORED)
        from pillarflow.terrain.rasters import Grid, write_raster

        for topo, t in TOPO.items():  # generateTopo's DEM, rebuilt by its formula
            grid = Grid(nrows=int(t["yEnd"] / DX_M) + 1, ncols=int(t["xEnd"] / DX_M) + 1,
                        cell_size_m=DX_M, x_west_m=-0.5 * DX_M, y_north_m=t["yEnd"] + 0.5 * DX_M)
            xx, _ = np.meshgrid(grid.x_centres_m(), grid.y_centres_m())
            dem_for[topo] = write_raster(work / f"dem_{topo}.asc",
                                         generated_elevation(topo, xx), grid)
    else:
        ava, ava_rasters = {}, {}
        for name, topo, forest, extra, dx_m in AVA_RUNS:
            print(f"AvaFrame com1DFA: {name} ...", file=log, flush=True)
            meta = run_avaframe(args.avaframe_python, work, name, topo, forest, extra, dx_m)
            ppr, grid = read_grid(Path(meta["peak_files"]["ppr"]))
            pfv, _ = read_grid(Path(meta["peak_files"]["pfv"]))
            ava_rasters[name] = (ppr, pfv, grid)
            if dx_m == DX_M:
                dem_for.setdefault(topo, Path(meta["dem"]))
            ava[name] = {k: meta.get(k) for k in ("wall_s", "cpu_s", "process_wall_s",
                                                   "process_cpu_s", "computation_s",
                                                   "t_stop_s", "released_mass_kg", "particles",
                                                   "avaframe_version")}
            ava[name]["com1dfa_settings"] = meta["spec"]["com1dfa"]
            ava[name]["metrics"] = footprint(ppr, pfv, grid)
    # ---- pillarflow
    inputs = {}
    for topo in TOPO:
        d = work / f"inputs_{topo}"
        d.mkdir(exist_ok=True)
        inputs[topo] = write_inputs(d, dem_for[topo])
    print("pillarflow warm-up (compiles or loads the numba kernels) ...", file=log, flush=True)
    run_pillarflow_cli(work, "warmup", dem_for["IP"], inputs["IP"], "IP", None, order)
    warm_up_in_process(order)
    dem_check = {}
    for topo, dem in dem_for.items():
        z_file, g_file = read_grid(dem)
        xx, _ = np.meshgrid(g_file.x_centres_m(), g_file.y_centres_m())
        dem_check[topo] = float(np.abs(generated_elevation(topo, xx) - z_file).max())
    study = grid_study(log, order, tuple(args.grid_dx_m))
    timing = time_hs_bare(work, dem_for["HS"], inputs["HS"], log, order=order)
    pf = {}
    for name, topo, forest in PF_RUNS:
        print(f"pillarflow simulate terrain: {name} ...", file=log, flush=True)
        if forest == "emulate":
            pf[name] = run_pillarflow_emulation(dem_for[topo], inputs[topo], topo, order)
        else:
            pf[name] = run_pillarflow_cli(work, name, dem_for[topo], inputs[topo], topo,
                                          forest, order)
        pf[name]["metrics"] = footprint(pf[name]["ppr"], pf[name]["pfv"], pf[name]["grid"])
    load1 = os.getloadavg()

    # ---- the drag laws at the state where the bare flow enters the forest
    b = pf["hs_bare"]
    grid = b["grid"]
    x = grid.x_centres_m()
    jc = int(np.argmin(np.abs(grid.y_centres_m() - 150.0)))
    j0 = int(np.argmin(np.abs(x - (FOREST_BOX_M[0] + 2.5))))
    z, _ = read_grid(dem_for["HS"])
    slope = np.degrees(np.arctan(abs(z[jc, j0 + 1] - z[jc, j0 - 1]) / (2 * DX_M)))
    entry = drag_table(float(b["pft"][jc, j0]), float(b["pfv"][jc, j0]), float(slope))

    # ---- report
    table = []
    for label, a_name, p_name in PAIRS:
        am, pm = ava[a_name]["metrics"], pf[p_name]["metrics"]
        row = {"case": label, "avaframe_run": a_name, "pillarflow_run": p_name}
        for key in ("runout_m", "affected_area_m2", "max_speed_m_s"):
            row[f"avaframe_{key}"] = am[key]
            row[f"pillarflow_{key}"] = pm[key]
            row[f"rel_diff_{key}"] = rel_diff(pm[key], am[key])
        row["avaframe_wall_s"] = ava[a_name]["wall_s"]
        row["avaframe_computation_s"] = ava[a_name].get("computation_s")
        row["avaframe_process_cpu_s"] = ava[a_name]["process_cpu_s"]
        row["pillarflow_solver_wall_s"] = pf[p_name]["summary"]["wall_s"]
        row["pillarflow_process_wall_s"] = pf[p_name]["process_wall_s"]
        row["pillarflow_process_cpu_s"] = pf[p_name]["process_cpu_s"]
        row["speedup_process_wall"] = (ava[a_name]["process_wall_s"]
                                       / pf[p_name]["process_wall_s"])
        table.append(row)
    if "hs_bare_2.5m" in ava and "HS_2.5m" in study:
        am, pm = ava["hs_bare_2.5m"]["metrics"], study["HS_2.5m"]
        table.append({"case": "hockey stick, bare, 2.5 m cells (AvaFrame's terrain 1.25 m "
                              "up-slope, see the docs)", "avaframe_run": "hs_bare_2.5m",
                      "pillarflow_run": "grid study HS_2.5m",
                      **{f"{who}_{k}": src[k] for k in ("runout_m", "affected_area_m2",
                                                          "max_speed_m_s")
                         for who, src in (("avaframe", am), ("pillarflow", pm))},
                      **{f"rel_diff_{k}": rel_diff(pm[k], am[k])
                         for k in ("runout_m", "affected_area_m2", "max_speed_m_s")},
                      "avaframe_wall_s": ava["hs_bare_2.5m"]["wall_s"],
                      "avaframe_computation_s": ava["hs_bare_2.5m"].get("computation_s"),
                      "avaframe_process_cpu_s": ava["hs_bare_2.5m"]["process_cpu_s"],
                      "pillarflow_solver_wall_s": pm["solver_wall_s"],
                      "pillarflow_process_wall_s": pm["call_wall_s"],
                      "pillarflow_process_cpu_s": pm["call_cpu_s"],
                      "speedup_process_wall": float("nan")})
    doc = {
        "machine": {"cpus": os.cpu_count(), "loadavg_start": load0, "loadavg_end": load1,
                    "uname": " ".join(os.uname())},
        "parameters": {"mu": MU, "xi_m_s2": XI_M_S2, "flow_density_kg_m3": RHO_KG_M3,
                       "release_thickness_m": H0_M, "cell_size_m": DX_M,
                       "pressure_limit_kPa": PRESSURE_LIMIT_KPA, "cResH": CRESH,
                       "forest_stems_per_ha": FOREST_STEMS_PER_HA,
                       "tree_diameter_m": FOREST_D_M, "release_box_m": RELEASE_BOX_M,
                       "forest_box_m": FOREST_BOX_M, "topography": TOPO, "t_end_s": T_END_S},
        "avaframe": ava,
        "pillarflow": {k: {"metrics": v["metrics"], "summary": v["summary"],
                           "process_wall_s": v["process_wall_s"],
                           "process_cpu_s": v["process_cpu_s"], "command": v["command"]}
                       for k, v in pf.items()},
        "comparison": table, "forest_entry_drag": entry, "stored": args.stored,
        "pillarflow_order": order,
        "pillarflow_grid_study": study,
        "timing_hs_bare": timing, "pillarflow_source": pillarflow_source(),
        "dem_formula_max_abs_diff_m": dem_check,
    }
    if args.store and not args.stored:
        store_avaframe(ava, ava_rasters, STORED)
    if args.store:
        suffix = "" if order == 1 else f"_order{order}"  # order 1 keeps the original names
        IMG.mkdir(parents=True, exist_ok=True)
        g_ip, g_hs = pf["ip_bare"]["grid"], pf["hs_bare"]["grid"]
        draw_maps([("AvaFrame com1DFA, inclined plane, t = 20 s", ava_rasters["ip_bare"][0],
                    "pillarflow, inclined plane, t = 20 s", pf["ip_bare"]["ppr"], g_ip, False),
                   ("AvaFrame com1DFA, hockey stick, bare", ava_rasters["hs_bare"][0],
                    "pillarflow, hockey stick, bare", pf["hs_bare"]["ppr"], g_hs, False)],
                  IMG / f"avaframe_compare_bare{suffix}.png")
        draw_maps([("AvaFrame, forest: cResH drag only", ava_rasters["hs_forest_dragonly"][0],
                    "pillarflow, forest: cResH drag emulated",
                    pf["hs_forest_emulate_cresh"]["ppr"], g_hs, True),
                   ("AvaFrame, forest: default (cResH + detrainment, thresholds)",
                    ava_rasters["hs_forest_default"][0],
                    "pillarflow, forest: paper drag (β = 1.5, C_d = 3)",
                    pf["hs_forest_paper"]["ppr"], g_hs, True),
                   ("pillarflow, forest: avaframe preset", pf["hs_forest_avaframe_preset"]["ppr"],
                    "pillarflow, forest: mot-voellmy preset",
                    pf["hs_forest_mot_voellmy"]["ppr"], g_hs, True)],
                  IMG / f"avaframe_compare_forest{suffix}.png")
        (STORED / f"comparison{suffix}.json").write_text(json.dumps(doc, indent=1,
                                                                    default=float))
    if args.json:
        print(json.dumps(doc, default=float))
    else:
        print_table(doc)
    if tmp is not None:
        tmp.cleanup()
    return 0


def print_table(doc: dict) -> None:
    m = doc["machine"]
    print(f"machine: {m['cpus']} CPUs, load average {m['loadavg_start'][0]:.2f} at the start, "
          f"{m['loadavg_end'][0]:.2f} at the end")
    for r in doc["comparison"]:
        print(f"\n{r['case']}  (AvaFrame {r['avaframe_run']} vs pillarflow {r['pillarflow_run']})")
        for key, unit in (("runout_m", "m"), ("affected_area_m2", "m2"),
                          ("max_speed_m_s", "m/s")):
            print(f"  {key:18s} AvaFrame {r['avaframe_' + key]:10.1f}  pillarflow "
                  f"{r['pillarflow_' + key]:10.1f} {unit:4s} "
                  f"diff {100 * r['rel_diff_' + key]:+6.1f} %")
        print(f"  wall: AvaFrame com1DFAMain {r['avaframe_wall_s']:.2f} s (its computation "
              f"{r['avaframe_computation_s']} s, process CPU {r['avaframe_process_cpu_s']:.2f} s); "
              f"pillarflow CLI {r['pillarflow_process_wall_s']:.2f} s (solver "
              f"{r['pillarflow_solver_wall_s']:.2f} s, CPU {r['pillarflow_process_cpu_s']:.2f} s)")
    print("\nall pillarflow runs:")
    for k, v in doc["pillarflow"].items():
        mm = v["metrics"]
        print(f"  {k:28s} runout {mm['runout_m']:7.1f} m  area {mm['affected_area_m2']:9.0f} m2"
              f"  max speed {mm['max_speed_m_s']:5.1f} m/s  solver {v['summary']['wall_s']:.2f} s")
    print("all AvaFrame runs:")
    for k, v in doc["avaframe"].items():
        mm = v["metrics"]
        print(f"  {k:28s} runout {mm['runout_m']:7.1f} m  area {mm['affected_area_m2']:9.0f} m2"
              f"  max speed {mm['max_speed_m_s']:5.1f} m/s  wall {v['wall_s']:.2f} s")
    t, ava_hs = doc["timing_hs_bare"], doc["avaframe"].get("hs_bare", {})
    print(f"timing, hockey stick bare (best of {t['repeats']}): pillarflow run_case "
          f"{t['run_case_wall_s']:.2f} s wall / {t['run_case_cpu_s']:.2f} s CPU, run_terrain "
          f"{t['run_terrain_wall_s']:.3f} s wall / {t['run_terrain_cpu_s']:.3f} s CPU; AvaFrame "
          f"com1DFAMain {ava_hs.get('wall_s', float('nan')):.2f} s wall / "
          f"{ava_hs.get('cpu_s', float('nan')):.2f} s CPU")
    if ava_hs.get("cpu_s"):
        print(f"  AvaFrame / pillarflow CPU: com1DFAMain / run_case "
              f"{ava_hs['cpu_s'] / t['run_case_cpu_s']:.1f}x, com1DFAMain / run_terrain "
              f"{ava_hs['cpu_s'] / t['run_terrain_cpu_s']:.1f}x")
    print("pillarflow grid study (bare, API):")
    for k, v in doc["pillarflow_grid_study"].items():
        print(f"  {k:12s} runout {v['runout_m']:7.2f} m  area {v['affected_area_m2']:9.1f} m2"
              f"  max speed {v['max_speed_m_s']:6.2f} m/s  solver {v['solver_wall_s']:.2f} s"
              f" (call CPU {v['call_cpu_s']:.2f} s)")
    print(f"generated-topography formula vs AvaFrame's DEM: {doc['dem_formula_max_abs_diff_m']}")
    e = doc["forest_entry_drag"]
    print(f"\nforest drag / basal friction where the bare flow enters the forest (h = "
          f"{e['h_m']:.2f} m, u = {e['u_m_s']:.1f} m/s, θ = {e['theta_deg']:.1f}°):")
    for k, v in e["drag_over_basal"].items():
        print(f"  {k:28s} {v:6.3f}")


if __name__ == "__main__":
    sys.exit(main())
