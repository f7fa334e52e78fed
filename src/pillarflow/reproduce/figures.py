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
from ..viz.fit_plots import (
    densities,
    density_style,
    plot_flow_fit,
    plot_hstop_fit,
    plot_scaling_fit,
)
from ..viz.lab_plots import plot_runs
from .pipeline import CampaignOutputs


def _figure(*size: float) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _column(rows: Sequence[dict[str, Any]], key: str) -> np.ndarray:
    return np.array([np.nan if r.get(key) is None else float(r[key]) for r in rows])


def slope_series_mask(rows: Sequence[dict[str, Any]], series_of: dict[str, str]
                      ) -> np.ndarray:
    """Rows of the slope series (h ≈ 10 d): a row belongs to it when one of its runs
    (``run_ids``) was planned in that series; the 29.5° thickness series is left out."""
    out = []
    for r in rows:
        ids = [i for i in str(r.get("run_ids") or "").split(";") if i]
        out.append(any(series_of.get(i) == "slope" for i in ids))
    return np.array(out, dtype=bool)


def plot_slope_series(rows: Sequence[dict[str, Any]], *, h_over_d: float = 10.0,
                      slope_rows: np.ndarray | None = None) -> Figure:
    """(a) Q̃ and (b) h/d against θ at h ≈ 10 d, per density (paper Fig. 4).

    ``slope_rows`` marks the rows of the slope series (:func:`slope_series_mask`); without
    it, rows within 6 % of ``h_over_d`` are taken.
    """
    fig = _figure(10.0, 4.0)
    ax_a, ax_b = fig.subplots(1, 2)
    chi = _column(rows, "chi_per_cm2")
    th = _column(rows, "theta_deg")
    hd = _column(rows, "h_over_d")
    q = _column(rows, "Q_tilde")
    qs = _column(rows, "Q_tilde_std")
    sel = (np.abs(hd - h_over_d) < 0.06 * h_over_d) if slope_rows is None else slope_rows
    for i, c in enumerate(densities(chi)):
        m = sel & (np.abs(chi - c) <= 1e-6) & np.isfinite(q)
        col, mk = density_style(float(c), i)
        ax_a.errorbar(th[m], q[m], yerr=qs[m], fmt=mk, color=col, mfc="none",
                      label=f"χ = {c:g} cm⁻²")
        ax_b.plot(th[m], hd[m], mk, color=col, mfc="none")
    ax_a.set(xlabel="θ (°)", ylabel="Q̃", title="(a) flow rate at h ≈ 10 d")
    ax_b.set(xlabel="θ (°)", ylabel="h/d", title="(b) measured thickness", ylim=(0, None))
    ax_a.legend(fontsize=8)
    return fig


def plot_froude(rows: Sequence[dict[str, Any]], params: ModelParams,
                slope_rows: np.ndarray | None = None) -> Figure:
    """Fr against (a) h/d at 29.5° and (b) θ at h ≈ 10 d (paper Fig. 7), with Fr_c.

    (b) shows the slope series only (``slope_rows``, :func:`slope_series_mask`), not the
    thickness series at 29.5°.
    """
    fig = _figure(10.0, 4.0)
    ax_a, ax_b = fig.subplots(1, 2, sharey=True)
    chi = _column(rows, "chi_per_cm2")
    th = _column(rows, "theta_deg")
    hd = _column(rows, "h_over_d")
    fr = _column(rows, "Fr")
    at_slope = np.abs(th - 29.5) < 0.26
    at_h = (np.abs(hd - 10.0) < 0.6) if slope_rows is None else slope_rows
    for i, c in enumerate(densities(chi)):
        col, mk = density_style(float(c), i)
        m = np.abs(chi - c) <= 1e-6
        ax_a.plot(hd[m & at_slope], fr[m & at_slope], mk, color=col, mfc="none",
                  label=f"χ = {c:g} cm⁻²")
        ax_b.plot(th[m & at_h], fr[m & at_h], mk, color=col, mfc="none")
    fr_c = params.drag.critical_froude
    for ax in (ax_a, ax_b):
        if np.isfinite(fr_c):
            ax.axhline(fr_c, color="0.5", lw=0.8, ls=":")
    ax_a.text(0.02, fr_c, f" $Fr_c = \\sqrt{{\\beta/C_d}}$ = {fr_c:.2f}", va="bottom", fontsize=8,
              transform=ax_a.get_yaxis_transform())
    ax_a.set(xlabel="h/d", ylabel="Fr = U/√(g h cos θ)", title="(a) θ = 29.5°")
    ax_b.set(xlabel="θ (°)", title="(b) h ≈ 10 d")
    ax_a.legend(fontsize=8)
    return fig


def write_figures(out: CampaignOutputs, fig_dir: Path, gate_runs: Sequence[Any] = ()
                  ) -> list[tuple[str, Path]]:
    """Write every figure as PNG; returns (caption, path) in report order."""
    fig_dir.mkdir(parents=True, exist_ok=True)
    series_of = {r.run_id: r.series for r in out.plan.flow_runs}
    slope = slope_series_mask(out.flow_table_rows, series_of)
    steady = [r for r in out.flow_table_rows if r.get("Q_tilde") is not None
              and np.isfinite(float(r["Q_tilde"])) and float(r["Q_tilde"]) > 0]
    slope_fit = slope_series_mask(steady, series_of)  # aligned with out.flow_data
    items: list[tuple[str, Figure, str]] = []
    items.append(("Fig. 2 — stopping thickness h_stop/d against θ for the four forests, "
                  "with the fitted Eq. 1 (θ2, λ shared, θ1 per density); inset: tan θ1(χ) "
                  "and its linear fit.", plot_hstop_fit(out.stop_data, out.stop_fit),
                  "fig2_hstop.png"))
    if gate_runs:
        items.append(("Fig. 3a — scale records M(t) of virtual runs through the gate "
                      "(H = 5.5 mm, χ = 0.51 cm⁻², θ = 28°–32°) with the detected steady "
                      "windows (bands along the curves, drawn for steady runs only); inset: "
                      "Q(t) = dM/dt.", plot_runs(list(gate_runs)),
                      "fig3a_scale_records.png"))
    items.append(("Figs. 3b and 6 — (a) Q̃ against h/d at θ = 29.5°; (b) Q̃/(h/d)⁵ᐟ² "
                  "against θ for the slope series at h ≈ 10 d. Dashed: the C_d = 0 fit "
                  "(Eq. 7); solid: the inertial fit (Eq. 6).",
                  plot_flow_fit(out.flow_data, inertial=out.flow_fit_inertial,
                                noninertial=out.flow_fit_noninertial, slope_rows=slope_fit,
                                slope_h_over_d=10.0),
                  "fig6_flow_rates.png"))
    items.append(("Fig. 4 — (a) Q̃ and (b) measured h/d against θ for the slope series "
                  "(target h = 10 d).",
                  plot_slope_series(out.flow_table_rows, slope_rows=slope),
                  "fig4_slope_series.png"))
    items.append(("Fig. 5 — Pouliquen's scaling: Q̃ against (h/d)³ᐟ² h/h_stop(θ, χ), "
                  "with the slope b fitted on the bare incline.",
                  plot_scaling_fit(out.flow_data, out.scaling_fit,
                                   params=out.stop_fit.params), "fig5_scaling.png"))
    items.append(("Fig. 7 — Froude number against (a) h/d at 29.5° and (b) θ for the slope "
                  "series at h ≈ 10 d; dotted: Fr_c = √(β/C_d) of the truth.",
                  plot_froude(out.flow_table_rows, out.plan.truth, slope_rows=slope),
                  "fig7_froude.png"))
    written = []
    for caption, fig, name in items:
        path = fig_dir / name
        save_figure(fig, path, what="figure", dpi=110)
        written.append((caption, path))
    return written
