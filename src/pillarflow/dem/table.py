"""The calibration over finished DEM runs and its table, the campaign plan and its cost.

The library side of ``pillarflow dem calibrate`` (the CLI module only parses flags and
prints): :func:`calibration` fits the drag law and the grains' μ(I) over runs of one contact
model and returns the ``--json`` document, :func:`calibration_lines` the text table,
:func:`plan_rows` and :func:`plan_lines` the default campaign with each run's cost, and
:func:`write_figures` the drag and profile figures. The paper's values quoted beside the fits
come from :mod:`pillarflow.published`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .._fs import check_writable, save_figure
from ..errors import ParameterError
from ..published import BETA, CD, I0, THETA1_DEG, THETA2_DEG

#: MoT-Voellmy's drag coefficients, quoted beside the fit for comparison
MOT_VOELLMY = {"beta": 1.25, "cd": 0.5}


def _optional(fit: Any, results: Sequence[dict]) -> dict | None:
    """``fit(results).to_dict()``, or None when there are too few suitable runs."""
    try:
        return fit(results).to_dict()
    except ParameterError:
        return None


def mixed_contacts(results: Sequence[dict]) -> bool:
    """True when the runs do not share one contact model (no joint fit is made then)."""
    return len({json.dumps(r.get("contact"), sort_keys=True) for r in results}) > 1


def calibration(dirs: Sequence[Path], results: Sequence[dict], *,
                include_unsteady: bool) -> dict[str, Any]:
    """The ``dem calibrate`` document: drag fit, μ(I) fit, bare runs against μ(I), labels."""
    from .calibrate import (
        arrangement_label,
        arrangement_table,
        compare_bare,
        fit_drag,
        fit_mu_of_i,
    )

    mixed = mixed_contacts(results)

    def drag_fit(runs: Sequence[dict]) -> Any:
        return fit_drag(runs, steady_only=not include_unsteady)

    doc: dict[str, Any] = {
        "drag": None if mixed else _optional(drag_fit, results),
        "mu_of_I": None if mixed else _optional(fit_mu_of_i, results),
        "bare_vs_mu_of_I": compare_bare(results), "runs": [str(d) for d in dirs],
        "include_unsteady": bool(include_unsteady),
        "steady": [bool(r["steady"]) for r in results]}
    # per arrangement, χ and θ: U, h, force per pillar, forest share with 95 % intervals
    # (a list, empty without runs with pillars; null for runs of mixed contact models)
    doc["arrangement"] = (None if mixed else
                          arrangement_table(results, steady_only=not include_unsteady))
    doc["arrangement_labels"] = sorted({arrangement_label(r).split(" (")[0]
                                        for r in results if r.get("n_pillars")})
    return doc


def calibration_lines(doc: dict[str, Any], dirs: Sequence[Path], results: Sequence[dict]
                      ) -> list[str]:
    """The text table of :func:`calibration`'s document, one line per item."""
    lines = ["run                              μ_r   e     θ[°]  χ[cm⁻²]  steady  h/d    φ      "
             "U[√gd]  Fr     F/ρgh²Dcosθ  u_s/U  budget"]
    for path, r in zip(dirs, results, strict=True):
        def num(key: str, r: dict = r) -> float:
            v = r.get(key)
            return math.nan if v is None else float(v)

        name = path.name if path.is_dir() or path.name != "result.json" else path.parent.name
        c = r.get("contact") or {}
        lines.append(
            f"{name[-32:]:32s} {c.get('rolling_friction', math.nan):<5.3g} "
            f"{c.get('restitution', math.nan):<4.2g} {r['theta_deg']:5.1f} "
            f"{r['chi_per_cm2']:6.2f}   "
            f"{'yes' if r['steady'] else 'no ':3s}   {r['h_over_d']:5.2f} {r['phi']:.3f}  "
            f"{num('U_reduced'):6.3f}  {r['Fr']:.3f}  {num('F_pillar_normalised'):9.3f}  "
            f"{num('u_surface_over_U'):5.2f}  "
            f"{r['momentum_balance_rel_error']:+.3f}")
    d = doc["drag"]
    if d is None:
        lines.append("beta, C_d: not fitted (needs >= 2 steady runs with pillars at different "
                     "Fr; see --include-unsteady)")
    else:
        lines.append(f"beta = {d['beta']:.3g} ± {d['beta_std']:.2g}  (paper {BETA.text()}; "
                     f"MoT-Voellmy {MOT_VOELLMY['beta']:g})")
        lines.append(f"C_d  = {d['cd']:.3g} ± {d['cd_std']:.2g}  (paper {CD.text()}; "
                     f"MoT-Voellmy {MOT_VOELLMY['cd']:g})")
        lines.append(f"fit over {d['n_runs']} "
                     f"{'runs' if doc['include_unsteady'] else 'steady runs'}, "
                     f"{d['dof']} degree(s) of freedom, reduced chi2 = {d['redchi2']:.3g}")
        if d["n_boot"]:
            lines.append(f"bootstrap over runs (95 %): beta in [{d['beta_ci95'][0]:.3g}, "
                         f"{d['beta_ci95'][1]:.3g}], C_d in [{d['cd_ci95'][0]:.3g}, "
                         f"{d['cd_ci95'][1]:.3g}] ({d['n_boot']} resamples)")
        if d["note"]:
            lines.append(f"note: {d['note']}")
    for a in doc.get("arrangement") or []:
        lines.append(_arrangement_line(a))
    m = doc["mu_of_I"]
    if m is not None:
        lines.append(f"DEM mu(I): theta1 = {m['theta1_deg']:.2f}°, theta2 = "
                     f"{m['theta2_deg']:.2f}°, I0 = {m['i0']:.3g}  (paper "
                     f"{THETA1_DEG[0.0].text()}°, {THETA2_DEG.text()}°, {I0.text()})")
    for b in doc["bare_vs_mu_of_I"]:
        lines.append(f"bare θ = {b['theta_deg']:g}°: I_b = {b['I_b']:.3g}, tanθ = "
                     f"{b['mu_dem']:.3f}, paper μ(I_b) = {b['mu_paper']:.3f}"
                     f"{'' if b['steady'] else '  (not steady)'}")
    return lines


def _arrangement_line(a: dict[str, Any]) -> str:
    """One row of the arrangement table: means with their 95 % intervals."""
    def ci(key: str, fmt: str, scale: float = 1.0) -> str:
        if f"{key}_mean" not in a:
            return "?"
        m = a[f"{key}_mean"] * scale
        lo, hi = (v * scale for v in a[f"{key}_ci95"])
        half = (hi - lo) / 2
        return f"{m:{fmt}}" + ("" if math.isnan(half) else f" ± {half:{fmt}}")

    rel = a.get("F_vs_lattice0", [math.nan] * 3)
    vs = "" if math.isnan(rel[0]) or a["arrangement"] == "lattice 0°" else \
        f", F vs lattice 0°: {100 * rel[0]:+.1f} % [{100 * rel[1]:+.1f}, {100 * rel[2]:+.1f}]"
    return (f"arrangement {a['arrangement']:12s} chi = {a['chi_per_cm2']:g}, θ = "
            f"{a['theta_deg']:g}°: {a['n_runs']} run(s); U = {ci('U_reduced', '.3f')} √(gd), "
            f"h/d = {ci('h_over_d', '.2f')}, F = {ci('F_pillar_N', '.3f', 1e3)} mN, "
            f"F/(ρgh²D cosθ) = {ci('F_pillar_normalised', '.3f')}, forest share = "
            f"{ci('forest_share', '.3f')}, beta_eff = {a['beta_eff_mean']:.3f} "
            f"(C_d = {a['cd_used']:.3g}); 95 % over {a.get('interval', '?')}{vs}")


def plan_rows(points: Sequence[tuple[Any, dict[str, Any]]], *, nprocs: int, max_steps: int,
              campaign_dir: Path, runs: Sequence[Path] = (),
              speed: float | None = None) -> dict[str, Any]:
    """The default campaign with each run's cost from measured throughput (``--plan``).

    ``points`` holds (planned run, :func:`~pillarflow.dem.launch.cell_point` keyword
    arguments) pairs. The cost comes from ``speed`` [atom-steps/s] if given, else from the
    throughput of the finished ``runs``, else from the stored campaign's (docs/dem.md).
    """
    from .calibrate import load_results, measured_throughput, run_cost_s
    from .inputs import build_system
    from .launch import cell_point

    basis = measured_throughput(load_results(runs)) if runs else None
    if speed is not None and not speed > 0:
        raise ParameterError(f"--speed = {speed!r} must be > 0 atom-steps/s")
    rows = []
    for planned, kwargs in points:
        cfg, _, _ = cell_point(**kwargs)
        n = build_system(cfg).n_free
        lo, mid, hi = run_cost_s(n, rolling_friction=cfg.contact.rolling_friction,
                                 max_steps=max_steps, throughput=basis,
                                 atom_steps_per_s=speed)
        rows.append({"group": planned.group, "name": planned.name,
                     "theta_deg": planned.theta_deg, "h_over_d": planned.h_over_d,
                     "chi_per_cm2": planned.chi_per_cm2, "n_grains": n,
                     "max_steps": max_steps, "estimated_wall_s": mid,
                     "estimated_wall_s_range": [lo, hi],
                     "command": " ".join(["pillarflow dem run", *planned.flags(), "--np",
                                          str(nprocs), "--out",
                                          f"{campaign_dir}/{planned.name}", "--json"])})
    total = sum(r["estimated_wall_s"] for r in rows)
    total_range = [sum(r["estimated_wall_s_range"][i] for r in rows) for i in (0, 1)]
    source = ("--speed" if speed is not None else
              "the throughput of --runs" if basis else
              "the throughput measured in the stored campaign (docs/dem.md)")
    return {"runs": rows, "estimated_total_wall_s": total,
            "estimated_total_wall_s_range": total_range, "basis": source}


def plan_lines(plan: dict[str, Any]) -> list[str]:
    """The text of :func:`plan_rows`: one command per run with its cost, then the total."""
    lines = []
    for r in plan["runs"]:
        lo, hi = (v / 60 for v in r["estimated_wall_s_range"])
        lines.append(f"{r['command']}    # {r['n_grains']} grains, "
                     f"~{r['estimated_wall_s'] / 60:.0f} min ({lo:.0f}-{hi:.0f})")
    total, (t_lo, t_hi) = plan["estimated_total_wall_s"], plan["estimated_total_wall_s_range"]
    lines.append(f"total ~ {total / 3600:.1f} core-hours ({t_lo / 3600:.1f}-{t_hi / 3600:.1f}), "
                 f"one rank per run, from {plan['basis']}")
    return lines


def write_figures(figure_dir: Path, results: list[dict], *, force: bool, steady_only: bool
                  ) -> list[str]:
    """Write the campaign's figures (profiles, drag); refuse to overwrite existing files."""
    from ..viz.dem_plots import plot_drag, plot_profiles
    from .calibrate import fit_drag

    figure_dir.mkdir(parents=True, exist_ok=True)
    paths = [figure_dir / "profiles.png"]
    figs = [plot_profiles(results)]
    try:
        fit = fit_drag(results, steady_only=steady_only)
    except ParameterError:
        fit = None
    if any(r.get("n_pillars", 0) for r in results):
        paths.append(figure_dir / "drag.png")
        figs.append(plot_drag(results, fit))
    for path in paths:
        check_writable(path, force=force, what="--figure-dir file")
    for path, fig in zip(paths, figs, strict=True):
        save_figure(fig, path, what="--figure-dir file", dpi=120)
    return [str(p) for p in paths]
