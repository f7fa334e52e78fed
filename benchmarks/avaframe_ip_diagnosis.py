"""Why the inclined-plane footprint differs between pillarflow and AvaFrame (issue #13).

Diagnostics behind ``docs/terrain_avaframe.md`` ("The inclined plane: where the difference
comes from"), on the cases of ``benchmarks/avaframe_compare.py`` (same DEM, release, μ, ρ):

1. Release and mass: each model's released mass from its own t = 0 thickness field,
   m = ρ Σ h A_bed with A_bed = dx²/cos θ (h bed-normal in both).
2. An exact check, independent of both codes: in the Coulomb limit (ξ = 1e7 m/s², so the
   turbulent term g u²/ξ is < 0.1 % of the driving force) on a uniform plane, while all the
   material moves down-slope, internal (pressure) forces cancel and the mass centre moves as
   x_c(t) = x_c0 + ½ g (sin θ − μ cos θ) t² cos θ (horizontal; x_c0 = 72.5 m, the release's
   centre). AvaFrame at its default dt = 0.1 s and at dt = 0.01 s, pillarflow at order 1
   and 2.
3. The Voellmy case of the comparison (t = 20 s): AvaFrame at dt = 0.1 s and 0.01 s,
   pillarflow at order 1 and 2 (5 and 1.25 m); runout, area, peak speed; the same with a
   peak-thickness floor added to the 1 kPa criterion; the mass distribution along x at
   t = 20 s (centre, standard deviation, quantiles); AvaFrame with five times the particles.
4. AvaFrame's start-up in the Coulomb limit with ``viscOption = 0`` and ``sphOption = 2``,
   and the hockey stick at dt = 0.01 s.

Usage::

    nice -n 10 .venv/bin/python benchmarks/avaframe_ip_diagnosis.py [--avaframe-python PATH]
        [--out FILE.json]

About 1–2 min of CPU (nine short AvaFrame runs, eight pillarflow runs). Without AvaFrame it
says so on stderr and exits 0.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import avaframe_compare as ac  # noqa: E402  (same folder)

THETA = np.radians(30.0)
X_C0_M = 0.5 * (ac.RELEASE_BOX_M[0] + ac.RELEASE_BOX_M[1])
THICKNESS_FLOORS_M = (0.0, 0.01, 0.05, 0.1)
QUANTILES = (0.01, 0.05, 0.5, 0.95, 0.99)


def exact_mass_centre_x_m(t_s: float) -> float:
    """Horizontal mass-centre position of a Coulomb flow on the 30° plane [m]."""
    a = 9.81 * (np.sin(THETA) - ac.MU * np.cos(THETA))
    return X_C0_M + 0.5 * a * t_s**2 * np.cos(THETA)


def distribution(h: np.ndarray, grid) -> dict:
    """Mass distribution along x of a bed-normal thickness field h [m] (A_bed = dx²/cos θ)."""
    x = grid.x_centres_m()
    m = h.sum(axis=0)
    xc = float((m * x).sum() / m.sum())
    y = grid.y_centres_m()
    my = h.sum(axis=1)
    yc = float((my * y).sum() / my.sum())
    c = np.cumsum(m) / m.sum()
    return {"mass_kg": float(ac.RHO_KG_M3 * h.sum() * grid.cell_size_m**2 / np.cos(THETA)),
            "x_centre_m": xc, "sigma_x_m": float(np.sqrt((m * (x - xc) ** 2).sum() / m.sum())),
            "sigma_y_m": float(np.sqrt((my * (y - yc) ** 2).sum() / my.sum())),
            "h_max_m": float(h.max()),
            "x_quantiles_m": {f"{q:g}": float(np.interp(q, c, x)) for q in QUANTILES}}


def footprints(ppr, pfv, pft, grid) -> dict:
    """The comparison's footprint, and the same with peak thickness > a floor as well."""
    out = {}
    for floor in THICKNESS_FLOORS_M:
        m = ac.footprint(np.where(pft > floor, ppr, 0.0), pfv, grid)
        out[f"pft_gt_{floor:g}m"] = {k: m[k] for k in ("runout_m", "affected_area_m2")}
    out["max_speed_m_s"] = float(pfv.max())
    return out


def avaframe_case(python: Path, work: Path, name: str, xi: float, t_end: float,
                  dt: float, extra: dict | None = None, times_s: tuple = ()) -> dict:
    """One AvaFrame IP run; its footprint, its mass distribution at t_end and, at
    ``times_s``, the mass centre and the mass-weighted mean speed (FT, FV fields)."""
    xi0, t0 = ac.XI_M_S2, ac.T_END_S["IP"]
    ac.XI_M_S2, ac.T_END_S["IP"] = xi, t_end
    steps_s = sorted({0.0, *times_s, t_end})
    try:
        meta = ac.run_avaframe(python, work, name, "IP", False,
                               {"dt": dt, "resType": "ppr|pft|pfv|FT|FV",
                                "tSteps": "|".join(f"{t:g}" for t in steps_s),
                                **(extra or {})}, ac.DX_M)
    finally:
        ac.XI_M_S2, ac.T_END_S["IP"] = xi0, t0
    peak = Path(meta["peak_files"]["ppr"]).parent
    steps = peak / "timeSteps"
    h0, grid = ac.read_grid(sorted(steps.glob("*_FT_t0.00.asc"))[0])
    h1, _ = ac.read_grid(sorted(steps.glob(f"*_FT_t{t_end:.2f}.asc"))[0])
    series = []
    for t in times_s:
        h, _ = ac.read_grid(sorted(steps.glob(f"*_FT_t{t:.2f}.asc"))[0])
        u, _ = ac.read_grid(sorted(steps.glob(f"*_FV_t{t:.2f}.asc"))[0])
        series.append({"t_s": t, "x_centre_m": distribution(h, grid)["x_centre_m"],
                       "mean_speed_m_s": float((h * u).sum() / h.sum())})
    ppr, _ = ac.read_grid(Path(meta["peak_files"]["ppr"]))
    pfv, _ = ac.read_grid(Path(meta["peak_files"]["pfv"]))
    pft, _ = ac.read_grid(Path(meta["peak_files"]["pft"]))
    return {"model": "AvaFrame com1DFA", "dt_s": dt, "xi_m_s2": xi, "t_s": t_end,
            "particles": meta.get("particles"), "cpu_s": meta.get("cpu_s"),
            "released_mass_kg_t0_field": distribution(h0, grid)["mass_kg"],
            "released_mass_kg_log": meta.get("released_mass_kg"),
            "settings": extra or {}, "series": series,
            "at_t": distribution(h1, grid), "footprint": footprints(ppr, pfv, pft, grid)}


def pillarflow_case(xi: float, t_end: float, order: int, dx: float) -> dict:
    from pillarflow.terrain import run_terrain
    from pillarflow.terrain.rasters import Grid
    from pillarflow.transient.friction import VoellmyFriction

    t = ac.TOPO["IP"]
    grid = Grid(nrows=int(round((t["yEnd"] + ac.DX_M) / dx)),
                ncols=int(round((t["xEnd"] + ac.DX_M) / dx)), cell_size_m=dx,
                x_west_m=-0.5 * ac.DX_M, y_north_m=t["yEnd"] + 0.5 * ac.DX_M)
    xx, _ = np.meshgrid(grid.x_centres_m(), grid.y_centres_m())
    rel = np.where(ac.box_mask(grid, ac.RELEASE_BOX_M), ac.H0_M, 0.0)
    res = run_terrain(ac.generated_elevation("IP", xx), dx, rel,
                      friction=VoellmyFriction(mu_coulomb=ac.MU, xi_m_s2=xi),
                      density_kg_m3=ac.RHO_KG_M3, t_end_s=t_end, progress=False,
                      snapshot_every_s=None, order=order)
    return {"model": "pillarflow", "order": order, "dx_m": dx, "xi_m_s2": xi, "t_s": t_end,
            "released_mass_kg_t0_field": distribution(rel, grid)["mass_kg"],
            "at_t": distribution(res.final_thickness_m, grid),
            "footprint": footprints(res.peak_pressure_kPa, res.peak_speed_m_s,
                                    res.peak_thickness_m, grid)}


def main(argv: list[str] | None = None) -> int:
    ac.use_one_core()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--avaframe-python", type=Path, default=ac.DEFAULT_AVAFRAME_PYTHON)
    ap.add_argument("--out", type=Path, default=None, help="write the results (JSON) here")
    args = ap.parse_args(argv)
    reason = ac.avaframe_available(args.avaframe_python)
    if reason is not None:
        print(f"avaframe_ip_diagnosis: skipped: {reason}", file=sys.stderr)
        return 0
    if args.out is not None and args.out.exists():
        print(f"avaframe_ip_diagnosis: --out = {str(args.out)!r} exists; remove it first",
              file=sys.stderr)
        return 2
    doc: dict = {"coulomb_limit_t10s": {"exact_x_centre_m": exact_mass_centre_x_m(10.0),
                                        "runs": {}},
                 "voellmy_t20s": {"runs": {}}}
    with tempfile.TemporaryDirectory(prefix="avaframe_ip_diag_") as tmp:
        work = Path(tmp)
        for key, xi, t_end in (("coulomb_limit_t10s", 1e7, 10.0), ("voellmy_t20s", ac.XI_M_S2,
                                                                   20.0)):
            runs = doc[key]["runs"]
            series = (1.0, 2.0, 5.0) if xi > 1e6 else ()
            for dt in (0.1, 0.01):
                name = f"{key}_dt{dt:g}"
                print(f"AvaFrame {name} ...", file=sys.stderr, flush=True)
                runs[f"avaframe_dt{dt:g}s"] = avaframe_case(args.avaframe_python, work, name,
                                                            xi, t_end, dt, times_s=series)
            for order in (1, 2):
                for dx in (5.0, 1.25):
                    print(f"pillarflow {key} order {order} {dx} m ...", file=sys.stderr,
                          flush=True)
                    runs[f"pillarflow_o{order}_{dx:g}m"] = pillarflow_case(xi, t_end, order, dx)
        # AvaFrame variants: the start-up lag without artificial viscosity and with the
        # other SPH gradient (Coulomb limit, to t = 2 s); five times the particles (Voellmy)
        lag = doc["coulomb_limit_t10s"]["variants_t2s"] = {}
        for tag, extra in (("viscOption0", {"viscOption": 0}), ("sphOption2", {"sphOption": 2})):
            print(f"AvaFrame coulomb {tag} ...", file=sys.stderr, flush=True)
            lag[tag] = avaframe_case(args.avaframe_python, work, f"lag_{tag}", 1e7, 2.0, 0.1,
                                     extra, times_s=(1.0,))["series"]
        print("AvaFrame voellmy deltaTh 0.05 ...", file=sys.stderr, flush=True)
        doc["voellmy_t20s"]["runs"]["avaframe_dt0.1s_deltaTh0.05"] = avaframe_case(
            args.avaframe_python, work, "voellmy_dth", ac.XI_M_S2, 20.0, 0.1,
            {"deltaTh": 0.05})
        # the hockey stick (it stops) at dt = 0.01 s: how much the time step moves it
        print("AvaFrame HS bare dt 0.01 ...", file=sys.stderr, flush=True)
        meta = ac.run_avaframe(args.avaframe_python, work, "hs_bare_dt001", "HS", False,
                               {"dt": 0.01}, ac.DX_M)
        ppr, grid = ac.read_grid(Path(meta["peak_files"]["ppr"]))
        pfv, _ = ac.read_grid(Path(meta["peak_files"]["pfv"]))
        doc["hs_bare_avaframe_dt0.01s"] = {**ac.footprint(ppr, pfv, grid),
                                           "t_stop_s": meta.get("t_stop_s"),
                                           "cpu_s": meta.get("cpu_s")}
    text = json.dumps(doc, indent=1, default=float)
    if args.out is not None:
        args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
