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

from .._fs import read_text
from ..errors import DataFormatError, ParameterError
from ..params import PAPER, ModelParams
from ..physics.rheology import bagnold_inertial_number, mu_of_i

PAPER_BETA = (1.5, 0.1)
PAPER_CD = (3.0, 1.0)
#: field values of MoT-Voellmy's forest model (NGI): Δμ = 1.25 cos θ nD h, Δk = 0.5 c_D ...
#: read as β ≈ 1.25 and C_d ≈ 0.5 (issue #13 of this project quotes them)
MOT_VOELLMY_BETA, MOT_VOELLMY_CD = 1.25, 0.5


@dataclass(frozen=True)
class DragFit:
    """β and C_d from F/(ρ g h² D cos θ) = β + C_d Fr², with their uncertainties.

    Attributes
    ----------
    beta, cd : float
        Least-squares intercept and slope.
    beta_std, cd_std : float
        1σ standard errors from the covariance scaled by the reduced χ² of the residuals
        (unweighted fit: the run-to-run scatter sets the error). NaN when ``dof = 0``.
    dof : int
        Degrees of freedom, ``n_runs − 2``. With ``dof < 4`` the standard errors rest on
        so few residuals that they are themselves uncertain by ≳ 35 % (the relative
        error of a standard deviation from k residuals is ≈ 1/√(2k)); ``note`` says so.
    beta_ci95, cd_ci95 : tuple of float
        2.5–97.5 % percentiles of a bootstrap over runs (runs resampled with replacement,
        resamples with fewer than 3 distinct Fr dropped); NaN with fewer than 4 runs.
    """

    beta: float
    beta_std: float
    cd: float
    cd_std: float
    n_runs: int
    dof: int
    redchi2: float
    beta_ci95: tuple[float, float] = (math.nan, math.nan)
    cd_ci95: tuple[float, float] = (math.nan, math.nan)
    n_boot: int = 0

    @property
    def beta_err(self) -> float:  # older name
        return self.beta_std

    @property
    def cd_err(self) -> float:  # older name
        return self.cd_std

    @property
    def note(self) -> str:
        if self.dof == 0:
            return (f"{self.n_runs} runs for 2 parameters: an exact fit, no standard errors")
        if self.dof < 4:
            return (f"{self.dof} degree(s) of freedom: the standard errors rest on "
                    f"{self.dof} residual(s) and are themselves uncertain by about "
                    f"{100 / math.sqrt(2 * self.dof):.0f} %")
        return ""

    def to_dict(self) -> dict[str, Any]:
        return {"beta": self.beta, "beta_std": self.beta_std, "cd": self.cd,
                "cd_std": self.cd_std, "dof": self.dof, "n_runs": self.n_runs,
                "redchi2": self.redchi2, "beta_ci95": list(self.beta_ci95),
                "cd_ci95": list(self.cd_ci95), "n_boot": self.n_boot, "note": self.note,
                "beta_err": self.beta_std, "cd_err": self.cd_std,
                "paper_beta": PAPER_BETA[0], "paper_beta_err": PAPER_BETA[1],
                "paper_cd": PAPER_CD[0], "paper_cd_err": PAPER_CD[1],
                "mot_voellmy_beta": MOT_VOELLMY_BETA, "mot_voellmy_cd": MOT_VOELLMY_CD,
                "beta_sigma_from_paper": _sigma(self.beta, self.beta_std, *PAPER_BETA),
                "cd_sigma_from_paper": _sigma(self.cd, self.cd_std, *PAPER_CD)}


def _sigma(v: float, e: float, ref: float, ref_e: float) -> float:
    tot = math.hypot(e, ref_e) if math.isfinite(e) else ref_e
    return (v - ref) / tot


RESULT_RANGES: dict[str, tuple[float, float]] = {
    "Fr": (0.0, 1e3),
    "F_pillar_normalised": (0.0, 1e6),
}
"""Closed ranges of a run's numbers the calibration fits (a Froude number and the force per
pillar F/(ρ g h² D cos θ): non-negative, finite; 1e6 is far above any granular drag)."""


def _result_file(p: str | Path) -> Path:
    path = Path(p)
    return path / "result.json" if path.is_dir() else path


def unique_runs(paths: Iterable[str | Path]) -> tuple[list[str | Path], list[str]]:
    """The run directories (or result files) with repeats left out, and a note per repeat.

    A run given twice (the same path, a link to it, or a copy of its ``result.json``:
    same SHA-256) would be counted twice by the fits; it is kept once.
    """
    import hashlib

    kept: list[str | Path] = []
    notes: list[str] = []
    seen: dict[str, str] = {}
    for p in paths:
        f = _result_file(p)
        try:
            digest = hashlib.sha256(f.read_bytes()).hexdigest() if f.is_file() else \
                str(f.resolve())
        except OSError:
            digest = str(f.resolve())
        if digest in seen:
            notes.append(f"{str(p)!r} is the same run as {seen[digest]!r} (same "
                         f"{'file' if not f.is_file() else 'result.json contents'}); "
                         "counted once")
            continue
        seen[digest] = str(p)
        kept.append(p)
    return kept, notes


def _check_numbers(doc: dict[str, Any], path: Path) -> None:
    for key, (low, high) in RESULT_RANGES.items():
        v = doc.get(key)
        if v is None:
            continue
        if (key == "F_pillar_normalised" and not doc.get("n_pillars")
                and isinstance(v, float) and math.isnan(v)):
            continue  # a bare run has no force per pillar (NaN; the fits leave it out)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and low <= v <= high):
            raise DataFormatError(f"{str(path)!r}: {key} = {v!r:.40} is not a valid result; "
                                  f"valid range: {low:g} <= {key} <= {high:g}")


def load_results(paths: Iterable[str | Path]) -> list[dict[str, Any]]:
    """Read ``result.json`` of run directories (or the JSON files themselves); their Froude
    numbers and normalised forces must be finite and in :data:`RESULT_RANGES`."""
    out = []
    for p in paths:
        path = _result_file(p)
        try:
            doc = json.loads(read_text(path, "DEM result"))
            if not isinstance(doc, dict):
                raise DataFormatError(f"{str(path)!r} is not a DEM result (a JSON object)")
            config = path.parent / "config.json"
            if "contact" not in doc and config.exists():  # older runs: from their config
                doc["contact"] = json.loads(config.read_text())["config"]["contact"]
        except (OSError, json.JSONDecodeError, KeyError, TypeError, RecursionError) as exc:
            raise DataFormatError(f"cannot read a DEM result from {str(path)!r}: "
                                  f"{' '.join(str(exc).split())[:120]}") from None
        _check_numbers(doc, path)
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


def _line_fit(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Unweighted straight line y = p0 + p1 x: parameters, covariance scaled by the reduced
    χ² (NaN when there are no residual degrees of freedom), reduced χ²."""
    a = np.column_stack([np.ones_like(x), x])
    popt, *_ = np.linalg.lstsq(a, y, rcond=None)
    r = y - a @ popt
    dof = x.size - 2
    redchi2 = float(r @ r) / dof if dof > 0 else math.nan
    cov = np.linalg.inv(a.T @ a) * redchi2 if dof > 0 else np.full((2, 2), math.nan)
    return popt, cov, redchi2


def fit_drag(results: Iterable[Mapping[str, Any]], *, steady_only: bool = True,
             n_boot: int = 2000, seed: int = 0) -> DragFit:
    """Straight-line fit of F/(ρ g h² D cos θ) against Fr² over the runs with pillars
    (the steady ones by default): intercept β, slope C_d (paper Eq. 6 per pillar).

    Needs ≥ 2 runs at different Fr; standard errors need ≥ 3 (``dof ≥ 1``); the bootstrap
    over runs needs ≥ 4.
    """
    x, y = drag_points(results, steady_only=steady_only)
    if x.size < 2 or np.ptp(x) == 0:
        raise ParameterError(f"fit_drag needs >= 2 steady runs with pillars at different Fr; "
                             f"got {x.size}")
    popt, cov, redchi2 = _line_fit(x, y)
    err = np.sqrt(np.diag(cov))
    ci_b, ci_c, kept = (math.nan, math.nan), (math.nan, math.nan), 0
    if x.size >= 4 and n_boot > 0:
        rng = np.random.default_rng(seed)
        draws = []
        for idx in rng.integers(0, x.size, size=(n_boot, x.size)):
            if np.unique(x[idx]).size < 3:
                continue
            draws.append(_line_fit(x[idx], y[idx])[0])
        if draws:
            d = np.asarray(draws)
            kept = d.shape[0]
            ci_b = tuple(float(v) for v in np.percentile(d[:, 0], [2.5, 97.5]))
            ci_c = tuple(float(v) for v in np.percentile(d[:, 1], [2.5, 97.5]))
    return DragFit(float(popt[0]), float(err[0]), float(popt[1]), float(err[1]), int(x.size),
                   int(x.size - 2), float(redchi2), ci_b, ci_c, kept)


def arrangement_label(result: Mapping[str, Any]) -> str:
    """``lattice 0°``, ``lattice 45°`` or ``random`` (with its seed) of a run with pillars;
    runs stored before these labels existed were aligned lattices (``lattice 0°``)."""
    kind = str(result.get("arrangement", "lattice"))
    if kind == "random":
        return f"random (seed {result.get('seed', '?')})"
    return f"lattice {float(result.get('orientation_deg', 0.0)):g}°"


#: quantities of the arrangement table: (result key, its within-run standard error key)
ARRANGEMENT_QUANTITIES = (("U_reduced", "U_reduced_stderr"), ("h_over_d", "h_over_d_stderr"),
                          ("F_pillar_N", "F_pillar_N_stderr"),
                          ("F_pillar_normalised", "F_pillar_normalised_stderr"),
                          ("forest_share", "forest_share_stderr"), ("Fr", None))


def _forest_share(r: Mapping[str, Any]) -> float | None:
    """The pillars' share of the down-slope weight, τ_f/(ρ g h sin θ), of a result (older
    results: from their stored stresses)."""
    if r.get("forest_share") is not None:
        return float(r["forest_share"])
    if r.get("forest_stress_Pa") is not None and r.get("driving_stress_Pa"):
        return float(r["forest_stress_Pa"]) / float(r["driving_stress_Pa"])
    return None


def _mean_ci95(values: np.ndarray, stderrs: np.ndarray) -> tuple[float, float, str]:
    """Mean and 95 % half-width: over runs (Student t, n − 1 dof) when there are ≥ 2,
    else 1.96 × the run's within-run block standard error (NaN if it has none)."""
    from scipy.stats import t as student_t

    n = values.size
    mean = float(values.mean())
    if n >= 2:
        return mean, float(student_t.ppf(0.975, n - 1) * values.std(ddof=1) / math.sqrt(n)), \
            f"runs (t, {n - 1} dof)"
    se = float(stderrs[0]) if stderrs.size and stderrs[0] is not None else math.nan
    return mean, 1.96 * se, "within-run blocks"


def arrangement_table(results: Iterable[Mapping[str, Any]], *, steady_only: bool = True,
                      cd: float | None = None) -> list[dict[str, Any]]:
    """Per arrangement at each (χ, θ): U, h, force per pillar, the forest's share of the
    weight, with 95 % intervals, and the quasi-static coefficient it implies,
    β_eff = F/(ρ g h² D cos θ) − C_d Fr², with C_d from the pooled fit of all runs given
    (or ``cd``).

    Random arrangements of different seeds are pooled into one row ``random``: its
    interval is the seed-to-seed one (Student t over the seeds), which holds both the
    placement's and the flow's fluctuations; a single run's interval is 1.96 × its
    within-run block standard error (:func:`~pillarflow.dem.analysis.block_stderr`;
    ``interval`` says which). ``F_vs_lattice0`` is the relative difference of the force
    per pillar from the aligned lattice at the same χ and θ, with the half-widths
    combined in quadrature (NaN without a lattice-0° row).

    The question it answers (the paper's discussion): does the arrangement change the
    drag at matched χ, h and slope, by more than these intervals?
    """
    runs = [r for r in results if r.get("n_pillars") and r.get("F_pillar_normalised")
            is not None and (r.get("steady") or not steady_only)]
    if cd is None:
        try:
            cd = fit_drag(runs, steady_only=steady_only, n_boot=0).cd
        except ParameterError:
            cd = PAPER_CD[0]
    groups: dict[tuple[float, float, str], list[Mapping[str, Any]]] = {}
    for r in runs:
        label = arrangement_label(r)
        key = (round(float(r["chi_per_cm2"]), 2), round(float(r["theta_deg"]), 2),
               "random" if label.startswith("random") else label)
        groups.setdefault(key, []).append(r)
    rows = []
    for (chi, theta, label), rs in sorted(groups.items()):
        f = np.array([float(r["F_pillar_normalised"]) for r in rs])
        fr2 = np.array([float(r["Fr"]) ** 2 for r in rs])
        b = f - cd * fr2
        row: dict[str, Any] = {
            "arrangement": label, "chi_per_cm2": chi, "theta_deg": theta, "n_runs": len(rs),
            "seeds": sorted({int(r.get("seed", 1)) for r in rs}),
            "h_over_d_mean": float(np.mean([float(r["h_over_d"]) for r in rs])),
            "Fr_mean": float(np.mean(np.sqrt(fr2))),
            "F_normalised_mean": float(f.mean()),
            "F_normalised_std": float(f.std(ddof=1)) if f.size > 1 else math.nan,
            "beta_eff_mean": float(b.mean()),
            "beta_eff_std": float(b.std(ddof=1)) if b.size > 1 else math.nan,
            "cd_used": float(cd)}
        for key, err_key in ARRANGEMENT_QUANTITIES:
            vals = [(_forest_share(r) if key == "forest_share" else r.get(key)) for r in rs]
            if any(v is None for v in vals):
                continue
            errs = np.array([float(r[err_key]) if err_key and r.get(err_key) is not None
                             else math.nan for r in rs])
            mean, half, how = _mean_ci95(np.array(vals, dtype=float), errs)
            row[f"{key}_mean"] = mean
            row[f"{key}_ci95"] = [mean - half, mean + half]
            row["interval"] = how
        rows.append(row)
    for row in rows:
        ref = next((r for r in rows if r["arrangement"] == "lattice 0°"
                    and r["chi_per_cm2"] == row["chi_per_cm2"]
                    and r["theta_deg"] == row["theta_deg"]), None)
        row["F_vs_lattice0"] = [math.nan, math.nan, math.nan]
        if ref is not None and "F_pillar_N_mean" in row and "F_pillar_N_mean" in ref:
            m, m0 = row["F_pillar_N_mean"], ref["F_pillar_N_mean"]
            h = (row["F_pillar_N_ci95"][1] - m) / m
            h0 = (ref["F_pillar_N_ci95"][1] - m0) / m0
            rel = m / m0 - 1.0
            half = (1 + rel) * math.hypot(h, h0)
            row["F_vs_lattice0"] = [rel, rel - half, rel + half]
    return rows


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


#: LAMMPS throughput measured in this project's stored campaign (``docs/data/dem_campaign``:
#: one MPI rank per run, two shared cores), atom-steps/s (lowest, median, highest) by the
#: grains' rolling resistance μ_r; rolling resistance halves the speed.
#: ``tests/dem/test_calibrate.py`` recomputes these from the stored results.
MEASURED_ATOM_STEPS_PER_S: dict[float, tuple[float, float, float]] = {
    0.1: (0.842e6, 2.06e6, 4.21e6),
    0.0: (6.54e6, 7.15e6, 7.75e6),
}
#: LAMMPS steps (settling included) a run of that campaign needed to settle, reach a steady
#: state and sample it, or to reach its limit: 1.4–1.5·10⁶ for the flowing runs
TYPICAL_STEPS = 1_500_000


def measured_throughput(results: Iterable[Mapping[str, Any]]
                        ) -> dict[float, tuple[float, float, float]]:
    """(lowest, median, highest) ``atom_steps_per_s`` of finished runs, by μ_r."""
    by: dict[float, list[float]] = {}
    for r in results:
        v = r.get("atom_steps_per_s")
        if v:
            mu_r = float((r.get("contact") or {}).get("rolling_friction", 0.0))
            by.setdefault(mu_r, []).append(float(v))
    return {k: (min(v), float(np.median(v)), max(v)) for k, v in sorted(by.items())}


def run_cost_s(n_grains: int, *, rolling_friction: float, max_steps: int,
               throughput: Mapping[float, tuple[float, float, float]] | None = None,
               atom_steps_per_s: float | None = None) -> tuple[float, float, float]:
    """Wall time [s] of one run (fastest, median, slowest): grains × steps / throughput,
    with steps = min(max_steps, :data:`TYPICAL_STEPS`) and the throughput measured for
    the nearest μ_r (or one given ``atom_steps_per_s``)."""
    steps = min(int(max_steps), TYPICAL_STEPS)
    if atom_steps_per_s is not None:
        if not atom_steps_per_s > 0:
            raise ParameterError(f"atom_steps_per_s = {atom_steps_per_s!r} must be > 0")
        t = n_grains * steps / atom_steps_per_s
        return (t, t, t)
    table = dict(throughput or MEASURED_ATOM_STEPS_PER_S)
    key = min(table, key=lambda k: abs(k - rolling_friction))
    lo, mid, hi = table[key]
    return (n_grains * steps / hi, n_grains * steps / mid, n_grains * steps / lo)
