"""Figures of DEM runs: the pillar drag law and the velocity profiles against Bagnold.

Each function takes run results (the ``result.json`` documents of
:mod:`pillarflow.dem.runner`) and returns a :class:`matplotlib.figure.Figure` on the Agg
canvas; save it with ``fig.savefig(path)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..dem.calibrate import PAPER_BETA, PAPER_CD, DragFit, drag_points


def _figure(*size: float) -> Figure:
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def plot_drag(results: Sequence[Mapping[str, Any]], fit: DragFit | None = None) -> Figure:
    """F/(ρ g h² D cos θ) against Fr² of the runs with pillars, the fitted line
    β + C_d Fr² and the paper's (β = 1.5, C_d = 3 for D/d = 4.4; arXiv:2303.01617)."""
    x, y = drag_points(results, steady_only=False)
    steady = [bool(r["steady"]) for r in results
              if r.get("n_pillars", 0) and r.get("F_pillar_normalised") is not None]
    fig = _figure(4.8, 3.6)
    ax = fig.add_subplot()
    st = np.asarray(steady, dtype=bool)
    ax.plot(x[st], y[st], "o", color="C0", label="DEM, steady")
    if (~st).any():
        ax.plot(x[~st], y[~st], "o", mfc="none", color="C0", label="DEM, not steady")
    xs = np.linspace(0.0, max(1.2 * float(x.max()) if x.size else 1.0, 0.1), 50)
    ax.plot(xs, PAPER_BETA[0] + PAPER_CD[0] * xs, "k--",
            label=f"paper: β = {PAPER_BETA[0]:g}, $C_d$ = {PAPER_CD[0]:g}")
    if fit is not None:
        ax.plot(xs, fit.beta + fit.cd * xs, "C0-",
                label=f"fit: β = {fit.beta:.2f} ± {fit.beta_err:.2f}, "
                      f"$C_d$ = {fit.cd:.2f} ± {fit.cd_err:.2f}")
    ax.set_xlabel("Fr²")
    ax.set_ylabel("F / (ρ g h² D cos θ)")
    ax.set_xlim(left=0.0)
    ax.set_ylim(bottom=0.0)
    ax.legend(fontsize=8)
    return fig


def plot_profiles(results: Sequence[Mapping[str, Any]]) -> Figure:
    """Velocity profiles u(z)/U and packing φ(z) of each run, with the Bagnold profile
    u/U = (5/3)[1 − (1 − ζ/h)^{3/2}] (GDR MiDi 2004)."""
    fig = _figure(7.5, 3.6)
    ax_u, ax_phi = fig.subplots(1, 2, sharey=True)
    zeta = np.linspace(0.0, 1.0, 60)
    ax_u.plot(5.0 / 3.0 * (1 - (1 - zeta) ** 1.5), zeta, "k--", label="Bagnold")
    for k, r in enumerate(results):
        z = np.asarray(r["profile_z_over_d"]) / float(r["h_over_d"])
        u = np.asarray(r["profile_vx_over_sqrt_gd"])
        mean = float(r["U_reduced"])
        keep = (z >= 0) & (z <= 1.3)
        c = r.get("contact", {})
        label = (f"θ = {r['theta_deg']:g}°, χ = {r['chi_per_cm2']:.2g}"
                 + (f", μ_r = {c['rolling_friction']:g}, e = {c['restitution']:g}" if c else "")
                 + ("" if r["steady"] else " (unsteady)"))
        if abs(mean) > 0:
            ax_u.plot(u[keep] / mean, z[keep], color=f"C{k % 10}", label=label)
        ax_phi.plot(np.asarray(r["profile_phi"])[keep], z[keep], color=f"C{k % 10}")
    ax_u.set_xlabel("u / U")
    ax_u.set_ylabel("z / h")
    ax_phi.set_xlabel("φ")
    ax_u.legend(fontsize=7)
    return fig
