"""The ensemble's HTML report: inputs, distributions, convergence with N, standard errors.

One self-contained file (figures embedded as PNG): the inputs' declared distributions and
histograms of the drawn values; the summary of every output (mean ± Monte-Carlo standard
error, p05/p50/p95); the convergence of the running quantiles and mean ± 2 s.e. of the
scalars and, for fields, of the expected exceedance area, the largest change of the
probability map between records and its largest standard error; the probability maps; the
Sobol' indices when the design was Saltelli's; and the failed members.
"""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path
from typing import Any

import numpy as np

from .._fs import atomic_write_text


def _png(fig: Any) -> str:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80)
    plt.close(fig)
    return ('<img alt="figure" src="data:image/png;base64,'
            + base64.b64encode(buf.getvalue()).decode() + '">')


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.5g}"
    return html.escape(str(v))


def _log_members_axis(ax: Any) -> None:
    """A log axis of member counts labelled 1, 2, 5, 10, 20, 50 … in plain numbers (no
    minor labels that crowd into each other)."""
    from matplotlib.ticker import LogLocator, NullFormatter, StrMethodFormatter

    ax.set_xscale("log")
    ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(StrMethodFormatter("{x:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("members N")


def _inputs_figure(values: dict[str, np.ndarray]) -> str:
    fig = inputs_figure(values)
    return "" if fig is None else _png(fig)


def inputs_figure(values: dict[str, np.ndarray]) -> Any:
    """Histograms of the drawn inputs, axes labelled (None without inputs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    from ..viz.labels import label

    names = list(values)
    if not names:
        return None
    fig, axes = plt.subplots(1, len(names), figsize=(3 * len(names), 2.8), squeeze=False,
                             layout="constrained")
    for ax, k in zip(axes[0], names, strict=True):
        v = values[k]
        if v.dtype == object:
            labels, counts = np.unique(v.astype(str), return_counts=True)
            ax.bar(labels, counts, color="#88ccee")
        else:
            ax.hist(v.astype(float), bins=30, color="#88ccee")
            ax.ticklabel_format(axis="x", useOffset=False)
            ax.xaxis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 2.5, 5, 10]))
        ax.set_xlabel(label(k), fontsize=8)
        ax.set_ylabel("members")
        ax.set_title(label(k), fontsize=9)
    return fig


QUANTILE_STYLE = {"p05": ("#0072b2", "--"), "p50": ("#117733", "-"), "p95": ("#d55e00", ":")}
"""Colour and line style of the running quantiles (p05 and p95 apart, each labelled)."""


def _convergence_figure(result: Any, names: list[str]) -> str:
    fig = convergence_figure(result, names)
    return "" if fig is None else _png(fig)


def convergence_figure(result: Any, names: list[str]) -> Any:
    """Running p05/p50/p95 and mean ± 2 s.e. of each scalar against N (None if none)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..viz.labels import label
    from .reduce import scalar_summary

    names = [k for k in names if np.isfinite(np.asarray(result.values.get(k, []), float)).any()]
    if not names:
        return None
    fig, axes = plt.subplots(1, len(names), figsize=(3.4 * len(names), 3.0), squeeze=False,
                             layout="constrained")
    for ax, k in zip(axes[0], names, strict=True):
        v = np.asarray(result.values[k], float)
        ns = np.unique(np.linspace(2, v.size, min(60, max(2, v.size - 1))).round().astype(int))
        rows = [scalar_summary(v[:n]) for n in ns]
        for q, (c, ls) in QUANTILE_STYLE.items():
            ax.plot(ns, [r[q] for r in rows], color=c, ls=ls, lw=1.2, label=q)
        mean = np.array([r["mean"] for r in rows], float)
        se = np.array([r["se_mean"] for r in rows], float)
        ax.fill_between(ns, mean - 2 * se, mean + 2 * se, color="#cc6677", alpha=0.3,
                        label="mean ± 2 s.e.")
        _log_members_axis(ax)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.set_ylabel(label(k), fontsize=8)
        ax.set_title(label(k), fontsize=9)
    axes[0, 0].legend(fontsize=7)
    return fig


def _history_figure(history: list[dict[str, Any]]) -> str:
    fig = history_figure(history)
    return "" if fig is None else _png(fig)


def history_figure(history: list[dict[str, Any]]) -> Any:
    """Convergence of the probability maps against N (None without records)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not history:
        return None
    labels = [k.removeprefix("expected_area_").removesuffix("_m2") for k in history[0]
              if k.startswith("expected_area_")]
    if not labels:
        return None
    n = [h["n"] for h in history]
    from ..viz.labels import probability_title

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.1), layout="constrained")
    for lab in labels:
        name = probability_title(lab)
        axes[0].plot(n, [h[f"expected_area_{lab}_m2"] for h in history], label=name)
        axes[1].plot(n, [np.nan if h[f"max_change_{lab}"] is None else h[f"max_change_{lab}"]
                         for h in history], label=name)
        axes[2].plot(n, [h[f"max_se_{lab}"] for h in history], label=name)
    axes[0].set_ylabel("expected area Σ p ΔA (m²)")
    axes[1].set_ylabel("max |Δp| since last record")
    axes[2].set_ylabel("max s.e. of p")
    for ax in axes:
        _log_members_axis(ax)
    axes[0].ticklabel_format(axis="y", useOffset=False)
    axes[0].legend(fontsize=7)
    axes[2].plot(n, 0.5 / np.sqrt(np.asarray(n, float)), "k:", lw=1, label="0.5/√N bound")
    axes[2].legend(fontsize=7)
    return fig


def _table(rows: list[list[Any]], head: list[str]) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def write_report(path: Path, scenario: Any, space: Any, result: Any) -> Path:
    """Write ``report.html`` (see the module docstring)."""
    parts = [f"<h1>pillarflow ensemble — {html.escape(scenario.name)}</h1>",
             f"<p>{result.members} members ({result.members_done} done, "
             f"{result.members_failed} failed), seed {result.seed}, sampling "
             f"{html.escape(result.sampling)}, {result.workers} workers, "
             f"{result.wall_s:.3g} s.</p>", "<h2>Inputs</h2>"]
    rows = []
    for d in space.describe():
        if d["kind"] == "uniform":
            rows.append([d["name"], "uniform", f"[{d['low']:g}, {d['high']:g}]"])
        elif d["kind"] == "choice":
            rows.append([d["name"], "choice", ", ".join(map(str, d["values"]))])
        else:
            for n, m, s in zip(d["names"], d["mean"], d["std"], strict=True):
                rows.append([n, f"posterior ({d['source']})", f"{m:.5g} ± {s:.3g}"])
    parts.append(_table(rows, ["input", "distribution", "support / value"]) if rows else
                 "<p>No varied input: every member is the base case.</p>")
    if result.run is not None:
        parts.append(_inputs_figure(dict(result.run.sample.values)))
    parts.append("<h2>Outputs</h2>")
    from ..viz.labels import label

    srows = [[label(k), s["n"], s["mean"], s["se_mean"], s["p05"], s["p50"], s["p95"]]
             for k, s in result.scalars.items()]
    parts.append(_table(srows, ["output", "n", "mean", "MC s.e. of mean", "p05", "p50",
                                "p95"]))
    parts.append("<h2>Convergence with N</h2><p>Running quantiles and mean ± 2 Monte-Carlo "
                 "standard errors over the first N members (member order).</p>")
    parts.append(_convergence_figure(result, list(result.scalars)[:4]))
    if result.history and len(result.history[0]) > 1:
        parts.append("<p>Probability maps: expected exceedance area, largest change of a "
                     "cell's probability between records, largest per-cell standard error "
                     "√(p(1−p)/N).</p>")
        parts.append(_history_figure(result.history))
    for name in result.outputs:
        if name == "probability_maps.png":
            data = base64.b64encode(Path(result.outputs[name]).read_bytes()).decode()
            parts.append(f'<h2>Probability maps</h2><img alt="maps" '
                         f'src="data:image/png;base64,{data}">')
    if result.sensitivity:
        parts.append("<h2>Sobol' indices</h2>")
        for out, r in result.sensitivity["outputs"].items():
            rows = [[f, r["S1"][f], r["S1_ci95"][f], r["ST"][f], r["ST_ci95"][f]]
                    for f in r["S1"]]
            parts.append(f"<h3>{html.escape(out)} (n = {r['n_used']})</h3>"
                         + _table(rows, ["factor", "S1", "95 % CI", "ST", "95 % CI"]))
    if result.failures:
        parts.append(f"<h2>Failed members ({len(result.failures)})</h2>")
        parts.append(_table([[f["index"], f["inputs"], f["error"]]
                             for f in result.failures[:50]], ["member", "inputs", "error"]))
    style = ("body{font-family:sans-serif;max-width:1100px;margin:auto}img{max-width:100%}"
             "table{border-collapse:"
             "collapse}td,th{border:1px solid #ccc;padding:2px 6px;font-size:90%}")
    doc = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>ensemble</title>"
           f"<style>{style}</style></head><body>{''.join(parts)}</body></html>")
    return atomic_write_text(path, doc)


__all__ = ["write_report"]
