"""The paper's experiment run virtually: reservoir, gate, rough plane, forest, scale.

Setup (arXiv:2303.01617, Sec. II): a plane L = 0.50 m long and W = 0.37 m wide inclined by
θ; a reservoir of grains at the top opens through a gate of aperture H; a forest of pillars
of density χ (here on the part of the plane given by ``forest_x_m``, default all of it); a
scale at the foot records the mass M(t) that has left the plane.

Discharge law of the gate (:class:`BeverlooDischarge`): a Beverloo-type law for a slot
(Beverloo, Leniger & van de Velde, Chem. Eng. Sci. 15, 260 (1961); slot form e.g.
Mankoc et al., Granular Matter 9, 407 (2007)), mass flux per unit width

.. math:: q = C\\,\\rho\\sqrt{g}\\,(H - k d)^{3/2},

independent of the filling height because the pressure at the outlet saturates (Janssen
effect; the paper cites Bertho et al. 2003 for its ≈ constant discharge), so q is constant
while mass remains. C is a calibration constant (default 0.35 gives ≈ 0.2 kg/s for
H = 5.5 mm, the order of the paper's plateaus); k ≈ 1.5. The grains enter the plane as a
layer of thickness ``H`` (or the prescribed thickness) carrying the flux q.
Alternatively :class:`PrescribedInflow` sets the inflow thickness and velocity directly
(the velocity defaults to the steady model's U at that thickness).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import xarray as xr

from ..._limits import check_forest_range, check_lab_request, lab_range
from ..._validate import check_range, scalar
from ...errors import ConvergenceError, ParameterError, PillarflowError
from ...params import PAPER, PER_CM2, ModelParams
from ...physics import froude_number
from ...steady import solve_steady
from ..boundaries import BC, Boundaries
from ..friction import FrictionName, make_friction
from ..grid import Grid
from ..output import ScaleNoise
from ..solver import SchemeOptions, Solver
from ..sources import ForestField
from ..state import State


@dataclass(frozen=True, slots=True, kw_only=True)
class BeverlooDischarge:
    """q = C ρ √g (H − k d)^{3/2} per unit width [kg m⁻¹ s⁻¹] (0 when H ≤ k d)."""

    coefficient: float = 0.35
    k: float = 1.5

    def __post_init__(self) -> None:
        lab_range("discharge_coefficient", self.coefficient)
        check_range("discharge_k", scalar("k", self.k), 0.0, low_inclusive=True)

    def mass_flux_per_width_kg_m_s(self, gate_m: float, *, rho_kg_m3: float, g_m_s2: float,
                                   grain_diameter_m: float) -> float:
        eff = gate_m - self.k * grain_diameter_m
        if eff <= 0:
            return 0.0
        return self.coefficient * rho_kg_m3 * math.sqrt(g_m_s2) * eff**1.5


@dataclass(frozen=True, slots=True, kw_only=True)
class PrescribedInflow:
    """Inflow of thickness ``thickness_m`` and velocity ``velocity_m_s`` (default: the
    steady model's U at that thickness, slope and the forest density at the inlet)."""

    thickness_m: float
    velocity_m_s: float | None = None

    def __post_init__(self) -> None:
        lab_range("inflow_thickness_m", self.thickness_m)
        if self.velocity_m_s is not None:
            lab_range("inflow_velocity_m_s", self.velocity_m_s)


@dataclass(frozen=True, slots=True, kw_only=True)
class LabConfig:
    """Everything that defines a virtual lab run (SI inside, lab units at the boundary).

    ``t_end_s = None`` runs until the reservoir has been empty for ``tail_s`` seconds.
    ``ny = None`` in 2D picks square-ish cells.
    """

    theta_deg: float
    chi_per_cm2: float = 0.0
    gate_mm: float = 5.5
    reservoir_kg: float = 5.0
    t_end_s: float | None = None
    tail_s: float = 5.0
    dims: int = 1
    nx: int = 100
    ny: int | None = None
    friction: str = "mu_i"
    order: int = 2
    limiter: str = "minmod"
    cfl: float = 0.4
    forest_x_m: tuple[float, float] | None = None
    discharge: BeverlooDischarge = field(default_factory=BeverlooDischarge)
    inflow: PrescribedInflow | None = None
    sample_hz: float = 50.0
    snapshot_every_s: float = 1.0
    probe_halfwidth_m: float = 0.025
    run_id: str = "virtual"
    params: ModelParams = PAPER

    def __post_init__(self) -> None:
        check_range("theta_deg", scalar("theta_deg", self.theta_deg), 0.0, 90.0)
        check_range("chi_per_cm2", scalar("chi_per_cm2", self.chi_per_cm2), 0.0,
                    1.0 / (PER_CM2 * self.params.drag.pillar_diameter_m**2), low_inclusive=True)
        for name in ("gate_mm", "reservoir_kg", "tail_s", "sample_hz", "snapshot_every_s"):
            lab_range(name, getattr(self, name))
        if self.t_end_s is not None:
            lab_range("t_end_s", self.t_end_s)
        check_forest_range(self.forest_x_m, self.params.setup.length_m)
        FrictionName.parse(self.friction)
        if self.dims not in (1, 2):
            raise ParameterError(f"dims = {self.dims!r}; valid choices: 1, 2")
        if self.nx < 4:
            raise ParameterError(f"nx = {self.nx!r} must be >= 4")
        check_lab_request(self)  # memory and work estimated before the run

    @property
    def theta_rad(self) -> float:
        return math.radians(self.theta_deg)

    def to_attrs(self) -> dict[str, Any]:
        """Flat description for file metadata and checkpoint matching."""
        d = {k: v for k, v in asdict(self).items() if k not in ("params", "discharge",
                                                                   "inflow")}
        d["forest_x_m"] = "all" if self.forest_x_m is None else list(self.forest_x_m)
        d["discharge"] = asdict(self.discharge)
        d["inflow"] = None if self.inflow is None else asdict(self.inflow)
        d["params"] = self.params.to_dict()
        return d


@dataclass(frozen=True, slots=True)
class LabRun:
    """Result of :func:`run_lab`: the Dataset and the summary (JSON-ready numbers)."""

    dataset: xr.Dataset
    summary: dict[str, Any]
    config: LabConfig


def _inflow(cfg: LabConfig, rho: float) -> tuple[float, float]:
    """(volume flux per unit width [m²/s], inflow thickness [m])."""
    p = cfg.params
    if cfg.inflow is not None:
        h_in = cfg.inflow.thickness_m
        u_in = cfg.inflow.velocity_m_s
        if u_in is None:
            chi_in = cfg.chi_per_cm2 * PER_CM2 if (
                cfg.forest_x_m is None or cfg.forest_x_m[0] <= 0.0) else 0.0
            u_in = float(solve_steady(cfg.theta_rad, h_in, chi_in, params=p).U_m_s)
            if not math.isfinite(u_in):
                raise ParameterError("the steady model has no finite U at the prescribed "
                                     "inflow; give inflow velocity_m_s")
        return h_in * u_in, h_in
    gate_m = cfg.gate_mm * 1e-3
    q_mass = cfg.discharge.mass_flux_per_width_kg_m_s(
        gate_m, rho_kg_m3=rho, g_m_s2=p.setup.g_m_s2, grain_diameter_m=p.grains.diameter_m)
    return q_mass / rho, gate_m


def build_solver(cfg: LabConfig) -> Solver:
    """The solver of the lab chute (inflow at the gate, outflow at the foot, side walls)."""
    p = cfg.params
    length, width = p.setup.length_m, p.setup.width_m
    if cfg.dims == 1:
        grid = Grid(nx=cfg.nx, ny=1, length_m=length, width_m=width, dims=1)
    else:
        ny = cfg.ny if cfg.ny is not None else max(4, round(cfg.nx * width / length))
        grid = Grid(nx=cfg.nx, ny=int(ny), length_m=length, width_m=width, dims=2)
    forest = ForestField.from_per_cm2(grid, cfg.chi_per_cm2, p.drag.pillar_diameter_m,
                                      x_range_m=cfg.forest_x_m)
    return Solver(grid, theta_rad=cfg.theta_rad, friction=make_friction(cfg.friction, p),
                  params=p, forest=forest,
                  boundaries=Boundaries(x_lo=BC.INFLOW, x_hi=BC.OUTFLOW, y_lo=BC.WALL,
                                        y_hi=BC.WALL),
                  scheme=SchemeOptions(order=cfg.order, limiter=cfg.limiter, cfl=cfg.cfl))


def _probe_mask(grid: Grid, halfwidth_m: float) -> np.ndarray:
    """Cells of the thickness probe: |x − L/2| ≤ halfwidth (the paper's ≈ 5 cm laser
    sheet at mid-plane), and in 2D the central half of the width (away from the walls)."""
    mx = np.abs(grid.x_m - grid.length_m / 2) <= max(halfwidth_m, grid.dx / 2)
    my = np.ones(grid.ny, bool) if grid.dims == 1 else (
        np.abs(grid.y_m - grid.width_m / 2) <= grid.width_m / 4)
    return my[:, None] & mx[None, :]


class _Recorder:
    """Time series at the sampling rate and snapshots of the fields."""

    def __init__(self) -> None:
        self.series: dict[str, list[float]] = {k: [] for k in (
            "time_s", "scale_kg", "reservoir_kg", "plane_kg", "h_center_m",
            "inflow_kg_s")}
        self.snap_t: list[float] = []
        self.snap: dict[str, list[np.ndarray]] = {"h_m": [], "u_m_s": [], "v_m_s": []}

    def to_arrays(self) -> dict[str, np.ndarray]:
        out = {f"series_{k}": np.asarray(v, dtype=float) for k, v in self.series.items()}
        out["snap_time_s"] = np.asarray(self.snap_t, dtype=float)
        for k, v in self.snap.items():
            out[f"snap_{k}"] = np.asarray(v, dtype=float)
        return out

    @classmethod
    def from_arrays(cls, data: Any) -> _Recorder:
        r = cls()
        for k in r.series:
            r.series[k] = list(data[f"series_{k}"])
        r.snap_t = list(data["snap_time_s"])
        for k in r.snap:
            r.snap[k] = list(data[f"snap_{k}"])
        return r


def _save_checkpoint(path: Path, state: State, bookkeeping: dict[str, float],
                     rec: _Recorder, cfg_json: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, q=state.q, time_s=state.time_s, config=np.array(cfg_json),
                 **{f"book_{k}": v for k, v in bookkeeping.items()}, **rec.to_arrays())
    os.replace(tmp, path)


def run_lab(
    cfg: LabConfig,
    *,
    checkpoint_path: Path | str | None = None,
    checkpoint_every_s: float = 60.0,
    resume: bool = False,
    progress: TextIO | None = sys.stderr,
) -> LabRun:
    """Run the virtual experiment; returns the Dataset and the summary.

    Parameters
    ----------
    cfg : LabConfig
    checkpoint_path : path, optional
        Where to write the state every ``checkpoint_every_s`` seconds of wall time (an
        ``.npz``); with ``resume=True`` a run restarts from it if it exists and was written
        for the same configuration.
    progress : text stream or None
        Progress lines go here (default stderr).
    """
    solver = build_solver(cfg)
    grid = solver.grid
    p = cfg.params
    rho = p.grains.rho_bulk_kg_m3
    width = p.setup.width_m
    q_vol, h_in = _inflow(cfg, rho)
    q_total_kg_s = rho * q_vol * width
    t_empty = cfg.reservoir_kg / q_total_kg_s if q_total_kg_s > 0 else 0.0
    t_end = cfg.t_end_s if cfg.t_end_s is not None else t_empty + cfg.tail_s
    dt_sample = 1.0 / cfg.sample_hz
    probe = _probe_mask(grid, cfg.probe_halfwidth_m)
    cfg_json = json.dumps(cfg.to_attrs(), sort_keys=True, default=str)

    state = State.from_fields(grid, 0.0)
    book = {"reservoir_kg": float(cfg.reservoir_kg), "scale_kg": 0.0, "n_steps": 0.0,
            "k_sample": 0.0, "k_snap": 0.0, "wall_s": 0.0}
    rec = _Recorder()
    ckpt = Path(checkpoint_path) if checkpoint_path is not None else None
    if resume and ckpt is not None and ckpt.exists():
        with np.load(ckpt, allow_pickle=False) as data:
            if str(data["config"]) != cfg_json:
                raise ParameterError(f"checkpoint {str(ckpt)!r} was written for another "
                                     "configuration; remove it or drop --resume")
            state.q[...] = data["q"]
            state.time_s = float(data["time_s"])
            book = {k: float(data[f"book_{k}"]) for k in book}
            rec = _Recorder.from_arrays(data)
        if progress is not None:
            print(f"resumed from {ckpt} at t = {state.time_s:.3f} s", file=progress)

    empty_tol = 1e-12 * max(cfg.reservoir_kg, 1e-300)

    def record() -> None:
        plane = rho * state.volume_m3()
        if not (math.isfinite(plane) and math.isfinite(book["scale_kg"])):
            raise ConvergenceError(
                f"virtual lab run {cfg.run_id!r}: the solution became non-finite at "
                f"t = {state.time_s:.4g} s; valid range: a smaller cfl (now {cfg.cfl:g}) or "
                "order = 1")
        rec.series["time_s"].append(state.time_s)
        rec.series["scale_kg"].append(book["scale_kg"])
        rec.series["reservoir_kg"].append(book["reservoir_kg"])
        rec.series["plane_kg"].append(plane)
        rec.series["h_center_m"].append(float(np.mean(state.h_m[probe])))
        rec.series["inflow_kg_s"].append(q_total_kg_s if book["reservoir_kg"] > empty_tol
                                          else 0.0)

    def snapshot() -> None:
        u, v = state.velocity(solver.scheme.h_dry_m)
        rec.snap_t.append(state.time_s)
        rec.snap["h_m"].append(state.h_m.copy())
        rec.snap["u_m_s"].append(u)
        rec.snap["v_m_s"].append(v)

    if book["k_sample"] == 0:
        record()
        snapshot()
        book["k_sample"] = book["k_snap"] = 1.0
    wall0 = time.perf_counter() - book["wall_s"]
    last_ckpt = last_msg = time.perf_counter()
    while state.time_s < t_end * (1 - 1e-14):
        t_next = min(book["k_sample"] * dt_sample, t_end)
        while state.time_s < t_next * (1 - 1e-14):
            full = book["reservoir_kg"] > empty_tol and q_vol > 0
            dt = solver.stable_dt(state, inflow_h_m=h_in, inflow_q_m2_s=q_vol if full else 0)
            dt = min(dt, t_next - state.time_s)
            q_now = 0.0
            if full:
                q_now = min(q_vol, book["reservoir_kg"] / (rho * width * dt))
            v_in, v_out = solver.step(state, dt, inflow_q_m2_s=q_now, inflow_h_m=h_in)
            book["reservoir_kg"] -= rho * v_in
            book["scale_kg"] += rho * v_out
            book["n_steps"] += 1
        record()
        book["k_sample"] += 1
        if state.time_s >= book["k_snap"] * cfg.snapshot_every_s * (1 - 1e-12):
            snapshot()
            book["k_snap"] += 1
        now = time.perf_counter()
        if progress is not None and now - last_msg > 2.0:
            print(f"t = {state.time_s:8.3f} / {t_end:.3f} s   scale = {book['scale_kg']:.4f}"
                  f" kg   reservoir = {book['reservoir_kg']:.4f} kg", file=progress)
            last_msg = now
        if ckpt is not None and now - last_ckpt > checkpoint_every_s:
            book["wall_s"] = now - wall0
            _save_checkpoint(ckpt, state, book, rec, cfg_json)
            last_ckpt = now
    if state.time_s > rec.snap_t[-1]:
        snapshot()
    wall = time.perf_counter() - wall0
    book["wall_s"] = wall
    ds = _dataset(cfg, grid, rec, book, q_total_kg_s, h_in)
    summary = summarize(ds, cfg, wall_s=wall, n_steps=int(book["n_steps"]),
                        n_cells=grid.n_cells, stages=cfg.order)
    ds.attrs.update({f"summary_{k}": (v if v is not None else np.nan)
                     for k, v in summary.items() if isinstance(v, (int, float))})
    if ckpt is not None and ckpt.exists():
        ckpt.unlink()
    return LabRun(ds, summary, cfg)


def _dataset(cfg: LabConfig, grid: Grid, rec: _Recorder, book: dict[str, float],
             q_total_kg_s: float, h_in: float) -> xr.Dataset:
    s = {k: np.asarray(v, dtype=float) for k, v in rec.series.items()}
    budget = s["reservoir_kg"] + s["plane_kg"] + s["scale_kg"] - cfg.reservoir_kg
    ds = xr.Dataset(
        {
            "mass_kg": ("time_s", s["scale_kg"], {"long_name": "mass on the scale",
                                                  "units": "kg"}),
            "reservoir_kg": ("time_s", s["reservoir_kg"], {"units": "kg"}),
            "plane_kg": ("time_s", s["plane_kg"], {"units": "kg"}),
            "budget_error_kg": ("time_s", budget, {
                "long_name": "reservoir + plane + scale - initial mass", "units": "kg"}),
            "h_center_m": ("time_s", s["h_center_m"], {
                "long_name": "mean thickness at mid-plane (probe)", "units": "m"}),
            "inflow_kg_s": ("time_s", s["inflow_kg_s"], {"units": "kg/s"}),
            "h_m": (("snapshot_time_s", "y_m", "x_m"), np.asarray(rec.snap["h_m"]),
                    {"units": "m"}),
            "u_m_s": (("snapshot_time_s", "y_m", "x_m"), np.asarray(rec.snap["u_m_s"]),
                      {"units": "m/s"}),
            "v_m_s": (("snapshot_time_s", "y_m", "x_m"), np.asarray(rec.snap["v_m_s"]),
                      {"units": "m/s"}),
        },
        coords={"time_s": s["time_s"], "snapshot_time_s": np.asarray(rec.snap_t),
                "x_m": grid.x_m, "y_m": grid.y_m},
    )
    ds.attrs.update({
        "source": "virtual lab", "theta_deg": cfg.theta_deg, "chi_per_cm2": cfg.chi_per_cm2,
        "gate_mm": cfg.gate_mm, "run_id": cfg.run_id, "friction": cfg.friction,
        "dims": cfg.dims, "nx": grid.nx, "ny": grid.ny, "order": cfg.order,
        "reservoir_kg": cfg.reservoir_kg, "gate_flux_kg_s": q_total_kg_s,
        "inflow_thickness_m": h_in,
        "config_json": json.dumps(cfg.to_attrs(), sort_keys=True, default=str),
    })
    return ds


def plateau_window(time_s: np.ndarray, mass_kg: np.ndarray) -> tuple[float, float] | None:
    """The steady window of the scale record, found by the lab pipeline's own detector
    (:func:`pillarflow.lab.detect_steady_window` on the Savitzky–Golay Q(t)), so the
    virtual and the real experiments share one definition of the plateau. Returns
    (t_start, t_end) or None when the record has no plateau."""
    from ...lab import detect_steady_window, flow_rate

    t = np.asarray(time_s, dtype=float)
    m = np.asarray(mass_kg, dtype=float)
    if t.size < 20 or m[-1] - m[0] <= 0:
        return None
    try:
        win = detect_steady_window(flow_rate(t, m, smooth_s=min(1.0, (t[-1] - t[0]) / 10)))
    except PillarflowError:
        return None
    if not win.steady:
        return None
    return float(win.t_start_s), float(win.t_end_s)


def summarize(ds: xr.Dataset, cfg: LabConfig, *, wall_s: float, n_steps: int, n_cells: int,
              stages: int) -> dict[str, Any]:
    """Plateau flux, Q̃, mean mid-plane thickness, Fr, mass balance, speed."""
    p = cfg.params
    rho = p.grains.rho_bulk_kg_m3
    w = p.setup.width_m
    d = p.grains.diameter_m
    g = p.setup.g_m_s2
    t = ds["time_s"].values
    m = ds["mass_kg"].values
    win = plateau_window(t, m)
    q_plateau = h_c = fr = q_tilde = math.nan
    if win is not None:
        sel = (t >= win[0]) & (t <= win[1])
        q_plateau = float(np.polyfit(t[sel], m[sel], 1)[0])
        h_c = float(np.mean(ds["h_center_m"].values[sel]))
        q_tilde = q_plateau / (rho * w * math.sqrt(g) * d**1.5)
        u = q_plateau / (rho * w * h_c)
        fr = float(froude_number(u, h_c, theta_rad=cfg.theta_rad, g_m_s2=g))
    budget = ds["budget_error_kg"].values
    rel = float(np.max(np.abs(budget)) / cfg.reservoir_kg) if cfg.reservoir_kg > 0 else 0.0
    return {
        "Q_plateau_kg_s": q_plateau,
        "Q_tilde": q_tilde,
        "h_center_over_d": h_c / d if math.isfinite(h_c) else math.nan,
        "h_center_m": h_c,
        "Fr": fr,
        "mass_balance_rel_error": rel,
        "wall_s": wall_s,
        "cell_updates_per_s": n_cells * n_steps / wall_s if wall_s > 0 else math.nan,
        "plateau_start_s": win[0] if win else math.nan,
        "plateau_end_s": win[1] if win else math.nan,
        "gate_flux_kg_s": float(ds.attrs["gate_flux_kg_s"]),
        "final_mass_kg": float(m[-1]),
        "deposit_kg": float(ds["plane_kg"].values[-1]),
        "n_steps": n_steps,
        "n_cells": n_cells,
        "rk_stages": stages,
    }


def scale_metadata(run: LabRun) -> dict[str, Any]:
    """Header of the scale CSV: the keys the lab pipeline reads."""
    cfg, s = run.config, run.summary
    return {"theta_deg": cfg.theta_deg, "chi_per_cm2": cfg.chi_per_cm2,
            "gate_mm": cfg.gate_mm, "h_over_d": s["h_center_over_d"], "run_id": cfg.run_id,
            "source": "virtual lab"}


def with_noise(run: LabRun, noise: ScaleNoise) -> np.ndarray:
    """The scale reading with a noise model applied."""
    return noise.apply(run.dataset["mass_kg"].values)


__all__ = ["BeverlooDischarge", "LabConfig", "LabRun", "PrescribedInflow", "build_solver",
           "plateau_window", "run_lab", "scale_metadata", "summarize", "with_noise"]
