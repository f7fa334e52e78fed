"""The virtual campaign: which runs the virtual lab does, following the paper's protocol.

The paper (arXiv:2303.01617, Sec. II) measures stopping curves h_stop(θ) for χ = 0, 0.25,
0.51, 1.00 cm⁻²; then 60 flow runs at θ = 29.5° with h/d between 5 and 22, and 45 runs
with θ from 24.5° to 32.5° by 0.5° at h ≈ 10 d, each repeated at least three times. The
full plan follows that protocol; the quick plan keeps its structure with fewer points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import published
from ..params import PAPER, PER_CM2, ModelParams
from ..physics import hstop, tan_theta1_of_chi
from ..steady import solve_steady

PAPER_DENSITIES_PER_CM2: tuple[float, ...] = published.DENSITIES_PER_CM2
"""Pillar densities of the paper's forests (Sec. II.A, from :mod:`pillarflow.published`)."""


@dataclass(frozen=True, slots=True)
class FlowRun:
    """One steady-flow run of the virtual lab (one repeat of one condition)."""

    run_id: str
    theta_deg: float
    chi_per_cm2: float
    target_h_over_d: float
    repeat: int
    seed: int
    series: str  # "thickness" (θ = 29.5°) or "slope" (h ≈ 10 d)


@dataclass(frozen=True, slots=True)
class StopRun:
    """One stopping-thickness measurement: the deposit left once the supply stops."""

    run_id: str
    theta_deg: float
    chi_per_cm2: float
    seed: int


@dataclass(frozen=True, slots=True)
class GateRun:
    """A run through the Beverloo gate at a fixed aperture (the paper's Fig. 3a series)."""

    run_id: str
    theta_deg: float
    chi_per_cm2: float
    gate_mm: float
    reservoir_kg: float
    seed: int


@dataclass(frozen=True, slots=True)
class Plan:
    """The whole virtual campaign and the truth of the virtual lab."""

    flow_runs: tuple[FlowRun, ...]
    stop_runs: tuple[StopRun, ...]
    gate_runs: tuple[GateRun, ...] = ()
    truth: ModelParams = field(default=PAPER)
    quick: bool = False
    seed: int = 2023


def tan_theta1_truth(chi_per_cm2: float, truth: ModelParams) -> float:
    """tan θ1(χ) of the virtual lab's stopping law (paper Fig. 2 inset)."""
    return float(tan_theta1_of_chi(
        chi_per_cm2 * PER_CM2, tan_theta1_0=truth.friction.mu1, alpha=truth.stopping.alpha,
        pillar_diameter_m=truth.drag.pillar_diameter_m, grain_diameter_m=truth.grains.diameter_m))


def _stop_angles(chi: float, truth: ModelParams, n: int) -> np.ndarray:
    """Slopes where h_stop lies between ~1.5 d and ~15 d (the range of the paper's Fig. 2)."""
    t1 = tan_theta1_truth(chi, truth)
    t2 = truth.friction.mu2
    lam = truth.stopping.lambda_
    # h/d = lam (t2 - t)/(t - t1)  ->  t = (x t1 + lam t2)/(x + lam)
    lo = math.degrees(math.atan((15 * t1 + lam * t2) / (15 + lam)))
    hi = math.degrees(math.atan((1.5 * t1 + lam * t2) / (1.5 + lam)))
    return np.round(np.linspace(lo, hi, n) * 2) / 2  # the paper's half-degree steps


MIN_VELOCITY_M_S = 0.0125
"""Slowest layer the virtual campaign runs: it crosses the 0.5 m plane in 40 s (a slower
one would empty the reservoir before a plateau forms)."""


def _flows(theta_deg: float, h_over_d: float, chi: float, truth: ModelParams) -> bool:
    """Does the truth model give a steady layer fast enough for a run (≥ 1.25 cm/s)?"""
    sol = solve_steady(math.radians(theta_deg), h_over_d * truth.grains.diameter_m,
                       chi * PER_CM2, params=truth)
    return bool(sol.state == "steady") and float(sol.U_m_s) >= MIN_VELOCITY_M_S


def paper_plan(*, quick: bool = False, truth: ModelParams = PAPER, seed: int = 2023) -> Plan:
    """The paper's protocol (``quick=False``) or a reduced version of it.

    Full: 15 thicknesses h/d ∈ [5, 22] per density at 29.5° (60 conditions), the slopes
    24.5°–32.5° by 0.5° at h = 10 d where the truth model flows (≈ 45 conditions), three
    repeats each; stopping curves with 9 slopes per density. Quick: 5 thicknesses and 5
    slopes per density, two repeats, 5 stopping slopes per density.
    """
    n_h, n_rep, n_stop = (5, 2, 5) if quick else (15, published.MIN_REPEATS, 9)
    theta_h = published.THICKNESS_SERIES_THETA_DEG
    h_lo, h_hi = published.THICKNESS_SERIES_H_OVER_D
    t_lo, t_hi, t_step = published.SLOPE_SERIES_THETA_DEG
    h_slope = published.SLOPE_SERIES_H_OVER_D
    rng = np.random.default_rng(seed)
    flow: list[FlowRun] = []
    for chi in PAPER_DENSITIES_PER_CM2:
        # the averaged model arrests thick layers in dense forests (h >= h_arrest, the
        # paper's noted failure): the virtual lab cannot sustain those runs
        conditions = [(theta_h, float(h), "thickness") for h in np.linspace(h_lo, h_hi, n_h)
                      if _flows(theta_h, float(h), chi, truth)]
        slopes = [float(t) for t in np.arange(t_lo, t_hi + t_step / 50, t_step)
                  if _flows(t, h_slope, chi, truth)]
        if quick:
            idx = np.unique(np.linspace(0, len(slopes) - 1, 5).round().astype(int))
            slopes = [slopes[i] for i in idx]
        conditions += [(float(t), h_slope, "slope") for t in slopes]
        for theta, h, series in conditions:
            for rep in range(n_rep):
                run_id = f"flow_chi{chi:.2f}_th{theta:.1f}_h{h:.2f}_r{rep}"
                flow.append(FlowRun(run_id, theta, chi, h, rep,
                                    int(rng.integers(2**31)), series))
    stop: list[StopRun] = []
    for chi in PAPER_DENSITIES_PER_CM2:
        for theta in _stop_angles(chi, truth, n_stop):
            stop.append(StopRun(f"stop_chi{chi:.2f}_th{theta:.1f}", float(theta), chi,
                                int(rng.integers(2**31))))
    # Fig. 3a: H = 5.5 mm, chi = 0.51 cm^-2, nine slopes from 28° to 32° (paper Sec. II.B)
    g_lo, g_hi, g_step = published.FIG3A_THETA_DEG
    gate_mm, gate_chi = published.FIG3A_GATE_MM, published.FIG3A_CHI_PER_CM2
    gate_angles = np.arange(g_lo, g_hi + g_step / 50, 2 * g_step if quick else g_step)
    gate = tuple(GateRun(f"gate_H{gate_mm:g}_chi{gate_chi:.2f}_th{t:.1f}", float(t), gate_chi,
                         gate_mm, 8.0, int(rng.integers(2**31))) for t in gate_angles)
    return Plan(tuple(flow), tuple(stop), gate, truth, quick, seed)


def truth_hstop_over_d(theta_deg: float, chi_per_cm2: float, truth: ModelParams) -> float:
    """h_stop/d of the virtual lab's truth at one point (for reference lines)."""
    return float(hstop(math.radians(theta_deg), tan_theta1=tan_theta1_truth(chi_per_cm2, truth),
                       tan_theta2=truth.friction.mu2, lambda_=truth.stopping.lambda_,
                       grain_diameter_m=1.0))
