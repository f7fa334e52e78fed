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


def _label(run: RunResult) -> str:
    if np.isfinite(run.theta_deg):
        return f"{run.run_id} (θ = {run.theta_deg:g}°)"
    return run.run_id


def _shade(ax: Axes, run: RunResult, colour: object) -> None:
    if np.isfinite(run.t_start_s) and np.isfinite(run.t_end_s):
        ax.axvspan(run.t_start_s, run.t_end_s, color=colour, alpha=0.12, lw=0)


def _draw_q(ax: Axes, runs: list[RunResult], colours: list[object], small: bool) -> None:
    for run, c in zip(runs, colours, strict=True):
        flow = run.series.flow
        ax.plot(flow.time_s, flow.q_kg_s, color=c, lw=0.8 if small else 1.2)
        _shade(ax, run, c)
        if np.isfinite(run.Q_kg_s) and np.isfinite(run.t_start_s):
            ax.hlines(run.Q_kg_s, run.t_start_s, run.t_end_s, colors=[c], linestyles="--",
                      lw=1.0)
    ax.set_xlabel("t (s)", fontsize=8 if small else None)
    ax.set_ylabel("Q = dM/dt (kg/s)", fontsize=8 if small else None)
    if small:
        ax.tick_params(labelsize=7)


def plot_runs(runs: RunResult | Sequence[RunResult], *, inset: bool = True,
              subtract_tare: bool = True, figsize: tuple[float, float] = (6.4, 4.8)) -> Figure:
    """M(t) of one or several runs, steady windows shaded, ⟨Q⟩ lines; Q(t) in an inset.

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
    for run, c in zip(runs, colours, strict=True):
        s = run.series
        tare = run.tare_kg if subtract_tare else 0.0
        ax.plot(s.time_s, s.mass_kg - tare, color=c, lw=1.0, label=_label(run))
        _shade(ax, run, c)
        if np.isfinite(run.Q_kg_s) and np.isfinite(run.t_start_s):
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
    ax.legend(fontsize=7, loc="upper left", frameon=False)
    if inset:
        sub = ax.inset_axes([0.6, 0.1, 0.37, 0.37])
        _draw_q(sub, runs, colours, small=True)
    return fig


def plot_flow_rate(runs: RunResult | Sequence[RunResult], *,
                   figsize: tuple[float, float] = (6.4, 4.0)) -> Figure:
    """Q(t) = dM/dt of one or several runs, steady windows shaded, ⟨Q⟩ dashed."""
    runs = _as_list(runs)
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    _draw_q(ax, runs, _colours(len(runs)), small=False)
    return fig
