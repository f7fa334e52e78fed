"""Ensemble view: exceedance probability with a threshold control, distributions, Sobol'.

With the members' stored fields (``members/chunk_*/<field>.npy``) the probability map is
recomputed for any threshold t: p̂(x) = c(x)/n, c the number of done members whose field
exceeds t in cell x, with its Monte-Carlo standard error √(p̂(1 − p̂)/n) (the estimator of
docs/ensemble.md). Without them the ensemble's own maps (``ensemble_maps.nc``) are shown.
The histograms are those of the ``<scalar>_cdf.csv`` files; the Sobol' indices S1, ST and
their 95 % intervals are read from ``summary.json`` (``sensitivity``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..loaders import Ensemble
from ._common import export_button, for_image, image_frame

N_BINS = 20


def exceedance(fields: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """p̂ = fraction of members with field > threshold per cell, and its MC error."""
    n = fields.shape[0]
    p = np.count_nonzero(fields > threshold, axis=0) / n
    return p, np.sqrt(p * (1.0 - p) / n)


def build(ctx: Any) -> tuple[str, Any]:
    from bokeh.layouts import column, row
    from bokeh.models import (
        Checkbox,
        ColorBar,
        ColumnDataSource,
        Div,
        FactorRange,
        LinearColorMapper,
        Select,
        Slider,
        Whisker,
    )
    from bokeh.plotting import figure

    ensembles = {f"{i + 1}: {e.name}": e for i, e in enumerate(ctx.loaded.ensemble)}
    names = list(ensembles)
    e0: Ensemble = ensembles[names[0]]
    sel = Select(title="ensemble", value=names[0], options=names, name="ens_run", width=260)
    field_opts = list(e0.member_fields) or [k for k in e0.maps if k.startswith("probability_")]
    field_sel = Select(title="field (members)" if e0.member_fields else "probability map",
                       value=field_opts[0] if field_opts else "", options=field_opts,
                       name="ens_field", width=260)
    thr = Slider(title="threshold", start=0.0, end=1.0, step=0.01, value=1.0,
                 name="ens_threshold", width=360, disabled=not e0.member_fields)
    show_se = Checkbox(label="show the Monte-Carlo standard error", active=False,
                       name="ens_show_se")
    scalars = list(e0.cdfs)
    scalar_sel = Select(title="scalar output", value="runout_m" if "runout_m" in scalars else
                        (scalars[0] if scalars else ""), options=scalars, name="ens_scalar",
                        width=260)
    ny = e0.y_m.size if e0.y_m is not None else 1
    nx = e0.x_m.size if e0.x_m is not None else 1
    map_src = ColumnDataSource({"image": [np.zeros((ny, nx), np.float32)], "x": [0], "y": [0],
                                "dw": [1], "dh": [1]}, name="ens_map_source")
    cmap = LinearColorMapper(palette="Magma256", low=0, high=1, nan_color=(0, 0, 0, 0))
    fmap = figure(width=620, height=300, title="exceedance probability", match_aspect=True,
                  x_axis_label="x (m)", y_axis_label="y (m)",
                  tools="pan,wheel_zoom,box_zoom,reset,save,hover", name="ens_map")
    fmap.image("image", x="x", y="y", dw="dw", dh="dh", source=map_src, color_mapper=cmap)
    fmap.add_layout(ColorBar(color_mapper=cmap, width=10), "right")
    hist_src = ColumnDataSource({"left": [], "right": [], "count": []})
    fh = figure(width=400, height=280, title="distribution", y_axis_label="members",
                tools="pan,wheel_zoom,reset,save,hover")
    fh.quad(left="left", right="right", top="count", bottom=0, source=hist_src,
            fill_alpha=0.7)
    sob_src = ColumnDataSource({"x": [], "value": [], "lo": [], "hi": []})
    fs = figure(width=460, height=280, title="Sobol' indices", x_range=FactorRange(),
                tools="save,hover", y_axis_label="index")
    fs.vbar(x="x", top="value", width=0.8, source=sob_src, fill_alpha=0.8)
    fs.add_layout(Whisker(source=sob_src, base="x", lower="lo", upper="hi"))
    info = Div(text="", name="ens_info", width=1060)
    map_info = Div(text="", name="ens_map_readout", width=620)
    dist_info = Div(text="", name="ens_dist_readout", width=860)
    state: dict[str, Any] = {}

    def ens() -> Ensemble:
        return ensembles[sel.value]

    def set_threshold_range() -> None:
        e = ens()
        f = e.member_fields.get(field_sel.value)
        if f is None:
            return
        hi = float(np.nanmax(f)) if f.size else 1.0
        hi = hi if hi > 0 else 1.0
        step = 10 ** math.floor(math.log10(hi / 200)) if hi > 0 else 0.01
        thr.end, thr.step = hi, step
        default = 1.0 if "pressure" in field_sel.value else 0.5 if "thickness" in \
            field_sel.value else hi / 10
        thr.value = min(default, hi)

    def show_map() -> None:
        e = ens()
        if e.x_m is None or e.y_m is None:
            map_info.text = "this ensemble has no maps (a steady or lab scenario)"
            return
        frame = image_frame(e.x_m, e.y_m)
        f = e.member_fields.get(field_sel.value)
        if f is not None:
            p, se = exceedance(f, float(thr.value))
            n = f.shape[0]
            what = f"P({field_sel.value} > {thr.value:.4g})"
        else:
            key = field_sel.value
            p = e.maps.get(key, np.full((e.y_m.size, e.x_m.size), np.nan))
            se = e.maps.get(key.replace("probability_", "se_"), np.full(p.shape, np.nan))
            n = int(e.summary.get("members_done", 0) or 0)
            what = key
        shown = se if show_se.active else p
        cmap.high = max(float(np.nanmax(shown)) if np.any(np.isfinite(shown)) else 1.0, 1e-9) \
            if show_se.active else 1.0
        map_src.data = {"image": [for_image(shown, zero_is_empty=True)],
                        **{k: [v] for k, v in frame.items()}}
        cell_area = abs(float(e.x_m[1] - e.x_m[0]) * float(e.y_m[1] - e.y_m[0])) \
            if e.x_m.size > 1 and e.y_m.size > 1 else float("nan")
        area = float(np.nansum(p)) * cell_area
        fmap.title.text = ("MC standard error of " if show_se.active else "") + what
        map_info.text = (f"{what} from n = {n} members: expected exceedance area Σ p̂ ΔA = "
                         f"<span class='area'>{area:.6g}</span> m², largest p̂ = "
                         f"{float(np.nanmax(p)):.4g}, largest standard error "
                         f"{float(np.nanmax(se)):.4g} (≤ 0.5/√n = "
                         f"{0.5 / math.sqrt(max(n, 1)):.3g})")
        state.update(p=p, se=se, what=what)

    def show_dist() -> None:
        e = ens()
        vals = e.cdfs.get(scalar_sel.value, np.zeros(0))
        if vals.size:
            counts, edges = np.histogram(vals, bins=N_BINS)
            hist_src.data = {"left": edges[:-1], "right": edges[1:], "count": counts}
            q = np.percentile(vals, [5, 50, 95])
            se = vals.std(ddof=1) / math.sqrt(vals.size) if vals.size > 1 else float("nan")
            dist_info.text = (f"{scalar_sel.value}: n = {vals.size}, mean {vals.mean():.5g} ± "
                              f"{se:.3g} (MC standard error), p05 {q[0]:.5g}, p50 {q[1]:.5g}, "
                              f"p95 {q[2]:.5g}")
        else:
            hist_src.data = {"left": [], "right": [], "count": []}
            dist_info.text = "no distribution of this output"
        fh.title.text = f"distribution of {scalar_sel.value}"
        fh.xaxis.axis_label = scalar_sel.value
        sens = (e.summary.get("sensitivity") or {}).get("outputs", {}).get(scalar_sel.value)
        if sens:
            xs, v, lo, hi = [], [], [], []
            for kind in ("S1", "ST"):
                for name, val in sens.get(kind, {}).items():
                    ci = sens.get(f"{kind}_ci95", {}).get(name, [val, val])
                    xs.append(f"{kind} {name}")
                    v.append(float(val))
                    lo.append(float(ci[0]))
                    hi.append(float(ci[1]))
            fs.x_range.factors = xs
            sob_src.data = {"x": xs, "value": v, "lo": lo, "hi": hi}
            fs.title.text = (f"Sobol' indices of {scalar_sel.value} (n_base = "
                             f"{e.summary['sensitivity'].get('n_base', '?')}, 95 % intervals)")
        else:
            fs.x_range.factors = []
            sob_src.data = {"x": [], "value": [], "lo": [], "hi": []}
            fs.title.text = "no Sobol' indices (run the ensemble with --sensitivity)"
        state.update(scalar=vals)

    def show_all() -> None:
        e = ens()
        sm = e.summary
        info.text = (f"<b>{sel.value}</b>: scenario {sm.get('scenario', '?')}, "
                     f"{sm.get('members_done', '?')} members done, "
                     f"{sm.get('members_failed', 0)} failed, sampling "
                     f"{sm.get('sampling', '?')}; " + "; ".join(e.notes))
        show_map()
        show_dist()

    sel.on_change("value", lambda a, o, n: show_all())
    field_sel.on_change("value", lambda a, o, n: (set_threshold_range(), show_map()))
    thr.on_change("value", lambda a, o, n: show_map())
    show_se.on_change("active", lambda a, o, n: show_map())
    scalar_sel.on_change("value", lambda a, o, n: show_dist())
    set_threshold_range()
    show_all()

    def collect() -> tuple[dict[str, Any], Any]:
        e = ens()
        cols: dict[str, Any] = {}
        if e.x_m is not None and "p" in state:
            xx, yy = np.meshgrid(e.x_m, e.y_m)
            cols.update(x_m=xx.ravel(), y_m=yy.ravel(), probability=state["p"].ravel(),
                        standard_error=state["se"].ravel())
        cols[scalar_sel.value or "scalar"] = state.get("scalar", [])

        def draw(fig: Any) -> None:
            a1, a2 = fig.subplots(1, 2)
            if "p" in state and e.x_m is not None:
                fr = image_frame(e.x_m, e.y_m)
                im = a1.imshow(state["p"], extent=(fr["x"], fr["x"] + fr["dw"], fr["y"],
                                                   fr["y"] + fr["dh"]), vmin=0, vmax=1)
                fig.colorbar(im, ax=a1)
                a1.set(title=state["what"], xlabel="x (m)", ylabel="y (m)")
            if len(state.get("scalar", [])):
                a2.hist(state["scalar"], bins=N_BINS)
                a2.set(xlabel=scalar_sel.value, ylabel="members")
            fig.tight_layout()

        return cols, draw

    layout = column(info, row(sel, field_sel, column(thr, show_se)), fmap, map_info,
                    row(scalar_sel), row(fh, fs), dist_info,
                    export_button(ctx, "ensemble", collect))
    return "Ensemble", layout
