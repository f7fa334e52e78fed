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

import functools
import json
import math
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import xarray as xr

from ..._limits import check_forest_range, check_lab_request, lab_range
from ..._validate import check_int, check_range, scalar
from ...errors import ParameterError, PillarflowError
from ...params import PAPER, PER_CM2, ModelParams, check_params
from ...physics import froude_number
from ...steady import solve_steady
from ..boundaries import BC, Boundaries
from ..controller import Controller, OutputPlan, RunRecord, StopRules
from ..friction import FrictionName, make_friction
from ..grid import Grid
from ..output import ScaleNoise
from ..scenario import SolverScenario, Supply, mask_probe
from ..solver import SchemeOptions, Solver
from ..sources import ForestField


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
    ``ny = None`` in 2D picks square-ish cells. The default reservoir (15 kg, ≈ 73 s at the
    default gate) outlasts the start-up of the slowest default flow (29.5°, χ = 0.51 cm⁻²:
    the foot flux is within 0.5 % of the gate flux after ≈ 30 s), so the plateau is steady.
    ``steady_flux_tol`` and ``min_plateau_s`` define a steady plateau (see
    :func:`summarize`).
    """

    theta_deg: float
    chi_per_cm2: float = 0.0
    gate_mm: float = 5.5
    reservoir_kg: float = 15.0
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
    steady_flux_tol: float = 0.005
    min_plateau_s: float = 5.0
    run_id: str = "virtual"
    params: ModelParams = PAPER

    def __post_init__(self) -> None:
        check_params(self.params)
        check_range("theta_deg", scalar("theta_deg", self.theta_deg), 0.0, 90.0)
        check_range("chi_per_cm2", scalar("chi_per_cm2", self.chi_per_cm2), 0.0,
                    1.0 / (PER_CM2 * self.params.drag.pillar_diameter_m**2), low_inclusive=True)
        for name in ("gate_mm", "reservoir_kg", "tail_s", "sample_hz", "snapshot_every_s"):
            lab_range(name, getattr(self, name))
        if self.t_end_s is not None:
            lab_range("t_end_s", self.t_end_s)
        check_forest_range(self.forest_x_m, self.params.setup.length_m)
        FrictionName.parse(self.friction)
        if isinstance(self.dims, bool) or self.dims not in (1, 2):
            raise ParameterError(f"dims = {self.dims!r}; valid choices: 1, 2")
        check_int("nx", self.nx, 4, 10**9)
        check_range("steady_flux_tol", scalar("steady_flux_tol", self.steady_flux_tol), 0.0,
                    1.0)
        check_range("min_plateau_s", scalar("min_plateau_s", self.min_plateau_s), 0.0,
                    low_inclusive=True)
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


class LabScenario(SolverScenario):
    """The lab chute as a scenario of the run controller: a dry plane, the reservoir
    feeding the gate (or the prescribed inflow), the mid-plane thickness probe."""

    name = "lab"

    def __init__(self, cfg: LabConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self._q_vol, self._h_in = _inflow(cfg, cfg.params.grains.rho_bulk_kg_m3)
        self._attrs: dict[str, Any] | None = None

    def build_solver(self) -> Solver:
        return build_solver(self.cfg)

    @property
    def inflow_thickness_m(self) -> float:
        return self._h_in

    def supply(self) -> Supply:
        p = self.cfg.params
        return Supply(q_m2_s=self._q_vol, h_m=self._h_in, mass_kg=float(self.cfg.reservoir_kg),
                      rho_kg_m3=p.grains.rho_bulk_kg_m3, width_m=p.setup.width_m)

    def probes(self) -> dict[str, np.ndarray]:
        return {"center": mask_probe(_probe_mask(self.grid, self.cfg.probe_halfwidth_m))}

    def identity(self) -> dict[str, Any]:
        if self._attrs is None:
            self._attrs = self.cfg.to_attrs()
        return self._attrs

    def t_end_s(self) -> float:
        """The configured end, or the reservoir's emptying time plus ``tail_s``."""
        cfg = self.cfg
        if cfg.t_end_s is not None:
            return float(cfg.t_end_s)
        q_total = self.supply().mass_flux_kg_s
        t_empty = cfg.reservoir_kg / q_total if q_total > 0 else 0.0
        return t_empty + cfg.tail_s


def run_lab(
    cfg: LabConfig,
    *,
    checkpoint_path: Path | str | None = None,
    checkpoint_every_s: float = 60.0,
    resume: bool = False,
    progress: TextIO | None = sys.stderr,
) -> LabRun:
    """Run the virtual experiment on the run controller; returns the Dataset and summary.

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
    scenario = LabScenario(cfg)
    ctl = Controller(scenario, StopRules(t_end_s=scenario.t_end_s()),
                     OutputPlan(sample_every_s=1.0 / cfg.sample_hz,
                                snapshot_every_s=cfg.snapshot_every_s),
                     checkpoint_path=checkpoint_path, checkpoint_every_s=checkpoint_every_s,
                     resume=resume, progress=progress)
    rec = ctl.run()
    grid = scenario.grid
    q_total_kg_s = scenario.supply().mass_flux_kg_s
    ds = _dataset(cfg, grid, rec, q_total_kg_s, scenario.inflow_thickness_m,
                  scenario.identity())
    summary = summarize(ds, cfg, wall_s=rec.wall_s, n_steps=rec.n_steps,
                        n_cells=grid.n_cells, stages=cfg.order)
    ds.attrs.update({f"summary_{k}": (int(v) if isinstance(v, bool) else v)
                     for k, v in summary.items()
                     if isinstance(v, (int, float, str)) and v is not None})
    return LabRun(ds, summary, cfg)


def _dataset(cfg: LabConfig, grid: Grid, rec: RunRecord, q_total_kg_s: float,
             h_in: float, attrs: dict[str, Any]) -> xr.Dataset:
    s = rec.series
    scale, reservoir, plane = s["outflow_kg"], s["supply_kg"], s["plane_kg"]
    budget = reservoir + plane + scale - cfg.reservoir_kg
    snap = rec.snapshots
    ds = xr.Dataset(
        {
            "mass_kg": ("time_s", scale, {"long_name": "mass on the scale", "units": "kg"}),
            "reservoir_kg": ("time_s", reservoir, {"units": "kg"}),
            "plane_kg": ("time_s", plane, {"units": "kg"}),
            "budget_error_kg": ("time_s", budget, {
                "long_name": "reservoir + plane + scale - initial mass", "units": "kg"}),
            "h_center_m": ("time_s", s["probe_center_m"], {
                "long_name": "mean thickness at mid-plane (probe)", "units": "m"}),
            "inflow_kg_s": ("time_s", s["inflow_kg_s"], {"units": "kg/s"}),
            "h_m": (("snapshot_time_s", "y_m", "x_m"), snap["h_m"],
                    {"units": "m"}),
            "u_m_s": (("snapshot_time_s", "y_m", "x_m"), snap["u_m_s"],
                      {"units": "m/s"}),
            "v_m_s": (("snapshot_time_s", "y_m", "x_m"), snap["v_m_s"],
                      {"units": "m/s"}),
        },
        coords={"time_s": s["time_s"], "snapshot_time_s": rec.snapshot_time_s,
                "x_m": grid.x_m, "y_m": grid.y_m},
    )
    ds.attrs.update({
        "source": "virtual lab", "theta_deg": cfg.theta_deg, "chi_per_cm2": cfg.chi_per_cm2,
        "gate_mm": cfg.gate_mm, "run_id": cfg.run_id, "friction": cfg.friction,
        "dims": cfg.dims, "nx": grid.nx, "ny": grid.ny, "order": cfg.order,
        "reservoir_kg": cfg.reservoir_kg, "gate_flux_kg_s": q_total_kg_s,
        "inflow_thickness_m": h_in,
        "config_json": json.dumps(attrs, sort_keys=True, default=str),
    })
    return ds


def _detected_window(time_s: np.ndarray, mass_kg: np.ndarray) -> Any:
    """The lab pipeline's window of the scale record (its verdict included), or None."""
    from ...lab import detect_steady_window, flow_rate

    t = np.asarray(time_s, dtype=float)
    m = np.asarray(mass_kg, dtype=float)
    if t.size < 20 or m[-1] - m[0] <= 0:
        return None
    try:
        return detect_steady_window(flow_rate(t, m, smooth_s=min(1.0, (t[-1] - t[0]) / 10)))
    except PillarflowError:
        return None


def plateau_window(time_s: np.ndarray, mass_kg: np.ndarray) -> tuple[float, float] | None:
    """The steady window of the scale record, found by the lab pipeline's own detector
    (:func:`pillarflow.lab.detect_steady_window` on the Savitzky–Golay Q(t)), so the
    virtual and the real experiments share one definition of the plateau. Returns
    (t_start, t_end) or None when the record has no plateau."""
    win = _detected_window(time_s, mass_kg)
    if win is None or not win.steady:
        return None
    return float(win.t_start_s), float(win.t_end_s)


@dataclass(frozen=True, slots=True)
class MaxSteadyFlux:
    """The largest steady uniform flux of the model at a slope and forest density.

    With forest drag (β > 0) the steady flux Q(h) rises from 0, passes through a maximum
    and falls to 0 at the arrest thickness h_arrest = (tan θ − tan θ1)/(βχD)
    (:func:`pillarflow.steady.arrest_thickness`): a supply above the maximum cannot be
    carried by any steady layer, and a deposit builds on the plane.
    """

    Q_kg_s: float
    Q_tilde: float
    h_m: float
    h_over_d: float


def max_steady_flux(theta_rad: float, chi_m2: float, *, params: ModelParams = PAPER,
                    friction: str = "mu_i") -> MaxSteadyFlux | None:
    """The maximum over h of the steady model's flux Q(h) at (θ, χ), or None when the
    steady flux has no maximum below the arrest thickness (no drag, or an accelerating
    layer: the forest then limits no supply).

    The maximum is bracketed on a log grid of 400 thicknesses in (10⁻³, 1) h_arrest and
    refined by bounded scalar minimisation (:func:`scipy.optimize.minimize_scalar`) of
    −Q(h) from :func:`pillarflow.steady.solve_steady`. (Memoised: a pure function of its
    arguments.)
    """
    try:
        return _max_steady_flux(float(theta_rad), float(chi_m2), params, str(friction))
    except TypeError:  # unhashable parameters
        return _max_steady_flux.__wrapped__(float(theta_rad), float(chi_m2), params,
                                            str(friction))


@functools.lru_cache(maxsize=256)
def _max_steady_flux(theta_rad: float, chi_m2: float, params: ModelParams,
                     friction: str) -> MaxSteadyFlux | None:
    from scipy.optimize import minimize_scalar

    from ...steady import arrest_thickness

    h_arr = float(arrest_thickness(theta_rad, chi_m2, params=params))
    if not (math.isfinite(h_arr) and h_arr > 0):
        return None
    law = None if FrictionName.parse(friction).value == "mu_i" else make_friction(friction,
                                                                                  params)

    def q_of(h: np.ndarray) -> np.ndarray:
        sol = solve_steady(theta_rad, h, chi_m2, params=params, law=law)
        return np.where(np.asarray(sol.state_code) == 0, np.asarray(sol.Q_kg_s, float),
                        np.where(np.asarray(sol.state_code) == 2, np.inf, 0.0))

    h = h_arr * np.geomspace(1e-3, 1.0, 401)[:-1]
    q = q_of(h)
    if not np.all(np.isfinite(q)):
        return None
    k = int(np.argmax(q))
    lo, hi = h[max(k - 1, 0)], h[min(k + 1, h.size - 1)]
    res = minimize_scalar(lambda x: -float(q_of(np.array([x]))[0]), bounds=(lo, hi),
                          method="bounded", options={"xatol": 1e-12 * h_arr})
    h_max = float(res.x) if -res.fun >= q[k] else float(h[k])
    sol = solve_steady(theta_rad, h_max, chi_m2, params=params, law=law)
    return MaxSteadyFlux(Q_kg_s=float(sol.Q_kg_s), Q_tilde=float(sol.Q_tilde), h_m=h_max,
                         h_over_d=h_max / params.grains.diameter_m)


def _moving_mean_same(x: np.ndarray, n: int) -> np.ndarray:
    """``np.convolve(x, ones(n) / n, mode="same")`` (n <= len(x)) by prefix sums: O(len(x))
    instead of O(len(x) n), which took minutes for records sampled at 1 MHz."""
    c = np.concatenate(([0.0], np.cumsum(x)))
    k = np.arange(x.size) + (n - 1) // 2
    return (c[np.minimum(k, x.size - 1) + 1] - c[np.maximum(k - n + 1, 0)]) / n


def _settled_time(t: np.ndarray, m: np.ndarray, q_gate: float, t_close: float,
                  tol: float) -> float:
    """First time after which the foot flux (the noise-free scale's rate, averaged over
    0.5 s) stays within ``tol`` of the gate flux until the gate closes; inf if never."""
    if t.size < 3 or q_gate <= 0:
        return math.inf
    dt = float(np.median(np.diff(t)))
    n = max(1, min(round(0.5 / dt), t.size))
    rate = _moving_mean_same(np.gradient(m, t), n)
    inside = t <= t_close
    bad = np.flatnonzero(inside & (np.abs(rate / q_gate - 1.0) > tol))
    if bad.size == 0:
        return float(t[0])
    last = bad[-1]
    return float(t[last + 1]) if last + 1 < t.size and inside[last + 1] else math.inf


def summarize(ds: xr.Dataset, cfg: LabConfig, *, wall_s: float, n_steps: int, n_cells: int,
              stages: int) -> dict[str, Any]:
    """Plateau flux, Q̃, mean mid-plane thickness, Fr, steadiness, mass balance, speed.

    The plateau is the lab pipeline's window (:func:`plateau_window`) cut to the part
    where the flow is steady: it starts once the foot flux stays within
    ``cfg.steady_flux_tol`` of the gate flux and ends when the reservoir is empty (the
    gate closes); Q_plateau (a linear fit of M(t)) and h_center (the probe's mean) are taken
    over that same window. ``steady`` is true when that window lasts at least
    ``cfg.min_plateau_s`` and its flux is within the tolerance of the gate flux; else
    ``not_steady_reason`` says why. When the gate's flux exceeds the largest steady flux of
    the model at this slope and forest (:func:`max_steady_flux`), no steady layer exists:
    Q_plateau, Q_tilde, h_center and Fr are null and ``max_steady_Q_tilde`` and
    ``max_steady_h_over_d`` give that maximum.
    """
    p = cfg.params
    rho = p.grains.rho_bulk_kg_m3
    w = p.setup.width_m
    d = p.grains.diameter_m
    g = p.setup.g_m_s2
    t = ds["time_s"].values
    m = ds["mass_kg"].values
    q_gate = float(ds.attrs["gate_flux_kg_s"])
    t_close = cfg.reservoir_kg / q_gate if q_gate > 0 else 0.0
    t_close = min(t_close, float(t[-1]))
    tol = cfg.steady_flux_tol
    limit = max_steady_flux(cfg.theta_rad, cfg.chi_per_cm2 * PER_CM2, params=p,
                            friction=cfg.friction)
    exceeds = limit is not None and q_gate > limit.Q_kg_s
    det = _detected_window(t, m)
    # the detector's window, also when it rejects it for a drift (its level is above 0:
    # grains flowed); a window at rest (level 0) is no plateau
    detected = None if det is None or not (det.steady or det.q_ref_kg_s > 0) else (
        float(det.t_start_s), float(det.t_end_s))
    win = None
    reason = None
    settled = _settled_time(t, m, q_gate, t_close, tol)
    if detected is not None:
        # the steady part of the detector's window (or, for a flow that never settles, the
        # window up to the closing of the gate: its numbers are reported, not steady)
        start = max(detected[0], settled) if math.isfinite(settled) else detected[0]
        end = min(detected[1], t_close)
        win = (start, end) if end > start else None
    q_plateau = h_c = fr = q_tilde = math.nan
    if win is not None:
        sel = (t >= win[0]) & (t <= win[1])
        if np.count_nonzero(sel) >= 3:
            q_plateau = float(np.polyfit(t[sel], m[sel], 1)[0])
            h_c = float(np.mean(ds["h_center_m"].values[sel]))
            q_tilde = q_plateau / (rho * w * math.sqrt(g) * d**1.5)
            u = q_plateau / (rho * w * h_c)
            fr = float(froude_number(u, h_c, theta_rad=cfg.theta_rad, g_m_s2=g))
        else:
            win = None
    if exceeds:
        assert limit is not None
        reason = (f"the gate's flux {q_gate:.4g} kg/s exceeds the largest steady flux the "
                  f"forest can carry at this slope, {limit.Q_kg_s:.4g} kg/s (Q_tilde = "
                  f"{limit.Q_tilde:.4g} at h/d = {limit.h_over_d:.4g}): a deposit builds")
        q_plateau = h_c = fr = q_tilde = math.nan
    elif detected is None or win is None:
        reason = "the scale record has no plateau before the reservoir empties"
    elif not math.isfinite(settled):
        reason = ("the foot flux does not settle within "
                  f"{100 * tol:g} % of the gate flux before the reservoir empties")
    elif win[1] - win[0] < cfg.min_plateau_s:
        reason = (f"the steady window lasts {win[1] - win[0]:.3g} s before the reservoir "
                  f"empties (at least {cfg.min_plateau_s:g} s needed): a larger reservoir")
    elif abs(q_plateau / q_gate - 1.0) > tol:
        reason = (f"the plateau flux is {100 * (q_plateau / q_gate - 1):+.2f} % off the gate "
                  f"flux (tolerance {100 * tol:g} %)")
    budget = ds["budget_error_kg"].values
    rel = float(np.max(np.abs(budget)) / cfg.reservoir_kg) if cfg.reservoir_kg > 0 else 0.0
    return {
        "Q_plateau_kg_s": q_plateau,
        "Q_tilde": q_tilde,
        "h_center_over_d": h_c / d if math.isfinite(h_c) else math.nan,
        "h_center_m": h_c,
        "Fr": fr,
        "steady": reason is None,
        "not_steady_reason": reason,
        "gate_exceeds_max_steady_flux": bool(exceeds),
        "max_steady_Q_kg_s": limit.Q_kg_s if limit is not None else math.nan,
        "max_steady_Q_tilde": limit.Q_tilde if limit is not None else math.nan,
        "max_steady_h_over_d": limit.h_over_d if limit is not None else math.nan,
        "mass_balance_rel_error": rel,
        "wall_s": wall_s,
        "cell_updates_per_s": n_cells * n_steps / wall_s if wall_s > 0 else math.nan,
        "plateau_start_s": win[0] if win else math.nan,
        "plateau_end_s": win[1] if win else math.nan,
        "detected_window_s": list(detected) if detected else None,
        "reservoir_empty_s": cfg.reservoir_kg / q_gate if q_gate > 0 else math.nan,
        "gate_flux_kg_s": q_gate,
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


__all__ = ["BeverlooDischarge", "LabConfig", "LabRun", "LabScenario", "MaxSteadyFlux",
           "PrescribedInflow", "build_solver", "max_steady_flux", "plateau_window", "run_lab",
           "scale_metadata", "summarize", "with_noise"]
