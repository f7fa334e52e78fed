"""The virtual lab of ``pillarflow reproduce``: flow runs and stopping runs.

Flow runs use the lab scenario of :mod:`pillarflow.transient.scenarios.lab` with the μ(I)
law and the forest drag of the truth parameters. The experimenters set the gate by hand
until the layer had the wanted thickness (paper Sec. II.B); the virtual gate does the same
in one go: it delivers the steady layer of the target thickness (thickness h and the steady
model's velocity U(h) at the inlet), so the layer is uniform behind the front. The gate
aperture reported in the record is the one the Beverloo-type discharge law of the scenario
needs for that flux. The scale records M(t) (start-up as the front arrives, plateau, end
when the reservoir is empty) get Gaussian reading noise and rare spikes, and the layer
thickness is "measured" at mid-plane with the paper's 0.1 mm accuracy.

Stopping runs measure h_stop as the paper defines it (Sec. II.B: the thickness below which
no steady flow is observed): uniform layers at rest are released on the plane and the
thickness that separates those that stay from those that flow is found by bisection; the
deposit left at mid-plane after a thicker layer drains with the supply closed (Pouliquen's
protocol) is recorded beside it as a check of the dynamics. Both use the Pouliquen–Forterre
law with tan θ1(χ) = tan θ1(0) + αχDd (so the truth of the stopping curve is the paper's
Eq. 1 with its θ1(χ) line), and no separate forest drag (β = C_d = 0 in these runs), which
is how the paper reads the shift of θ1: the pillars' friction on a layer at rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConvergenceError
from ..lab import write_scale_record
from ..params import PER_CM2, ModelParams
from ..steady import solve_steady
from ..transient import BC, Boundaries, ForestField, Grid, SchemeOptions, Solver
from ..transient.controller import Controller, OutputPlan, StopRules
from ..transient.friction import make_friction
from ..transient.output import ScaleNoise
from ..transient.scenarios.lab import (
    BeverlooDischarge,
    LabConfig,
    PrescribedInflow,
    run_lab,
    scale_metadata,
)
from ..transient.scenarios.release import ReleaseScenario
from .plan import FlowRun, GateRun, StopRun, truth_hstop_over_d

H_ACCURACY_M = 0.1e-3
"""Accuracy of the thickness measurement (paper Sec. II.A: 0.1 mm)."""


@dataclass(frozen=True, slots=True)
class VirtualLabSettings:
    """Numerics and noise of the virtual lab."""

    nx: int = 50
    order: int = 2
    cfl: float = 0.4
    plateau_s: float = 20.0
    scale_sigma_kg: float = 0.5e-3
    spike_probability: float = 0.002
    spike_kg: float = 0.02
    sample_hz: float = 50.0
    h_noise_m: float = H_ACCURACY_M
    stop_nx: int = 60
    stop_t_max_s: float = 120.0


def gate_aperture_m(q_mass_per_width: float, *, discharge: BeverlooDischarge,
                    params: ModelParams) -> float:
    """Aperture H of the Beverloo-type gate that gives the mass flux ``q`` per unit width.

    Inverse of q = C ρ √g (H − k d)^{3/2}.
    """
    rho = params.grains.rho_bulk_kg_m3
    return discharge.k * params.grains.diameter_m + (
        q_mass_per_width / (discharge.coefficient * rho * math.sqrt(params.setup.g_m_s2))
    ) ** (2.0 / 3.0)


def run_flow(spec: FlowRun, truth: ModelParams, out_path: Path,
             settings: VirtualLabSettings | None = None) -> Path:
    """Run one virtual flow experiment and write its scale record to ``out_path``."""
    settings = settings or VirtualLabSettings()
    d = truth.grains.diameter_m
    h_m = spec.target_h_over_d * d
    sol = solve_steady(math.radians(spec.theta_deg), h_m, spec.chi_per_cm2 * PER_CM2,
                       params=truth)
    u = float(sol.U_m_s)
    q_kg_s = float(sol.Q_kg_s)
    q_width = q_kg_s / truth.setup.width_m
    discharge = BeverlooDischarge()
    gate_mm = gate_aperture_m(q_width, discharge=discharge, params=truth) * 1e3
    transit_s = 2.0 * truth.setup.length_m / max(u, 1e-6)
    reservoir_kg = q_kg_s * (transit_s + settings.plateau_s)
    cfg = LabConfig(theta_deg=spec.theta_deg, chi_per_cm2=spec.chi_per_cm2, gate_mm=gate_mm,
                    reservoir_kg=reservoir_kg, tail_s=4.0, nx=settings.nx,
                    order=settings.order, friction="mu_i", sample_hz=settings.sample_hz,
                    cfl=settings.cfl,
                    snapshot_every_s=1e6, inflow=PrescribedInflow(thickness_m=h_m,
                                                                  velocity_m_s=u),
                    run_id=spec.run_id, params=truth)
    run = run_lab(cfg, progress=None)
    noise = ScaleNoise(sigma_kg=settings.scale_sigma_kg,
                       spike_probability=settings.spike_probability,
                       spike_kg=settings.spike_kg, seed=spec.seed)
    mass = noise.apply(run.dataset["mass_kg"].values)
    rng = np.random.default_rng(spec.seed + 1)
    meta = scale_metadata(run)
    h_measured = run.summary["h_center_m"] + rng.normal(0.0, settings.h_noise_m)
    meta.update({"h_over_d": h_measured / d, "target_h_over_d": spec.target_h_over_d,
                 "repeat": spec.repeat, "series": spec.series,
                 "true_Q_kg_s": q_kg_s, "true_h_over_d": spec.target_h_over_d,
                 "seed": spec.seed})
    return write_scale_record(out_path, run.dataset["time_s"].values, mass, meta, force=True)


def run_gate(spec: GateRun, truth: ModelParams, out_path: Path,
             settings: VirtualLabSettings | None = None) -> Path:
    """A run through the Beverloo gate at a fixed aperture; writes its scale record."""
    settings = settings or VirtualLabSettings()
    cfg = LabConfig(theta_deg=spec.theta_deg, chi_per_cm2=spec.chi_per_cm2,
                    gate_mm=spec.gate_mm, reservoir_kg=spec.reservoir_kg, tail_s=8.0,
                    nx=settings.nx, order=settings.order, friction="mu_i", cfl=settings.cfl,
                    sample_hz=settings.sample_hz, snapshot_every_s=1e6, run_id=spec.run_id,
                    params=truth)
    run = run_lab(cfg, progress=None)
    noise = ScaleNoise(sigma_kg=settings.scale_sigma_kg,
                       spike_probability=settings.spike_probability,
                       spike_kg=settings.spike_kg, seed=spec.seed)
    mass = noise.apply(run.dataset["mass_kg"].values)
    meta = scale_metadata(run)
    meta.update({"series": "gate", "seed": spec.seed})
    return write_scale_record(out_path, run.dataset["time_s"].values, mass, meta, force=True)


def _stop_solver(spec: StopRun, truth: ModelParams, nx: int, periodic: bool) -> Solver:
    params = truth.replace(beta=0.0, cd=0.0)
    grid = Grid(nx=nx, ny=1, length_m=params.setup.length_m, width_m=params.setup.width_m,
                dims=1)
    forest = ForestField.from_per_cm2(grid, spec.chi_per_cm2, params.drag.pillar_diameter_m)
    friction = make_friction("pouliquen_forterre", params, shift_theta1_with_chi=True)
    bcs = (Boundaries(x_lo=BC.PERIODIC, x_hi=BC.PERIODIC, y_lo=BC.WALL, y_hi=BC.WALL)
           if periodic else Boundaries(x_lo=BC.WALL, x_hi=BC.OUTFLOW, y_lo=BC.WALL,
                                       y_hi=BC.WALL))
    return Solver(grid, theta_rad=math.radians(spec.theta_deg), friction=friction,
                  params=params, forest=forest, boundaries=bcs,
                  scheme=SchemeOptions(order=1, cfl=0.4))


def _layer_flows(solver: Solver, h_m: float, watch_s: float = 0.4) -> bool:
    """Does a uniform layer of thickness h, released at rest, start to move?

    The layer is watched for ``watch_s`` (40 steps of the largest time step while it is
    at rest) by the run controller, which keeps the peak speed of every cell.
    """
    rec = Controller(ReleaseScenario(solver, h_m, name="threshold"),
                     StopRules(t_end_s=watch_s),
                     OutputPlan(sample_every_s=watch_s, snapshot_every_s=None,
                                peak_fields=True), progress=None).run()
    assert rec.peaks is not None
    return bool(np.max(rec.peaks["speed_max_m_s"]) > 0.0)


def threshold_thickness_m(spec: StopRun, truth: ModelParams, *, rel_tol: float = 1e-4) -> float:
    """h_stop as the paper defines it: the thickness below which no flow is observed.

    Uniform layers at rest on a periodic plane are released and watched; bisection on
    the thickness between one that stays and one that flows.
    """
    solver = _stop_solver(spec, truth, nx=8, periodic=True)
    guess = truth_hstop_over_d(spec.theta_deg, spec.chi_per_cm2, truth) \
        * truth.grains.diameter_m
    lo, hi = 0.25 * guess, 4.0 * guess
    if _layer_flows(solver, lo) or not _layer_flows(solver, hi):
        raise ConvergenceError(f"stopping run {spec.run_id}: no flow threshold between "
                               f"{lo:.3g} m and {hi:.3g} m")
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        if _layer_flows(solver, mid):
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def deposit_thickness_m(spec: StopRun, truth: ModelParams,
                        settings: VirtualLabSettings | None = None) -> float:
    """Deposit at mid-plane after a layer of 1.5 h_stop drains with the supply closed [m].

    A check of the dynamics: the draining layer overshoots the static threshold by a few
    per cent because it still moves (Fr ≈ β_PF) when it reaches h_stop.
    """
    settings = settings or VirtualLabSettings()
    solver = _stop_solver(spec, truth, nx=settings.stop_nx, periodic=False)
    grid = solver.grid
    h_expected = truth_hstop_over_d(spec.theta_deg, spec.chi_per_cm2, truth) \
        * truth.grains.diameter_m
    mid = np.abs(grid.x_m - grid.length_m / 2) <= 0.025
    # the layer drains with the supply closed until every cell is at rest (tested every
    # 0.5 s) or the time limit
    rec = Controller(ReleaseScenario(solver, 1.5 * h_expected, name="deposit"),
                     StopRules(t_end_s=settings.stop_t_max_s, arrest=True),
                     OutputPlan(sample_every_s=0.5, snapshot_every_s=None),
                     progress=None).run()
    return float(np.mean(rec.state.h_m[0, mid]))


def run_stop(spec: StopRun, truth: ModelParams,
             settings: VirtualLabSettings | None = None) -> dict[str, float | str]:
    """One stopping measurement with the paper's thickness accuracy; a table row."""
    settings = settings or VirtualLabSettings()
    d = truth.grains.diameter_m
    h = threshold_thickness_m(spec, truth)
    rng = np.random.default_rng(spec.seed)
    measured = h + rng.normal(0.0, settings.h_noise_m)
    return {"run_id": spec.run_id, "chi_per_cm2": spec.chi_per_cm2,
            "theta_deg": spec.theta_deg, "hstop_over_d": measured / d,
            "threshold_over_d": h / d,
            "deposit_over_d": deposit_thickness_m(spec, truth, settings) / d,
            "true_hstop_over_d": truth_hstop_over_d(spec.theta_deg, spec.chi_per_cm2, truth)}
