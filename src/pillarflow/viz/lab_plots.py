"""Figures of lab runs: M(t) with the detected steady window, and Q(t) (paper Fig. 3a, inset).

Each function takes analysed runs (:class:`~pillarflow.lab.RunResult`) and returns a
:class:`matplotlib.figure.Figure` built on the Agg canvas (no pyplot state, nothing shown);
save it with ``fig.savefig(path)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..errors import ParameterError
from ..lab.runs import RunResult


def _as_list(runs: RunResult | Sequence[RunResult]) -> list[RunResult]:
    out = [runs] if isinstance(runs, RunResult) else list(runs)
    if not out:
        raise ParameterError("no runs to plot (got an empty sequence)")
    for r in out:
        if not isinstance(r, RunResult) or r.series is None:
            raise ParameterError("plots need RunResult objects from analyse_run (with series)")
    return out


def _colours(n: int) -> list[object]:
    cmap = matplotlib.colormaps["plasma"]
    return [cmap(0.1 + 0.75 * i / max(n - 1, 1)) for i in range(n)]


def _label(run: RunResult, short: bool = False) -> str:
    base = run.run_id
    if np.isfinite(run.theta_deg):
        base = f"θ = {run.theta_deg:g}°" if short else f"{run.run_id} (θ = {run.theta_deg:g}°)"
    return base if run.steady else f"{base}, not steady"


def _has_window(run: RunResult) -> bool:
    """A steady window to draw: only for runs ``process`` reports as steady."""
    return bool(run.steady) and bool(np.isfinite(run.Q_kg_s)) and bool(
        np.isfinite(run.t_start_s) and np.isfinite(run.t_end_s))


def _mark_window(ax: Axes, t: np.ndarray, y: np.ndarray, run: RunResult, colour: object,
                 lw: float) -> None:
    """The steady window as a wide translucent band along the run's own curve, with ticks
    at its ends: one window per curve, so nine overlapping windows stay apart."""
    if not _has_window(run):
        return
    sel = (t >= run.t_start_s) & (t <= run.t_end_s)
    if not np.any(sel):
        return
    ax.plot(t[sel], y[sel], color=colour, lw=lw, alpha=0.35, solid_capstyle="butt")
    ends = np.flatnonzero(sel)[[0, -1]]
    ax.plot(t[ends], y[ends], "|", color=colour, ms=2.5 * lw, mew=1.2)


def _draw_q(ax: Axes, runs: list[RunResult], colours: list[object], small: bool) -> None:
    for run, c in zip(runs, colours, strict=True):
        flow = run.series.flow
        ax.plot(flow.time_s, flow.q_kg_s, color=c, lw=0.8 if small else 1.2)
        _mark_window(ax, np.asarray(flow.time_s), np.asarray(flow.q_kg_s), run, c,
                     4.0 if small else 6.0)
        if _has_window(run):
            ax.hlines(run.Q_kg_s, run.t_start_s, run.t_end_s, colors=["k"], linestyles="--",
                      lw=0.8)
    if small:
        # the label inside the inset's top: beside the ticks it collided with them, and
        # above the inset the main curves cross it
        ax.text(0.03, 0.96, "Q = dM/dt (kg/s)", fontsize=7, va="top", ha="left",
                transform=ax.transAxes)
        ax.set_xlabel("t (s)", fontsize=7, labelpad=1)
        ax.tick_params(labelsize=6, pad=1.5)
        ax.locator_params(axis="y", nbins=4)
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, hi + 0.3 * (hi - lo))  # headroom for the label above the curves
    else:
        ax.set_xlabel("t (s)")
        ax.set_ylabel("Q = dM/dt (kg/s)")


def plot_runs(runs: RunResult | Sequence[RunResult], *, inset: bool = True,
              subtract_tare: bool = True, figsize: tuple[float, float] = (6.4, 4.8)) -> Figure:
    """M(t) of one or several runs with their steady windows and ⟨Q⟩ lines; Q(t) in an inset.

    The steady window of each run is a wide translucent band along its own curve (not a
    full-height shading, which merges when windows overlap); the window and the fitted
    ⟨Q⟩ line are drawn only for runs reported steady, the others dotted and labelled
    "not steady".

    Parameters
    ----------
    runs : RunResult or sequence of RunResult
        Analysed runs.
    inset : bool
        Draw Q(t) in an inset (paper Fig. 3a); otherwise M(t) only.
    subtract_tare : bool
        Plot M − tare (the mass of grains that left the plane).
    figsize : tuple
        Figure size in inches.
    """
    runs = _as_list(runs)
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    colours = _colours(len(runs))
    short = len(runs) > 1 and len({r.run_id.split("_th")[0] for r in runs}) == 1
    for run, c in zip(runs, colours, strict=True):
        s = run.series
        tare = run.tare_kg if subtract_tare else 0.0
        y = np.asarray(s.mass_kg) - tare
        ax.plot(s.time_s, y, color=c, lw=1.0, ls="-" if run.steady else ":",
                label=_label(run, short))
        _mark_window(ax, np.asarray(s.time_s), y, run, c, 6.0)
        if _has_window(run):
            sel = (s.time_s >= run.t_start_s) & (s.time_s <= run.t_end_s)
            if np.any(sel):
                tt = s.time_s[sel]
                mid = 0.5 * (tt[0] + tt[-1])
                m_mid = float(np.mean(s.mass_kg[sel] - run.Q_kg_s * (tt - mid)))
                ends = np.array([tt[0], tt[-1]])
                ax.plot(ends, m_mid - tare + run.Q_kg_s * (ends - mid), color="k", lw=0.8,
                        ls="--")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("M − tare (kg)" if subtract_tare else "M (kg)")
    handles, labels = ax.get_legend_handles_labels()
    handles.append(Line2D([], [], color="0.4", lw=6, alpha=0.35))
    labels.append("steady window (runs reported steady)")
    ax.legend(handles, labels, fontsize=7, loc="upper left", frameon=False)
    if inset:
        sub = ax.inset_axes([0.6, 0.1, 0.37, 0.33])
        _draw_q(sub, runs, colours, small=True)
    return fig


def plot_flow_rate(runs: RunResult | Sequence[RunResult], *,
                   figsize: tuple[float, float] = (6.4, 4.0)) -> Figure:
    """Q(t) = dM/dt of one or several runs, steady windows marked, ⟨Q⟩ dashed."""
    runs = _as_list(runs)
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    _draw_q(ax, runs, _colours(len(runs)), small=False)
    return fig
