"""Figures of the fits: data with fitted curves (paper Figs. 2, 5 and 6).

Each function takes data and results and returns a :class:`matplotlib.figure.Figure`
(built with the Agg canvas, no pyplot state); save it with ``fig.savefig(path)``. Colours
and markers per density follow the paper: χ = 0, 0.25, 0.51, 1.00 cm⁻² in RGB (13, 8,
135), (132, 5, 167), (211, 81, 113), (252, 166, 54) with markers o, ^, D, s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..fitting.hstop import hstop_over_d_model
from ..fitting.io import FlowData, StoppingData
from ..fitting.results import FitResult, StoppingFitResult, theta1_name
from ..fitting.scaling import pouliquen_abscissa
from ..params import PAPER, PER_CM2, ModelParams
from ..physics import tan_theta1_of_chi
from ..published import B_POULIQUEN
from ..steady import solve_steady

PAPER_STYLE: dict[float, tuple[tuple[float, float, float], str]] = {
    0.0: ((13 / 255, 8 / 255, 135 / 255), "o"),
    0.25: ((132 / 255, 5 / 255, 167 / 255), "^"),
    0.51: ((211 / 255, 81 / 255, 113 / 255), "D"),
    1.00: ((252 / 255, 166 / 255, 54 / 255), "s"),
}


def density_style(chi_per_cm2: float, index: int = 0) -> tuple[object, str]:
    """(colour, marker) of a density: the paper's for its four, plasma colours otherwise."""
    for c, style in PAPER_STYLE.items():
        if abs(chi_per_cm2 - c) < 1e-6:
            return style
    import matplotlib

    return matplotlib.colormaps["plasma"](0.15 + 0.2 * (index % 4)), "vPX*"[index % 4]


def _figure(*size: float) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def densities(chi_per_cm2: np.ndarray) -> np.ndarray:
    """The distinct densities, merged within 1e-6 cm⁻² (one legend entry per forest)."""
    return np.unique(np.round(np.asarray(chi_per_cm2, dtype=float), 6))


def _same(chi_per_cm2: np.ndarray, c: float) -> np.ndarray:
    return np.abs(np.asarray(chi_per_cm2, dtype=float) - c) <= 1e-6


#: inset positions tried, in axes fractions (x0, y0, width, height)
_INSET_SLOTS = ((0.62, 0.25, 0.34, 0.40), (0.40, 0.50, 0.30, 0.40), (0.62, 0.06, 0.34, 0.36),
                (0.10, 0.08, 0.30, 0.36), (0.36, 0.25, 0.30, 0.40))


def free_slot(ax, x: np.ndarray, y: np.ndarray, slots=_INSET_SLOTS,
              pad: float = 0.03) -> tuple[float, float, float, float]:
    """The inset position (axes fractions) that covers the fewest data points of ``ax``.

    Call after the limits are set; the points (x, y) are in data coordinates.
    """
    ax.get_xlim(), ax.get_ylim()  # apply pending autoscaling before reading the limits
    pts = ax.transLimits.transform(np.column_stack([np.asarray(x, float),
                                                    np.asarray(y, float)]))
    best, best_n = slots[0], None
    for x0, y0, w, h in slots:
        inside = ((pts[:, 0] > x0 - pad) & (pts[:, 0] < x0 + w + pad)
                  & (pts[:, 1] > y0 - pad) & (pts[:, 1] < y0 + h + pad))
        n = int(np.sum(inside))
        if best_n is None or n < best_n:
            best, best_n = (x0, y0, w, h), n
    return best


def plot_hstop_fit(data: StoppingData, result: StoppingFitResult) -> Figure:
    """h_stop/d against θ per density with the fitted curves; inset tan θ1(χ) (Fig. 2)."""
    fig = _figure(6.0, 4.5)
    ax = fig.add_subplot()
    per = result.per_density
    params = per.params
    theta2, lam = per.value("theta2_deg"), per.value("lambda")
    for i, chi in enumerate(result.chi_per_cm2):
        col, mk = density_style(chi, i)
        m = _same(data.chi_per_cm2, chi)
        yerr = None if data.hstop_std_over_d is None else data.hstop_std_over_d[m]
        ax.errorbar(data.theta_deg[m], data.hstop_over_d[m], yerr=yerr, fmt=mk, color=col,
                    mfc="none", label=f"χ = {chi:g} cm⁻²")
        th1 = per.value(theta1_name(chi))
        th = np.linspace(th1 + 0.05, theta2 - 1e-3, 300)
        y = hstop_over_d_model(th, np.tan(np.radians(th1)), theta2, lam, params)
        ax.plot(th, y, "-", color=col)
    ax.set_xlabel("θ (°)")
    ax.set_ylabel("$h_{stop}/d$")
    ax.set_ylim(0, 1.3 * float(np.max(data.hstop_over_d)))
    ax.legend(frameon=False, fontsize=8, loc="upper right")
    # the inset goes where it hides no data point (Fig. 2's inset hid the χ = 1 points);
    # the legend's corner (upper right) is reserved
    slots = [s for s in _INSET_SLOTS if not (s[0] + s[2] > 0.7 and s[1] + s[3] > 0.75)]
    ins = ax.inset_axes(free_slot(ax, data.theta_deg, data.hstop_over_d, slots))
    chis = np.array(result.chi_per_cm2)
    t1 = np.tan(np.radians([per.value(theta1_name(c)) for c in chis]))
    sd = np.array([per[theta1_name(c)].std for c in chis])
    t1_err = np.radians(sd) / np.cos(np.radians([per.value(theta1_name(c)) for c in chis]))**2
    for i, c in enumerate(chis):
        col, mk = density_style(c, i)
        ins.errorbar(c, t1[i], yerr=t1_err[i] if np.isfinite(t1_err[i]) else None, fmt=mk,
                     color=col)
    if result.linear_law is not None:
        law = result.linear_law
        cc = np.linspace(0, chis.max() * 1.05, 50)
        ins.plot(cc, tan_theta1_of_chi(cc * PER_CM2, tan_theta1_0=law.value("tan_theta1_0"),
                                       alpha=law.value("alpha"),
                                       pillar_diameter_m=params.drag.pillar_diameter_m,
                                       grain_diameter_m=params.grains.diameter_m), "k-", lw=1)
        ins.set_title(f"tan θ1 = {law.value('tan_theta1_0'):.3f} + "
                      f"{law.value('alpha'):.3g} χDd", fontsize=7)
    ins.set_xlabel("χ (cm⁻²)", fontsize=7)
    ins.set_ylabel("tan θ1", fontsize=7)
    ins.tick_params(labelsize=6)
    return fig


def _model_q(theta_deg: np.ndarray, h_over_d: np.ndarray, chi: float,
             params: ModelParams) -> np.ndarray:
    sol = solve_steady(np.radians(theta_deg), h_over_d * params.grains.diameter_m,
                       chi * PER_CM2, params=params)
    return np.where(sol.state_code == 0, sol.Q_tilde, np.nan)


def plot_flow_fit(data: FlowData, *, inertial: FitResult | None = None,
                  noninertial: FitResult | None = None, theta_deg: float = 29.5,
                  theta_tol_deg: float = 0.26, slope_rows: np.ndarray | None = None,
                  slope_h_over_d: float | None = None) -> Figure:
    """(a) Q̃ against h/d at θ ≈ ``theta_deg``; (b) Q̃/(h/d)^{5/2} against θ (Fig. 6).

    Dashed lines: the C_d = 0 fit (``noninertial``); solid lines: the inertial fit. In (b)
    the model is drawn at the mean h/d of each density's points. ``slope_rows`` (a boolean
    mask of the rows of the slope series at fixed h, e.g. h ≈ 10 d) restricts (b) to that
    series, so the thickness series at ``theta_deg`` does not pile up in it;
    ``slope_h_over_d`` names that h in the title.
    """
    fig = _figure(10.0, 4.2)
    ax_a, ax_b = fig.subplots(1, 2)
    fits = [(r, ls) for r, ls in ((noninertial, "--"), (inertial, "-")) if r is not None]
    in_b = (np.ones(len(data), dtype=bool) if slope_rows is None
            else np.asarray(slope_rows, dtype=bool))
    for i, chi in enumerate(densities(data.chi_per_cm2)):
        col, mk = density_style(float(chi), i)
        m_all = _same(data.chi_per_cm2, chi)
        at = m_all & (np.abs(data.theta_deg - theta_deg) <= theta_tol_deg)
        m = m_all & in_b
        if not np.any(m):
            m = m_all
        err = data.Q_tilde_std
        ax_a.errorbar(data.h_over_d[at], data.Q_tilde[at],
                      yerr=None if err is None else err[at], fmt=mk, color=col, mfc="none",
                      label=f"χ = {chi:g} cm⁻²")
        scale = data.h_over_d[m] ** 2.5
        ax_b.errorbar(data.theta_deg[m], data.Q_tilde[m] / scale,
                      yerr=None if err is None else err[m] / scale, fmt=mk, color=col,
                      mfc="none")
        hd = np.linspace(max(1.0, data.h_over_d[m_all].min() * 0.8),
                         data.h_over_d[m_all].max() * 1.1, 200)
        th = np.linspace(data.theta_deg[m].min() - 1.0, data.theta_deg[m].max() + 1.0, 200)
        h_mean = float(np.mean(data.h_over_d[m]))
        for res, ls in fits:
            ax_a.plot(hd, _model_q(np.full_like(hd, theta_deg), hd, float(chi), res.params),
                      ls, color=col)
            ax_b.plot(th, _model_q(th, np.full_like(th, h_mean), float(chi), res.params)
                      / h_mean**2.5, ls, color=col)
    ax_a.set_xlabel("h/d")
    ax_a.set_ylabel("$\\tilde Q$")
    ax_a.set_title(f"(a) θ = {theta_deg:g}°", fontsize=9)
    ax_b.set_xlabel("θ (°)")
    ax_b.set_ylabel("$\\tilde Q/(h/d)^{5/2}$")
    at_h = "" if slope_h_over_d is None else f" at h ≈ {slope_h_over_d:g} d"
    ax_b.set_title(f"(b){at_h}", fontsize=9)
    # the key of the line styles (the colours are the densities, keyed by the markers)
    from matplotlib.lines import Line2D

    styles = {"--": "$C_d$ = 0 fit (Eq. 7)", "-": "inertial fit (Eq. 6)"}
    keys = [Line2D([], [], color="0.2", ls=ls, label=styles[ls]) for _, ls in fits]
    handles, _ = ax_a.get_legend_handles_labels()
    ax_a.legend(handles=handles + keys, frameon=False, fontsize=8)
    if keys:
        ax_b.legend(handles=keys, frameon=False, fontsize=8)
    return fig


def plot_scaling_fit(data: FlowData, result: FitResult,
                     per_density: Sequence[FitResult] = (), *,
                     params: ModelParams = PAPER) -> Figure:
    """Q̃ against (h/d)^{3/2} h/h_stop with the fitted slope(s) (paper Fig. 5)."""
    fig = _figure(5.5, 4.2)
    ax = fig.add_subplot()
    x = pouliquen_abscissa(data, params)
    for i, chi in enumerate(densities(data.chi_per_cm2)):
        col, mk = density_style(float(chi), i)
        m = _same(data.chi_per_cm2, chi) & (x > 0)
        ax.plot(x[m], data.Q_tilde[m], mk, color=col, mfc="none", label=f"χ = {chi:g} cm⁻²")
    xx = np.linspace(0, float(x.max()) * 1.05, 10)
    b = result.value("b")
    ax.plot(xx, b * xx, "k-", label=f"b = {b:.3g}")
    b_pub = B_POULIQUEN.value
    ax.plot(xx, b_pub * xx, "k:", lw=1, label=f"Pouliquen 1999: {b_pub:g}")
    for i, r in enumerate(per_density):
        chis = r.extra.get("densities", [])
        if len(chis) == 1:
            col, _ = density_style(chis[0], i)
            ax.plot(xx, r.value("b") * xx, "--", color=col, lw=1)
    ax.set_xlabel("$(h/d)^{3/2}\\,h/h_{stop}$")
    ax.set_ylabel("$\\tilde Q$")
    ax.legend(frameon=False, fontsize=8)
    return fig
