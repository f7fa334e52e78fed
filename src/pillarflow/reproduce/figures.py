"""Figures of the reproduce report, in the spirit of the paper's Figs. 2–7.

Figures 2, 3a, 5 and 6 are the plots of the fitting and lab modules (the same a user gets
from ``pillarflow fit … --plot`` and ``pillarflow process … --plot``); Figs. 4 and 7 (the
slope series and the Froude numbers) are drawn here from the tidy flow table.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .._fs import save_figure
from ..params import ModelParams
from ..viz.fit_plots import density_style, plot_flow_fit, plot_hstop_fit, plot_scaling_fit
from ..viz.lab_plots import plot_runs
from .pipeline import CampaignOutputs


def _figure(*size: float) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _column(rows: Sequence[dict[str, Any]], key: str) -> np.ndarray:
    return np.array([np.nan if r.get(key) is None else float(r[key]) for r in rows])


def plot_slope_series(rows: Sequence[dict[str, Any]], *, h_over_d: float = 10.0) -> Figure:
    """(a) Q̃ and (b) h/d against θ at h ≈ 10 d, per density (paper Fig. 4)."""
    fig = _figure(10.0, 4.0)
    ax_a, ax_b = fig.subplots(1, 2)
    chi = _column(rows, "chi_per_cm2")
    th = _column(rows, "theta_deg")
    hd = _column(rows, "h_over_d")
    q = _column(rows, "Q_tilde")
    qs = _column(rows, "Q_tilde_std")
    # the slope series (target h = 10 d; thinner where the forest's Q(h) turns over)
    sel = (np.abs(hd - h_over_d) < 0.06 * h_over_d) | ((chi > 0.75) & (th != 29.5))
    for i, c in enumerate(np.unique(chi)):
        m = sel & (chi == c) & np.isfinite(q)
        col, mk = density_style(float(c), i)
        ax_a.errorbar(th[m], q[m], yerr=qs[m], fmt=mk, color=col, mfc="none",
                      label=f"χ = {c:g} cm⁻²")
        ax_b.plot(th[m], hd[m], mk, color=col, mfc="none")
    ax_a.set(xlabel="θ (°)", ylabel="Q̃", title="(a) flow rate at h ≈ 10 d")
    ax_b.set(xlabel="θ (°)", ylabel="h/d", title="(b) measured thickness", ylim=(0, None))
    ax_a.legend(fontsize=8)
    return fig


def plot_froude(rows: Sequence[dict[str, Any]], params: ModelParams) -> Figure:
    """Fr against (a) h/d at 29.5° and (b) θ at h ≈ 10 d (paper Fig. 7), with Fr_c."""
    fig = _figure(10.0, 4.0)
    ax_a, ax_b = fig.subplots(1, 2, sharey=True)
    chi = _column(rows, "chi_per_cm2")
    th = _column(rows, "theta_deg")
    hd = _column(rows, "h_over_d")
    fr = _column(rows, "Fr")
    at_slope = np.abs(th - 29.5) < 0.26
    at_h = np.abs(hd - 10.0) < 3.5
    for i, c in enumerate(np.unique(chi)):
        col, mk = density_style(float(c), i)
        m = chi == c
        ax_a.plot(hd[m & at_slope], fr[m & at_slope], mk, color=col, mfc="none",
                  label=f"χ = {c:g} cm⁻²")
        ax_b.plot(th[m & at_h], fr[m & at_h], mk, color=col, mfc="none")
    fr_c = params.drag.critical_froude
    for ax in (ax_a, ax_b):
        if np.isfinite(fr_c):
            ax.axhline(fr_c, color="0.5", lw=0.8, ls=":")
    ax_a.text(0.02, fr_c, f" Fr_c = √(β/C_d) = {fr_c:.2f}", va="bottom", fontsize=8,
              transform=ax_a.get_yaxis_transform())
    ax_a.set(xlabel="h/d", ylabel="Fr = U/√(g h cos θ)", title="(a) θ = 29.5°")
    ax_b.set(xlabel="θ (°)", title="(b) h ≈ 10 d")
    ax_a.legend(fontsize=8)
    return fig


def write_figures(out: CampaignOutputs, fig_dir: Path, gate_runs: Sequence[Any] = ()
                  ) -> list[tuple[str, Path]]:
    """Write every figure as PNG; returns (caption, path) in report order."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    items: list[tuple[str, Figure, str]] = []
    items.append(("Fig. 2 — stopping thickness h_stop/d against θ for the four forests, "
                  "with the fitted Eq. 1 (θ2, λ shared, θ1 per density); inset: tan θ1(χ) "
                  "and its linear fit.", plot_hstop_fit(out.stop_data, out.stop_fit),
                  "fig2_hstop.png"))
    if gate_runs:
        items.append(("Fig. 3a — scale records M(t) of virtual runs through the gate "
                      "(H = 5.5 mm, χ = 0.51 cm⁻², θ = 28°–32°) with the detected steady "
                      "windows; inset: Q(t) = dM/dt.", plot_runs(list(gate_runs)),
                      "fig3a_scale_records.png"))
    items.append(("Figs. 3b and 6 — (a) Q̃ against h/d at θ = 29.5°; (b) Q̃/(h/d)^{5/2} "
                  "against θ. Dashed: the C_d = 0 fit (Eq. 7); solid: the inertial fit "
                  "(Eq. 8).", plot_flow_fit(out.flow_data, inertial=out.flow_fit_inertial,
                                            noninertial=out.flow_fit_noninertial),
                  "fig6_flow_rates.png"))
    items.append(("Fig. 4 — (a) Q̃ and (b) measured h/d against θ at h ≈ 10 d.",
                  plot_slope_series(out.flow_table_rows), "fig4_slope_series.png"))
    items.append(("Fig. 5 — Pouliquen's scaling: Q̃ against (h/d)^{3/2} h/h_stop(θ, χ), "
                  "with the slope b fitted on the bare incline.",
                  plot_scaling_fit(out.flow_data, out.scaling_fit,
                                   params=out.stop_fit.params), "fig5_scaling.png"))
    items.append(("Fig. 7 — Froude number against (a) h/d at 29.5° and (b) θ at h ≈ 10 d; "
                  "dotted: Fr_c = √(β/C_d) of the truth.",
                  plot_froude(out.flow_table_rows, out.plan.truth), "fig7_froude.png"))
    written = []
    for caption, fig, name in items:
        path = fig_dir / name
        save_figure(fig, path, what="figure", dpi=110)
        written.append((caption, path))
    return written
