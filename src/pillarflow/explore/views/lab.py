"""Lab run view: h(x, t) of a ``simulate lab`` run, its foot flux and its scale record.

The foot flux is Q(t) = dM/dt of the scale record by the lab pipeline's own
Savitzky–Golay derivative (:func:`pillarflow.lab.flow_rate`); the plateau window drawn is
the run's (``summary_plateau_start_s``/``_end_s``, cut to where the flow is steady), and
the window the lab pipeline's detector finds on this record
(:func:`pillarflow.lab.detect_steady_window`) is shown with its verdict beside it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...errors import PillarflowError
from ..loaders import LabRun
from ._common import export_button

SMOOTH_S = 1.0
"""Savitzky–Golay window of the foot flux (s) (the lab pipeline's default)."""


def foot_flux(run: LabRun) -> tuple[np.ndarray, np.ndarray, Any]:
    """Q(t) (kg/s) of the scale record and the lab detector's window (None if none)."""
    from ...lab import detect_steady_window, flow_rate

    m = run.mass_read_kg if run.mass_read_kg is not None else run.mass_kg
    t = run.time_s
    smooth = min(SMOOTH_S, (t[-1] - t[0]) / 10) if t.size > 1 else SMOOTH_S
    try:
        series = flow_rate(t, m, smooth_s=smooth)
    except PillarflowError:
        return t, np.full(t.shape, np.nan), None
    try:
        window = detect_steady_window(series)
    except PillarflowError:
        window = None
    return series.time_s, series.q_kg_s, window


def build(ctx: Any) -> tuple[str, Any]:
    from bokeh.layouts import column, row
    from bokeh.models import (
        BoxAnnotation,
        ColorBar,
        ColumnDataSource,
        Div,
        LinearColorMapper,
        Select,
        Slider,
        Span,
    )
    from bokeh.plotting import figure

    runs = {f"{i + 1}: {r.name}": r for i, r in enumerate(ctx.loaded.lab)}
    names = list(runs)
    sel = Select(title="lab run", value=names[0], options=names, name="lab_run", width=300)
    run0 = runs[names[0]]
    tslider = Slider(title="snapshot", start=0, end=max(len(run0.snap_time_s) - 1, 1), step=1,
                     value=max(len(run0.snap_time_s) // 2, 0), name="lab_time", width=520)
    img_src = ColumnDataSource({"image": [], "x": [], "y": [], "dw": [], "dh": []},
                               name="lab_image")
    cmap = LinearColorMapper(palette="Viridis256", low=0, high=1)
    fimg = figure(width=520, height=320, title="h(x, t) (mm)", x_axis_label="x along the plane "
                  "(m)", y_axis_label="t (s)", tools="pan,wheel_zoom,box_zoom,reset,save",
                  name="lab_hxt")
    fimg.image("image", x="x", y="y", dw="dw", dh="dh", source=img_src, color_mapper=cmap)
    fimg.add_layout(ColorBar(color_mapper=cmap, width=10, title="h (mm)"), "right")
    t_line = Span(location=0, dimension="width", line_color="white", line_dash="dashed")
    fimg.add_layout(t_line)
    prof_src = ColumnDataSource({"x_m": [], "h_mm": []})
    fprof = figure(width=520, height=240, title="h(x) at the snapshot", x_axis_label="x (m)",
                   y_axis_label="h (mm)", tools="pan,wheel_zoom,reset,save,hover")
    fprof.line("x_m", "h_mm", source=prof_src, line_width=2)
    q_src = ColumnDataSource({"time_s": [], "q_kg_s": []})
    m_src = ColumnDataSource({"time_s": [], "mass_kg": []})
    fq = figure(width=520, height=240, title="foot flux Q(t) = dM/dt", x_axis_label="t (s)",
                y_axis_label="Q (kg/s)", tools="pan,wheel_zoom,box_zoom,reset,save,hover")
    fq.line("time_s", "q_kg_s", source=q_src, line_width=2, color="#ff7f0e")
    fm = figure(width=520, height=240, title="scale record M(t)", x_axis_label="t (s)",
                y_axis_label="M (kg)", x_range=fq.x_range,
                tools="pan,wheel_zoom,box_zoom,reset,save,hover")
    fm.line("time_s", "mass_kg", source=m_src, line_width=1.5)
    boxes = [BoxAnnotation(left=0, right=0, fill_color="#2ca02c", fill_alpha=0.15)
             for _ in (fq, fm)]
    det = [BoxAnnotation(left=0, right=0, fill_color=None, line_color="#d62728",
                         line_dash="dashed", line_width=2) for _ in (fq, fm)]
    for f, b, d in zip((fq, fm), boxes, det, strict=True):
        f.add_layout(b)
        f.add_layout(d)
    verdict = Div(text="", name="lab_verdict", width=1060)
    snap_info = Div(text="", name="lab_snapshot_readout", width=520)
    state: dict[str, Any] = {}

    def show_run() -> None:
        r = runs[sel.value]
        n = len(r.snap_time_s)
        tslider.end = max(n - 1, 1)
        tslider.value = min(tslider.value, max(n - 1, 0))
        h_mm = np.asarray(r.snap_h_m, float) * 1e3
        dx = float(r.x_m[1] - r.x_m[0]) if r.x_m.size > 1 else 1.0
        dt = float(r.snap_time_s[1] - r.snap_time_s[0]) if n > 1 else 1.0
        img_src.data = {"image": [h_mm.astype(np.float32)], "x": [float(r.x_m[0]) - dx / 2],
                        "y": [float(r.snap_time_s[0]) - dt / 2], "dw": [dx * r.x_m.size],
                        "dh": [dt * n]}
        cmap.high = float(np.nanmax(h_mm)) if np.nanmax(h_mm) > 0 else 1.0
        t, q, window = foot_flux(r)
        q_src.data = {"time_s": t, "q_kg_s": q}
        m = r.mass_read_kg if r.mass_read_kg is not None else r.mass_kg
        m_src.data = {"time_s": r.time_s, "mass_kg": m}
        sm = r.summary
        t0, t1 = sm.get("plateau_start_s"), sm.get("plateau_end_s")
        ok = isinstance(t0, (int, float)) and isinstance(t1, (int, float)) and \
            math.isfinite(t0) and math.isfinite(t1)
        for b in boxes:
            b.visible = ok
            if ok:
                b.left, b.right = float(t0), float(t1)
        has_det = window is not None and math.isfinite(window.t_start_s)
        for d in det:
            d.visible = has_det
            if has_det:
                d.left, d.right = float(window.t_start_s), float(window.t_end_s)
        steady = bool(sm.get("steady", 0))
        bits = [f"<b>{sel.value}</b>: θ = {r.attrs.get('theta_deg', float('nan')):.4g}°, "
                f"χ = {r.attrs.get('chi_per_cm2', float('nan')):.4g} cm⁻², gate "
                f"{r.attrs.get('gate_mm', float('nan')):.3g} mm"]
        if ok:
            bits.append(f"plateau window {t0:.4g}–{t1:.4g} s (green)")
        bits.append("<b>verdict: steady</b>" if steady else
                    f"<b>verdict: not steady</b> ({sm.get('not_steady_reason', '')})")
        for k, lab in (("Q_plateau_kg_s", "Q_plateau (kg/s)"), ("Q_tilde", "Q̃"),
                       ("h_center_over_d", "h/d"), ("Fr", "Fr")):
            v = sm.get(k)
            if isinstance(v, (int, float)) and math.isfinite(v):
                bits.append(f"{lab} = {v:.4g}")
        if window is not None:
            bits.append(f"lab detector on this record (red dashes): "
                        f"{window.t_start_s:.4g}–{window.t_end_s:.4g} s, "
                        + ("steady" if window.steady else f"not steady: {window.reason}"))
        verdict.text = "; ".join(bits)
        state.update(t=t, q=q)
        show_snapshot()

    def show_snapshot() -> None:
        r = runs[sel.value]
        if not len(r.snap_time_s):
            return
        k = int(min(max(tslider.value, 0), len(r.snap_time_s) - 1))
        h = np.asarray(r.snap_h_m[k], float) * 1e3
        prof_src.data = {"x_m": r.x_m, "h_mm": h}
        t = float(r.snap_time_s[k])
        t_line.location = t
        tslider.title = f"snapshot (t = {t:.4g} s)"
        fprof.title.text = f"h(x) at t = {t:.4g} s"
        snap_info.text = f"t = {t:.6g} s: max h = {float(h.max()):.6g} mm"

    sel.on_change("value", lambda a, o, n: show_run())
    tslider.on_change("value", lambda a, o, n: show_snapshot())
    show_run()

    def collect() -> tuple[dict[str, Any], Any]:
        r = runs[sel.value]
        m = r.mass_read_kg if r.mass_read_kg is not None else r.mass_kg
        cols = {"time_s": r.time_s, "mass_kg": m, "h_center_m": r.h_center_m,
                "flux_time_s": state.get("t", []), "foot_flux_kg_s": state.get("q", []),
                "x_m": r.x_m, "h_m_at_snapshot": prof_src.data["h_mm"] / 1e3}

        def draw(fig: Any) -> None:
            a1, a2 = fig.subplots(1, 2)
            a1.imshow(np.asarray(r.snap_h_m) * 1e3, aspect="auto", origin="lower",
                      extent=(r.x_m[0], r.x_m[-1], r.snap_time_s[0], r.snap_time_s[-1]))
            a1.set(xlabel="x (m)", ylabel="t (s)", title="h(x, t) (mm)")
            a2.plot(state.get("t", []), state.get("q", []))
            a2.set(xlabel="t (s)", ylabel="Q (kg/s)", title="foot flux")
            fig.tight_layout()

        return cols, draw

    layout = column(sel, verdict, row(column(fimg, tslider, snap_info, fprof),
                                      column(fq, fm)), export_button(ctx, "lab", collect))
    return "Lab run", layout
