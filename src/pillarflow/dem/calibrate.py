"""From several DEM runs: β and C_d of the pillar drag, and the bare-incline μ(I) check.

Drag law (arXiv:2303.01617 Sec. III): f = β ρ g h² D cos θ + C_d ρ h D U², so

.. math:: \\frac{f}{\\rho g h^2 D\\cos\\theta} = \\beta + C_d\\,\\mathrm{Fr}^2,

a straight line in Fr² whose intercept is β and slope C_d (paper: β = 1.5 ± 0.1,
C_d = 3 ± 1 for D/d = 4.4). The fit uses :mod:`pillarflow.fitting.core` (bounded least
squares and Gauss–Newton covariance) when it is importable, else scipy directly.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataFormatError, ParameterError
from ..params import PAPER, ModelParams
from ..physics.rheology import bagnold_inertial_number, mu_of_i

PAPER_BETA = (1.5, 0.1)
PAPER_CD = (3.0, 1.0)


@dataclass(frozen=True)
class DragFit:
    """β and C_d from F/(ρ g h² D cos θ) = β + C_d Fr², with 1σ errors."""

    beta: float
    beta_err: float
    cd: float
    cd_err: float
    n_runs: int
    redchi2: float

    def to_dict(self) -> dict[str, Any]:
        return {"beta": self.beta, "beta_err": self.beta_err, "cd": self.cd,
                "cd_err": self.cd_err, "n_runs": self.n_runs, "redchi2": self.redchi2,
                "paper_beta": PAPER_BETA[0], "paper_beta_err": PAPER_BETA[1],
                "paper_cd": PAPER_CD[0], "paper_cd_err": PAPER_CD[1],
                "beta_sigma_from_paper": _sigma(self.beta, self.beta_err, *PAPER_BETA),
                "cd_sigma_from_paper": _sigma(self.cd, self.cd_err, *PAPER_CD)}


def _sigma(v: float, e: float, ref: float, ref_e: float) -> float:
    tot = math.hypot(e, ref_e) if math.isfinite(e) else ref_e
    return (v - ref) / tot


def load_results(paths: Iterable[str | Path]) -> list[dict[str, Any]]:
    """Read ``result.json`` of run directories (or the JSON files themselves)."""
    out = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            path = path / "result.json"
        try:
            doc = json.loads(path.read_text())
            config = path.parent / "config.json"
            if "contact" not in doc and config.exists():  # older runs: from their config
                doc["contact"] = json.loads(config.read_text())["config"]["contact"]
        except (OSError, json.JSONDecodeError, KeyError) as exc:
            raise DataFormatError(f"cannot read a DEM result from {str(path)!r}: {exc}") \
                from None
        out.append(doc)
    return out


def drag_points(results: Iterable[Mapping[str, Any]], *, steady_only: bool = True
                ) -> tuple[np.ndarray, np.ndarray]:
    """(Fr², F/(ρ g h² D cos θ)) of the runs with pillars (the steady ones by default)."""
    x, y = [], []
    for r in results:
        if steady_only and not r.get("steady", False):
            continue
        if r.get("n_pillars", 0) and r.get("F_pillar_normalised") is not None:
            x.append(float(r["Fr"]) ** 2)
            y.append(float(r["F_pillar_normalised"]))
    return np.asarray(x), np.asarray(y)


def fit_drag(results: Iterable[Mapping[str, Any]], *, steady_only: bool = True) -> DragFit:
    """Straight-line fit of F/(ρ g h² D cos θ) against Fr² over the steady runs with
    pillars (needs >= 2 at different Fr; errors need >= 3)."""
    x, y = drag_points(results, steady_only=steady_only)
    if x.size < 2 or np.ptp(x) == 0:
        raise ParameterError(f"fit_drag needs >= 2 steady runs with pillars at different Fr; "
                             f"got {x.size}")

    def resid(p: np.ndarray) -> np.ndarray:
        return p[0] + p[1] * x - y

    try:
        from ..fitting.core import covariance, solve
    except ImportError:  # pragma: no cover - the fitting module is part of pillarflow
        from scipy.optimize import least_squares

        res = least_squares(resid, [1.0, 1.0])
        jac, chi2, popt = res.jac, float(res.fun @ res.fun), res.x
        dof = x.size - 2
        redchi2 = chi2 / dof if dof > 0 else math.nan
        cov = np.linalg.pinv(jac.T @ jac) * redchi2
    else:
        out = solve(resid, [1.0, 1.0], [-np.inf, -np.inf], [np.inf, np.inf], [1.0, 1.0],
                    what="DEM drag fit")
        popt = out.x
        cov, redchi2, _ = covariance(out.jac, out.chi2, x.size, weighted=False)
    err = np.sqrt(np.diag(cov)) if np.all(np.isfinite(cov)) else np.full(2, math.nan)
    return DragFit(float(popt[0]), float(err[0]), float(popt[1]), float(err[1]), int(x.size),
                   float(redchi2))


def compare_bare(results: Iterable[Mapping[str, Any]], params: ModelParams = PAPER
                 ) -> list[dict[str, float]]:
    """Bare-incline runs against μ(I): tan θ of the run vs μ(I_b) of the paper's beads.

    For each run, I_b is the Bagnold basal inertial number of its measured U and h
    (:func:`~pillarflow.physics.rheology.bagnold_inertial_number`, d = its grain size);
    at steady state the DEM's own μ_b = tan θ (the weight carried by the base), to compare
    with the paper's μ(I_b) (θ1 = 22.2°, θ2 = 36.6°, I0 = 0.35).
    """
    out = []
    fr = params.friction
    for r in results:
        if r.get("n_pillars", 0):
            continue
        theta = math.radians(float(r["theta_deg"]))
        d = float(r.get("grain_diameter_m", params.grains.diameter_m))
        h = float(r["h_over_d"]) * d
        i_b = float(bagnold_inertial_number(float(r["U_m_s"]), h, theta_rad=theta,
                                            grain_diameter_m=d, phi=float(r["phi"]),
                                            g_m_s2=params.setup.g_m_s2))
        mu_paper = float(mu_of_i(i_b, mu1=fr.mu1, mu2=fr.mu2, i0=fr.i0))
        out.append({"theta_deg": float(r["theta_deg"]), "h_over_d": float(r["h_over_d"]),
                    "I_b": i_b, "mu_dem": math.tan(theta), "mu_paper": mu_paper,
                    "basal_mu_measured": (float(r["basal_shear_stress_Pa"])
                                          / float(r["driving_stress_Pa"]) * math.tan(theta)),
                    "steady": bool(r["steady"])})
    return out


@dataclass(frozen=True)
class MuIFit:
    """The DEM grains' own μ(I) law from steady bare-incline runs, with 1σ errors.

    NaN errors when there are no more runs than parameters (an exact fit).
    """

    theta1_deg: float
    theta1_err_deg: float
    theta2_deg: float
    theta2_err_deg: float
    i0: float
    i0_err: float
    n_runs: int
    redchi2: float

    def to_dict(self) -> dict[str, Any]:
        fr = PAPER.friction
        return {"theta1_deg": self.theta1_deg, "theta1_err_deg": self.theta1_err_deg,
                "theta2_deg": self.theta2_deg, "theta2_err_deg": self.theta2_err_deg,
                "i0": self.i0, "i0_err": self.i0_err, "n_runs": self.n_runs,
                "redchi2": self.redchi2, "paper_theta1_deg": math.degrees(fr.theta1_rad),
                "paper_theta2_deg": math.degrees(fr.theta2_rad), "paper_i0": fr.i0}


def fit_mu_of_i(results: Iterable[Mapping[str, Any]], params: ModelParams = PAPER) -> MuIFit:
    """Fit μ(I) = μ1 + (μ2 − μ1)/(1 + I0/I) to steady bare runs: tan θ against I_b.

    At steady state the base carries the whole weight, so μ_b = tan θ, and the Bagnold
    basal inertial number I_b of each run's U and h
    (:func:`~pillarflow.physics.rheology.bagnold_inertial_number`) is where the grains'
    μ(I) takes that value (Jop, Forterre & Pouliquen 2006; the paper's Eq. for U uses the
    same I_b). Needs ≥ 3 steady, flowing bare runs at different slopes; θ1 = atan μ1,
    θ2 = atan μ2 (errors by linear propagation).
    """
    rows = [r for r in compare_bare(results, params) if r["steady"] and r["I_b"] > 0]
    if len({r["theta_deg"] for r in rows}) < 3:
        raise ParameterError(f"fit_mu_of_i needs >= 3 steady flowing bare runs at different "
                             f"slopes; got {len(rows)}")
    i_b = np.array([r["I_b"] for r in rows])
    mu = np.array([r["mu_dem"] for r in rows])

    def resid(p: np.ndarray) -> np.ndarray:
        return mu_of_i(i_b, mu1=p[0], mu2=p[0] + p[1], i0=p[2]) - mu

    from ..fitting.core import covariance, solve

    out = solve(resid, [0.4, 0.3, 0.3], [0.0, 1e-6, 1e-6], [2.0, 5.0, 50.0],
                [0.1, 0.1, 0.1], what="DEM mu(I) fit")
    cov, redchi2, _ = covariance(out.jac, out.chi2, i_b.size, weighted=False)
    mu1, dmu, i0 = (float(v) for v in out.x)
    # errors of μ1, μ2 = μ1 + Δμ and I0 from the covariance of (μ1, Δμ, I0)
    jac = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    c = jac @ cov @ jac.T
    err = np.sqrt(np.diag(c)) if np.all(np.isfinite(c)) else np.full(3, math.nan)
    mu2 = mu1 + dmu
    return MuIFit(math.degrees(math.atan(mu1)), math.degrees(err[0] / (1 + mu1**2)),
                  math.degrees(math.atan(mu2)), math.degrees(err[1] / (1 + mu2**2)),
                  i0, float(err[2]), int(i_b.size), float(redchi2))


#: the default campaign: (θ [deg], h/d, χ [cm⁻²]) — Fr spread for the β, C_d regression
DEFAULT_CAMPAIGN: tuple[tuple[float, float, float], ...] = (
    (24.0, 10.0, 1.0), (27.0, 10.0, 1.0), (30.0, 10.0, 1.0), (33.0, 10.0, 1.0),
    (24.0, 10.0, 0.0), (27.0, 10.0, 0.0), (30.0, 10.0, 0.0),
)


def campaign_cost(*, n_grains: int, steps: int, atom_steps_per_s: float) -> float:
    """Wall time [s] of one run: grains × steps / speed."""
    return n_grains * steps / atom_steps_per_s
