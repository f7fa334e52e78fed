"""Public entry point of the terrain solver: :func:`run_terrain`.

Depth-averaged granular flow (avalanche) over a terrain raster, bed-normal thickness,
conservative finite volumes in the horizontal projection with HLL fluxes, implicit friction
and forest drag, exact rest below the yield stress, stop when the kinetic energy falls below
a fraction of its peak or at ``t_end_s``. Equations, metric terms, sources:
``docs/terrain.md`` ("Equations and numerics") and :mod:`pillarflow.terrain.kernel_numba`.

The time loop here is deliberately small (advance in compiled chunks, then record, snapshot,
checkpoint, report progress) so that it can be handed to the run controller of issue #12.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .._validate import check_range, scalar
from ..errors import ParameterError
from .forest import Breakage, Detrainment, ForestDrag
from .result import TerrainResult
from .scenario import build_scenario, fingerprint

_STOP = {1: "kinetic_energy", 2: "t_end", 3: "empty"}
_CHUNK_STEPS = 2048
MAX_SNAPSHOTS = 100_000
"""Most snapshots (and checkpoints) of one run, t_end / interval: each is a raster kept in
memory and ends a chunk of steps (an interval of 1e-9 s ran for ever)."""


def _progress_fn(progress) -> Callable[[float, float, float], None] | None:
    if progress is None or progress is False:
        return None
    if callable(progress):
        return progress
    last = [0.0]

    def to_stderr(t_s: float, t_end_s: float, ke_ratio: float) -> None:
        now = time.perf_counter()
        if now - last[0] >= 1.0 or t_s >= t_end_s:
            last[0] = now
            sys.stderr.write(f"terrain: t = {t_s:7.2f} s of {t_end_s:g} s, kinetic energy "
                             f"{100 * ke_ratio:5.1f} % of its peak\n")
            sys.stderr.flush()
    return to_stderr


def _next_time(interval: float, t_s: float) -> float:
    """The first time of the schedule 1, 2, 3, ... × ``interval`` after ``t_s``, summed the
    way the time loop sums it (so a fresh and a resumed schedule agree bitwise)."""
    nxt = interval
    while nxt <= t_s:
        nxt += interval
    return nxt


def run_terrain(
    elevation_m: np.ndarray,
    cell_size_m: float,
    release_thickness_m: np.ndarray,
    *,
    friction: object,
    forest_nd_per_m: np.ndarray | float | None = None,
    forest_stems_per_m2: np.ndarray | float | None = None,
    tree_diameter_m: np.ndarray | float | None = None,
    drag: str | ForestDrag = "paper",
    density_kg_m3: float = 200.0,
    t_end_s: float = 400.0,
    ke_stop_fraction: float = 0.01,
    breakage: Breakage | None = None,
    detrainment: Detrainment | None = None,
    mu_raster: np.ndarray | None = None,
    xi_raster: np.ndarray | None = None,
    order: int = 1,
    progress: bool | Callable[[float, float, float], None] | None = None,
    checkpoint_path: str | Path | None = None,
    resume: bool = False,
    snapshot_every_s: float | None = 10.0,
    checkpoint_every_s: float | None = None,
    cfl: float = 0.45,
    h_dry_m: float = 1e-6,
    arrival_thickness_m: float = 0.01,
    g_m_s2: float = 9.81,
    curvature: str = "full",
    earth_pressure_coefficient: float = 1.0,
) -> TerrainResult:
    """Run a granular flow (avalanche) over a terrain raster.

    Parameters
    ----------
    elevation_m : array (ny, nx)
        Terrain z [m], row 0 = north (ESRI ASCII order), finite everywhere.
    cell_size_m : float
        Cell size dx = dy [m].
    release_thickness_m : array (ny, nx)
        Released thickness h0 [m], measured normal to the bed (0 or NaN: no release).
    friction : friction law or str
        A law of the friction-law registry (``pillarflow.laws.make_law``) or of
        :mod:`pillarflow.transient.friction` (``make_friction``); or the name of a flow
        preset (``snow``: Voellmy μ = 0.155, ξ = 4000 m/s²; ``snow_salm``; ``glass_beads``,
        see :mod:`pillarflow.terrain.presets`) or of a registered law (its defaults).
    forest_nd_per_m : array or float, optional
        Stem density × trunk diameter n D per unit map area [1/m] (NaN = no forest).
    forest_stems_per_m2, tree_diameter_m : array or float, optional
        Stems per m² of map and trunk diameter [m] instead of n D (the diameter is also
        needed by ``breakage``).
    drag : str or ForestDrag
        Forest-drag coefficients: ``paper`` (β = 1.5, C_d = 3), ``mot-voellmy``,
        ``avaframe`` or a :class:`~pillarflow.terrain.forest.ForestDrag`.
    density_kg_m3 : float
        Flow density ρ [kg/m³] (pressures, energies, breakage, detrainment).
    t_end_s : float
        Largest simulated time [s].
    ke_stop_fraction : float
        Stop when the kinetic energy falls below this fraction of its peak (0: never).
    breakage, detrainment : optional
        :class:`~pillarflow.terrain.forest.Breakage`,
        :class:`~pillarflow.terrain.forest.Detrainment` (off by default).
    mu_raster, xi_raster : array (ny, nx), optional
        Per-cell Voellmy μ [-] and ξ [m/s²] (RAMMS-style); NaN cells take the law's value.
        Only with a Voellmy or Coulomb law.
    order : int
        1: first order (forward Euler, piecewise-constant states); 2: MUSCL (minmod on H,
        u_x, u_y) with SSP-RK2 (Heun), about 3 times the cost of order 1 on field cases.
    progress : bool or callable, optional
        True: a line on stderr about once a second; a callable gets
        ``(t_s, t_end_s, ke_over_peak)`` after each chunk of steps.
    checkpoint_path : path, optional
        Where to save the state (atomically) every ``checkpoint_every_s`` of simulated time
        (default: ``snapshot_every_s`` or 10 s).
    resume : bool
        Continue from ``checkpoint_path`` if it exists (it must be of the same case). The
        resumed run gives the same result as an uninterrupted one, bitwise.
    snapshot_every_s : float or None
        Interval of the h and |u| snapshots [s] (None: none; the final state is kept).
    cfl : float
        Courant number (≤ 0.5, the first-order 2-D positivity limit).
    h_dry_m : float
        Thickness below which a cell is dry [m] (H = h/cosθ is compared with it).
    arrival_thickness_m : float
        h [m] above which a cell counts as reached (``travel_time_s``).
    g_m_s2 : float
        Gravity [m/s²].
    curvature : {"full", "none"}
        ``full``: the bed-normal stress includes the centripetal part ρ h c u·(∇∇z)·u
        (friction rises in concave gullies, falls on convex crests, the layer leaves the bed
        where the normal stress would be negative); ``none``: the hydrostatic ρ g h cos θ
        only, as in codes without curvature (``docs/terrain.md``, "Curvature").
    earth_pressure_coefficient : float
        K of the depth-averaged pressure K ½ ρ g cos θ h² (1: hydrostatic, isotropic; 0:
        no pressure gradient, as some codes run; 0 ≤ K ≤ 10). The time step stays that of
        K = 1 when K < 1.

    Returns
    -------
    TerrainResult
    """
    if isinstance(order, bool) or order not in (1, 2):
        raise ParameterError(f"order = {order!r}; valid choices: 1, 2")
    t_end = float(check_range("t_end_s", scalar("t_end_s", t_end_s), 0.0))
    ke_frac = float(check_range("ke_stop_fraction", scalar("ke_stop_fraction",
                                                           ke_stop_fraction), 0.0, 1.0,
                                low_inclusive=True))
    snap_dt = None
    if snapshot_every_s is not None:
        snap_dt = float(check_range("snapshot_every_s", scalar("snapshot_every_s",
                                                               snapshot_every_s), 0.0))
    ck_dt = checkpoint_every_s if checkpoint_every_s is not None else (snap_dt or 10.0)
    ck_dt = float(check_range("checkpoint_every_s", scalar("checkpoint_every_s", ck_dt), 0.0))
    for name, dt in (("snapshot_every_s", snap_dt), ("checkpoint_every_s", ck_dt)):
        if dt is not None and t_end / dt > MAX_SNAPSHOTS:  # each one ends a chunk of steps
            raise ParameterError(f"{name} = {dt!r} gives {t_end / dt:.3g} stops over t_end_s "
                                 f"= {t_end!r}; at most {MAX_SNAPSHOTS:g}: valid range: "
                                 f"{name} >= {t_end / MAX_SNAPSHOTS:g}")
    sc = build_scenario(
        elevation_m, cell_size_m, release_thickness_m, friction=friction,
        forest_nd_per_m=forest_nd_per_m, forest_stems_per_m2=forest_stems_per_m2,
        tree_diameter_m=tree_diameter_m, drag=drag, density_kg_m3=density_kg_m3,
        breakage=breakage, detrainment=detrainment, mu_raster=mu_raster, xi_raster=xi_raster,
        g_m_s2=g_m_s2, h_dry_m=h_dry_m, cfl=cfl, arrival_thickness_m=arrival_thickness_m,
        order=order, curvature=curvature, earth_pressure_coefficient=earth_pressure_coefficient)
    dx = sc.geo.dx
    ke_scale = 0.5 * sc.density_kg_m3 * dx * dx
    e_start = total_energy_J(sc)
    z_top = release_top_m(sc)
    report = _progress_fn(progress)
    fprint = fingerprint(sc, (t_end, ke_frac, snap_dt, ck_dt, order))

    rec_parts = [np.array([[0.0], [0.0], [0.0], [0.0], [0.0]])]
    snaps_t: list[float] = []
    snaps_h: list[np.ndarray] = []
    snaps_s: list[np.ndarray] = []
    n_steps = 0
    code = 0
    ck_path = None if checkpoint_path is None else Path(checkpoint_path)
    if resume and ck_path is None:
        raise ParameterError("resume = True needs checkpoint_path")
    schedule: dict[str, float] = {}
    if resume and ck_path.exists():
        extra = sc.load(ck_path, fprint)
        rec_parts = [extra["records"]]
        n_steps = int(extra["n_steps"])
        code = int(extra["code"])
        snaps_t = list(extra["snap_t"])
        snaps_h = list(extra["snap_h"])
        snaps_s = list(extra["snap_s"])
        # the next snapshot and checkpoint times as the killed run had them: a chunk ends
        # past its target, so recomputing them from the last snapshot's time shifts every
        # later snapshot (issue 22)
        schedule = {k: float(extra[k]) for k in ("next_snap", "next_ck") if k in extra}

    def take_snapshot() -> None:
        snaps_t.append(sc.time_s)
        snaps_h.append(sc.thickness_m().astype(np.float32))
        snaps_s.append(sc.speed_m_s().astype(np.float32))

    if snap_dt is not None and not snaps_t:
        take_snapshot()
    next_snap = _next_time(snap_dt, sc.time_s) if snap_dt is not None else math.inf
    next_ck = _next_time(ck_dt, sc.time_s) if ck_path is not None else math.inf
    next_snap = schedule.get("next_snap", next_snap)
    next_ck = schedule.get("next_ck", next_ck)

    # load (or compile) the kernel for these argument types before the clock starts
    c0 = time.perf_counter()
    sc.advance(0.0, t_end, ke_frac, 0)
    compile_s = time.perf_counter() - c0
    wall0 = time.perf_counter()
    while code == 0:
        target = min(next_snap, next_ck, t_end)
        n, code, rec = sc.advance(target, t_end, ke_frac, _CHUNK_STEPS)
        n_steps += n
        rec_parts.append(rec)
        t = sc.time_s
        if snap_dt is not None and (t >= next_snap or code != 0):
            take_snapshot()
            while next_snap <= t:
                next_snap += snap_dt
        if ck_path is not None and (t >= next_ck or code != 0):
            while next_ck <= t:
                next_ck += ck_dt
            recs = np.concatenate(rec_parts, axis=1)
            sc.save(ck_path, {
                "fingerprint": fprint, "records": recs, "n_steps": np.array(n_steps),
                "code": np.array(code), "snap_t": np.array(snaps_t),
                "snap_h": np.array(snaps_h, dtype=np.float32).reshape(-1, *sc.H.shape),
                "snap_s": np.array(snaps_s, dtype=np.float32).reshape(-1, *sc.H.shape),
                "next_snap": np.array(next_snap), "next_ck": np.array(next_ck)})
        if report is not None:
            peak = sc.acc[2]
            report(t, t_end, float(rec[1, -1] / peak) if (peak > 0 and n) else 0.0)
    wall = time.perf_counter() - wall0

    recs = np.concatenate(rec_parts, axis=1)
    v_grid = sc.volume_m3()
    v_out = float(sc.acc[5])
    v_det = float(sc.acc[6])
    v0 = sc.released_volume_m3
    smax = sc.smax.copy()
    cell_updates = int(sc.acc[7])
    # the time series' volume: released − out − detrained (the grid sum is checked at the end)
    vol = v0 - recs[2] - recs[3]
    return TerrainResult(
        cell_size_m=dx, density_kg_m3=sc.density_kg_m3,
        peak_thickness_m=sc.hmax.copy(), peak_speed_m_s=smax,
        peak_pressure_kPa=sc.density_kg_m3 * smax * smax / 1000.0,
        travel_time_s=sc.tarr.copy(), final_thickness_m=sc.thickness_m(),
        final_speed_m_s=sc.speed_m_s(), time_s=recs[0].copy(),
        kinetic_energy_J=recs[1] * ke_scale, volume_m3=vol, volume_out_m3=recs[2].copy(),
        volume_detrained_m3=recs[3].copy(), energy_forest_J=float(sc.acc[4]) * sc.density_kg_m3,
        energy_bed_J=float(sc.acc[3]) * sc.density_kg_m3,
        broken_stems_mask=sc.broken.copy(), detrained_thickness_m=sc.detr.copy(),
        released_volume_m3=v0,
        mass_balance_rel_error=abs(v_grid + v_out + v_det - v0) / v0,
        t_stop_s=sc.time_s, stop_reason=_STOP.get(code, "t_end"), n_steps=n_steps,
        cell_updates=cell_updates, wall_s=wall,
        cell_updates_per_s=cell_updates / wall if wall > 0 else 0.0,
        snapshot_time_s=np.array(snaps_t),
        snapshot_thickness_m=np.array(snaps_h, dtype=np.float32).reshape(-1, *sc.H.shape),
        snapshot_speed_m_s=np.array(snaps_s, dtype=np.float32).reshape(-1, *sc.H.shape),
        elevation_m=sc.geo.z, cos_theta=sc.geo.cos, compile_s=compile_s,
        parameters={"friction": sc.law.name, "law_params": sc.law.params.tolist(),
                    "drag": sc.drag.name, "beta": sc.drag.beta, "cd": sc.drag.cd,
                    "h_cap_m": sc.drag.h_cap_m, "density_kg_m3": sc.density_kg_m3,
                    "t_end_s": t_end, "ke_stop_fraction": ke_frac, "cfl": sc.cfl,
                    "h_dry_m": sc.h_dry_m, "g_m_s2": sc.g_m_s2, "order": order,
                    "curvature": sc.curvature,
                    "earth_pressure_coefficient": sc.earth_pressure_coefficient,
                    "energy_total_J": [e_start, total_energy_J(sc)],
                    "release_top_elevation_m": z_top})


def total_energy_J(sc) -> float:
    """Total energy of a scenario's state [J]: kinetic plus potential,

    .. math:: E = \\rho\\,\\Delta x^2 \\sum_{cells} \\big(\\tfrac12 H |u|^2 + g H z
              + \\tfrac12 K g \\cos^2\\theta\\, H^2\\big)

    (H = h/cos θ the volume per map area, |u| the tangent speed, z the bed; the last term is
    the potential energy of the layer above its bed, ½ g h² per map area, times the
    earth-pressure coefficient K: the energy the pressure work draws on; ``docs/terrain.md``,
    "Curvature"). The density is the run's ``density_kg_m3`` (default 200 kg/m³).
    """
    g = sc.g_m_s2
    H = sc.H
    c = sc.geo.cos
    s = sc.speed_m_s()
    e = (0.5 * H * s * s + g * H * sc.geo.z
         + 0.5 * sc.earth_pressure_coefficient * g * (c * H) ** 2)
    return float(sc.density_kg_m3 * sc.geo.dx ** 2 * np.sum(e))


def release_top_m(sc) -> float:
    """Highest released surface z + h0/cos θ [m] (the top of the release, vertically) of a
    scenario at its start: the reference of the frictionless bound √(2 g (z_top − z))."""
    wet = sc.H > sc.h_dry_m
    return float(np.max((sc.geo.z + sc.H)[wet]))
