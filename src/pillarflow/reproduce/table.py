"""The parameter table of the reproduce report: published (with the paper's error), recovered
± σ with its 95 % interval, and the virtual lab's truth, with a note where they differ.

Names are for people (θ1 (χ = 0.25 cm⁻²), C_d) in :attr:`ParameterRow.label`; the machine
name (``theta1_deg (chi = 0.25 cm^-2)``, ``cd (inertial fit)``) stays in
:attr:`ParameterRow.name`, the key of the JSON summary. Published values and errors come from
:mod:`pillarflow.published` (arXiv:2303.01617).
"""

from __future__ import annotations

import html
import math
from typing import Any

from .. import published
from ..physics import tan_theta1_of_chi
from .pipeline import CampaignOutputs
from .report import ParameterRow


def theta1_note(published_deg: float, truth_deg: float, theta1_0_deg: float,
                alpha: float) -> str:
    """Why the published θ1(χ) and the virtual lab's truth differ ('' when they agree).

    The virtual lab's θ1(χ) is the line tan θ1 = tan θ1(0) + α χ D d with the paper's bare
    plane θ1(0) and the slope α of its Fig. 2 inset (not the inset's intercept 0.404), so
    neither the paper's per-density values nor its fitted line (0.404 + 10.2 χ D d) are the
    truth exactly.
    """
    if abs(published_deg - truth_deg) <= 0.05:
        return ""
    return (f"truth: tan θ1 = tan {theta1_0_deg:g}° + {alpha:g} χDd (the paper's θ1(0) with "
            f"its Fig. 2 inset's slope) gives {truth_deg:.2f}°; the paper's per-density fit "
            f"lies {published_deg - truth_deg:+.2f}° off it")


def _estimate(fit: Any, name: str) -> tuple[float | None, float | None, tuple | None]:
    try:
        e = fit[name]
    except KeyError:
        return None, None, None
    return e.value, (e.std if math.isfinite(e.std) else None), e.ci95


def _chi_text(chi: float) -> str:
    return f"{chi:.2f}".rstrip("0").rstrip(".") if chi else "0"


def parameter_rows(out: CampaignOutputs) -> list[ParameterRow]:
    """The comparison table, in the paper's order (stopping law, then the flow fits)."""
    truth = out.plan.truth
    pub = published
    rows: list[ParameterRow] = []
    per = out.stop_fit.per_density
    for name, unit, true, pv in (("theta2_deg", "°", truth.friction.theta2_deg,
                                  pub.THETA2_DEG),
                                 ("lambda", "–", truth.stopping.lambda_, pub.LAMBDA)):
        v, s, ci = _estimate(per, name)
        rows.append(ParameterRow(name, unit, pv.value, v, s, true, ci, label=pv.symbol,
                                 published_error=pv.error))
    tan0 = truth.friction.mu1
    for item in out.stop_fit.theta1():
        chi = item["chi_per_cm2"]
        true = math.degrees(math.atan(float(tan_theta1_of_chi(
            chi * 1e4, tan_theta1_0=tan0, alpha=truth.stopping.alpha,
            pillar_diameter_m=truth.drag.pillar_diameter_m,
            grain_diameter_m=truth.grains.diameter_m))))
        ci = item.get("theta1_ci95_deg")
        pv = next((p for c, p in pub.THETA1_DEG.items() if abs(c - chi) < 1e-6), None)
        note = "" if pv is None else theta1_note(pv.value, true, truth.friction.theta1_deg,
                                                 truth.stopping.alpha)
        rows.append(ParameterRow(
            f"theta1_deg (chi = {chi:g} cm^-2)", "°", None if pv is None else pv.value,
            item["theta1_deg"], item["theta1_std_deg"], true, tuple(ci) if ci else None,
            label="θ1 (χ = 0)" if chi == 0 else f"θ1 (χ = {_chi_text(chi)} cm⁻²)",
            published_error=None if pv is None else pv.error, note=note,
            # the paper gives every θ1 to 0.1° (22.2, 22.4, 25.0, 26.2)
            published_text=None if pv is None else f"{pv.value:.1f}"))
    law = out.stop_fit.linear_law
    if law is not None:
        for name, true, pv, note in (
                ("alpha", truth.stopping.alpha, pub.ALPHA, ""),
                ("tan_theta1_0", tan0, pub.TAN_THETA1_0,
                 f"truth: tan {truth.friction.theta1_deg:g}° (the bare plane's θ1); the "
                 "paper's value is its line's intercept through its four θ1")):
            v, s, ci = _estimate(law, name)
            rows.append(ParameterRow(name, "–", pv.value, v, s, true, ci, label=pv.symbol,
                                     published_error=pv.error,
                                     note=note if abs(pv.value - true) > 1e-3 * true else ""))
    inert = out.flow_fit_inertial
    # the paper's equation numbers (arXiv:2303.01617, 7 numbered equations): I0 from Eq. 4
    # on the bare plane, β and C_d from the numerical solutions of Eq. 6
    for name, true, pv, how in (("I0", truth.friction.i0, pub.I0, "χ = 0, Eq. 4"),
                                ("beta", truth.drag.beta, pub.BETA, "inertial fit, Eq. 6"),
                                ("cd", truth.drag.cd, pub.CD, "inertial fit, Eq. 6")):
        v, s, ci = _estimate(inert, name)
        rows.append(ParameterRow(f"{name} (inertial fit)", "–", pv.value, v, s, true, ci,
                                 label=f"{pv.symbol} ({how})", published_error=pv.error))
    non = out.flow_fit_noninertial
    v, s, ci = _estimate(non, "beta")
    rows.append(ParameterRow(
        "beta (C_d = 0 fit)", "–", pub.BETA.value, v, s, None, ci,
        label="β (C_d = 0 fit, Eq. 7)", published_error=pub.BETA.error,
        note=f"no truth: the data were made with C_d = {truth.drag.cd:g}"))
    v, s, ci = _estimate(out.scaling_fit, "b")
    rows.append(ParameterRow(
        "b (Pouliquen scaling, chi = 0)", "–", pub.B_POULIQUEN.value, v, s, None, ci,
        label="b (Pouliquen scaling, χ = 0)", published_error=pub.B_POULIQUEN.error,
        note="not a model parameter (no truth); 0.14 is Pouliquen's (1999) value"))
    return rows


def methods_html(out: CampaignOutputs) -> str:
    """The "Method and checks" section: how the errors were obtained, the fits' warnings."""
    flow = out.flow_fit_inertial
    ang = flow.extra.get("angles") or {}
    n_boot = flow.n_boot
    text = (
        "<p>Uncertainties, one treatment for every fit (<code>docs/fitting.md</code>), the "
        "same as <code>pillarflow fit</code>: the flow fits read <code>flow.csv</code> with "
        "its <code>Q_tilde_std</code>; weights inconsistent with the scatter (χ² test at "
        "p = 0.001) are refused and the fit is unweighted with its covariance scaled by the "
        "reduced χ² (said in the warnings below). θ1 and θ2 are fixed from the stopping fit "
        "as in the paper, and their uncertainty "
        f"(σ(θ1) = {ang.get('theta1_std_deg', float('nan')):.2g}°, "
        f"σ(θ2) = {ang.get('theta2_std_deg', float('nan')):.2g}°, with their covariance) is "
        "carried into I0, β and C_d through both routes: the covariance adds the "
        "delta-method term, and each of the "
        f"{n_boot} residual-bootstrap resamples refits with its own (θ1, θ2) drawn from the "
        "stopping fit's bootstrap; Pouliquen's b carries the stopping law's uncertainty "
        "(θ1(0), θ2, λ) the same way, each resample recomputing h_stop with its own law. "
        "So σ and the 95 % interval carry the same errors; where the "
        "interval is not ≈ ±1.96 σ the estimate's distribution is skewed (a nonlinear "
        "model, a parameter near a bound). The same numbers come from "
        f"<code>pillarflow fit flow flow.csv --stopping stopping.csv --n-boot {n_boot} "
        f"--seed {flow.seed}</code> (and <code>fit scaling</code> with the same flags) and "
        f"<code>pillarflow fit hstop stopping.csv --n-boot "
        f"{n_boot} --seed {flow.seed}</code>. <code>fits.json</code> holds every fit's "
        "parameter names, values, standard errors and full covariance.</p>")
    dep = [r for r in out.stop_rows if "deposit_over_d" in r]
    rel = [abs(r["deposit_over_d"] / r["true_hstop_over_d"] - 1) for r in dep
           if r["true_hstop_over_d"] > 0]
    if rel:
        text += (f"<p>Check of the dynamics: the deposit left after a layer of 1.5 h_stop "
                 f"drains with the supply closed lies within {100 * max(rel):.1f} % of the "
                 "static threshold (below it: the draining layer still moves when it "
                 "reaches h_stop).</p>")
    warns = list(out.stop_fit.warnings) + list(out.flow_fit_inertial.warnings) + list(
        out.flow_fit_noninertial.warnings) + list(out.scaling_fit.warnings)
    if warns:
        text += ("<p>Fit warnings:</p><ul>"
                 + "".join(f"<li>{html.escape(w)}</li>" for w in dict.fromkeys(warns))
                 + "</ul>")
    return text
