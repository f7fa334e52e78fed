"""Model view: Q̃, U and Fr against h/d and against θ, with the regime boundaries.

Every number drawn is :func:`pillarflow.predict` (the curves, the readout) or the library's
own boundary functions: the stopping thickness h_stop of Pouliquen's law
(:func:`pillarflow.physics.rheology.hstop`, paper Eq. 1), the forest arrest thickness
h_arrest = (tan θ − tan θ1)/(βχD) (:func:`pillarflow.arrest_thickness`) and the critical
Froude number Fr_c = √(β/C_d) where the inertial drag equals the quasi-static one
(:func:`pillarflow.physics.forest.critical_froude`). The 95 % band is the 2.5–97.5 %
quantile of Q̃ over draws of a loaded fit's normal posterior
(:meth:`pillarflow.ensemble.distributions.Posterior.draw`).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from ... import predict
from ...params import OVERRIDE_KEYS, PAPER, PER_CM2, apply_overrides
from ...physics.forest import critical_froude
from ...physics.rheology import hstop
from ...steady import arrest_thickness
from ._common import WIDTH_PX, batched, export_button

N_CURVE = 160
"""Points on each curve."""
N_BAND_DRAWS = 80
"""Posterior draws of the 95 % band (seed 0)."""
H_MAX = 30.0
"""Largest h/d drawn."""

#: slider name -> (title, start, end, step, default (the paper's value), override key, scale)
SLIDERS: dict[str, tuple[str, float, float, float, float, str | None, float]] = {
    "theta_deg": ("θ (°)", 20.0, 40.0, 0.1, 29.5, None, 1.0),
    "h_over_d": ("h/d (readout point)", 0.5, H_MAX, 0.1, 10.0, None, 1.0),
    "chi_per_cm2": ("χ (cm⁻²)", 0.0, 2.0, 0.01, 0.51, None, 1.0),
    "pillar_diameter_mm": ("D (mm)", 0.5, 10.0, 0.1, PAPER.drag.pillar_diameter_m * 1e3,
                           "pillar_diameter_m", 1e-3),
    "grain_diameter_um": ("d (µm)", 100.0, 2000.0, 10.0, PAPER.grains.diameter_m * 1e6,
                          "grain_diameter_m", 1e-6),
    "beta": ("β", 0.0, 5.0, 0.05, PAPER.drag.beta, "beta", 1.0),
    "cd": ("C_d", 0.0, 10.0, 0.1, PAPER.drag.cd, "cd", 1.0),
    "i0": ("I0", 0.05, 1.5, 0.01, PAPER.friction.i0, "i0", 1.0),
    "theta1_deg": ("θ1 (°)", 15.0, 30.0, 0.1, round(PAPER.friction.theta1_deg, 6),
                   "theta1_deg", 1.0),
    "theta2_deg": ("θ2 (°)", 25.0, 50.0, 0.1, round(PAPER.friction.theta2_deg, 6),
                   "theta2_deg", 1.0),
}


def overrides_from(values: dict[str, float]) -> dict[str, float]:
    """The :func:`pillarflow.predict` overrides of slider values (only those off PAPER)."""
    paper = PAPER.to_dict()
    out: dict[str, float] = {}
    for name, (_t, _a, _b, _s, _d, key, scale) in SLIDERS.items():
        if key is None:
            continue
        v = float(values[name]) * scale
        if not math.isclose(v, paper[key], rel_tol=1e-12, abs_tol=0.0):
            out[key] = v
    return out


def point_prediction(values: dict[str, float], law: str = "mu_i") -> Any:
    """``pillarflow.predict`` at the slider point (what the readout shows)."""
    return predict(float(values["theta_deg"]), float(values["h_over_d"]),
                   float(values["chi_per_cm2"]), friction=None if law == "mu_i" else law,
                   **overrides_from(values))


def readout_text(pred: Any) -> str:
    """The readout line: Q̃, U, Fr, state at the slider point (six significant digits)."""
    def g(x: Any) -> str:
        x = float(x)
        return f"{x:.6g}" if math.isfinite(x) else "—"

    return (f"<b>at θ = {float(pred.theta_deg):.6g}°, h/d = {float(pred.h_over_d):.6g}, "
            f"χ = {float(pred.chi_per_cm2):.6g} cm⁻²:</b> "
            f"Q̃ = <span class='qtilde'>{g(pred.Q_tilde)}</span>, U = {g(pred.U_m_s)} m/s, "
            f"Fr = {g(pred.Fr)}, state: {pred.state}")


def curves(values: dict[str, float], law: str = "mu_i") -> dict[str, np.ndarray]:
    """Q̃, U, Fr on the h/d grid, and Q̃ on the θ grid at the readout h/d."""
    ov = overrides_from(values)
    fric = None if law == "mu_i" else law
    hd = np.linspace(0.25, H_MAX, N_CURVE)
    p = predict(float(values["theta_deg"]), hd, float(values["chi_per_cm2"]), friction=fric,
                **ov)
    t1, t2 = float(values["theta1_deg"]), float(values["theta2_deg"])
    th = np.linspace(max(t1 - 1.0, 0.5), min(t2 + 1.0, 89.0), N_CURVE)
    pt = predict(th, float(values["h_over_d"]), float(values["chi_per_cm2"]), friction=fric,
                 **ov)
    return {"h_over_d": hd, "Q_tilde": _finite(p.Q_tilde), "U_m_s": _finite(p.U_m_s),
            "Fr": _finite(p.Fr), "theta_deg": th, "Q_tilde_theta": _finite(pt.Q_tilde)}


def _finite(a: Any) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return np.where(np.isfinite(a), a, np.nan)


def boundaries(values: dict[str, float]) -> dict[str, float]:
    """h_stop/d (bare bed, Eq. 1), h_arrest/d (forest) and Fr_c = √(β/C_d) (inf if C_d = 0)."""
    p = apply_overrides(PAPER, overrides_from(values))
    theta = math.radians(float(values["theta_deg"]))
    d = p.grains.diameter_m
    hs = float(hstop(theta, tan_theta1=p.friction.mu1, tan_theta2=p.friction.mu2,
                     lambda_=p.stopping.lambda_, grain_diameter_m=d)) / d
    ha = float(arrest_thickness(theta, float(values["chi_per_cm2"]) * PER_CM2, params=p)) / d
    frc = (critical_froude(beta=p.drag.beta, cd=p.drag.cd) if p.drag.cd > 0 else math.inf)
    return {"hstop_over_d": hs, "harrest_over_d": ha, "Fr_c": frc}


def band(values: dict[str, float], posterior: Any, *, law: str = "mu_i",
         n_draws: int = N_BAND_DRAWS, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """2.5 % and 97.5 % quantiles of Q̃(h/d) over posterior draws (NaN where undefined)."""
    hd = np.linspace(0.25, H_MAX, N_CURVE)
    base = apply_overrides(PAPER, overrides_from(values))
    draws = posterior.draw(n_draws, seed)
    fixed = {k: v for k, v in posterior.fixed.items() if k in OVERRIDE_KEYS}
    qs = []
    for row in draws:
        ov = {**fixed, **{n: float(v) for n, v in zip(posterior.names, row, strict=True)
                          if n in OVERRIDE_KEYS}}
        try:
            params = apply_overrides(base, ov)
            q = predict(float(values["theta_deg"]), hd, float(values["chi_per_cm2"]),
                        params=params, friction=None if law == "mu_i" else law).Q_tilde
        except Exception:  # a draw outside the valid ranges (β < 0 ...) is skipped
            continue
        qs.append(_finite(q))
    if len(qs) < 10:
        nan = np.full(hd.shape, np.nan)
        return nan, nan
    arr = np.asarray(qs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanpercentile(arr, 2.5, axis=0), np.nanpercentile(arr, 97.5, axis=0)


def build(ctx: Any) -> tuple[str, Any]:
    """The model view's layout (sliders, four figures, the readout, export)."""
    from bokeh.layouts import column, gridplot, row
    from bokeh.models import BoxAnnotation, ColumnDataSource, Div, Select, Slider, Span
    from bokeh.plotting import figure

    from ...laws import law_names

    sliders = {name: Slider(title=t, start=a, end=b, step=s, value=d, name=name, width=260)
               for name, (t, a, b, s, d, _k, _sc) in SLIDERS.items()}
    law_select = Select(title="friction law", value="mu_i", options=list(law_names()),
                        name="law", width=260)
    values = {n: s.value for n, s in sliders.items()}
    c = curves(values)
    src = ColumnDataSource({k: c[k] for k in ("h_over_d", "Q_tilde", "U_m_s", "Fr")},
                           name="model_curve")
    src_t = ColumnDataSource({"theta_deg": c["theta_deg"], "Q_tilde": c["Q_tilde_theta"]})
    band_src = ColumnDataSource({"h_over_d": c["h_over_d"], "lo": np.full(N_CURVE, np.nan),
                                 "hi": np.full(N_CURVE, np.nan)}, name="model_band")
    flow = ctx.loaded.flow[0] if ctx.loaded.flow else None
    posterior = ctx.loaded.posterior[0] if ctx.loaded.posterior else None
    data_all = ColumnDataSource({"h_over_d": [], "Q_tilde": []})
    data_near = ColumnDataSource({"h_over_d": [], "Q_tilde": [], "theta_deg": []})
    data_theta = ColumnDataSource({"h_over_d": [], "Q_tilde": [], "theta_deg": []})
    pt_src = ColumnDataSource({"h_over_d": [10.0], "Q_tilde": [0.0], "U_m_s": [0.0],
                               "Fr": [0.0], "theta_deg": [29.5]})

    tools = "pan,wheel_zoom,box_zoom,reset,save,hover"
    fq = figure(width=WIDTH_PX, height=300, title="Q̃ against h/d", x_axis_label="h/d",
                y_axis_label="Q̃", tools=tools, name="fig_q")
    fu = figure(width=WIDTH_PX, height=300, title="U against h/d", x_axis_label="h/d",
                y_axis_label="U (m/s)", tools=tools, x_range=fq.x_range)
    ff = figure(width=WIDTH_PX, height=300, title="Fr against h/d", x_axis_label="h/d",
                y_axis_label="Fr", tools=tools, x_range=fq.x_range)
    ft = figure(width=WIDTH_PX, height=300, title="Q̃ against θ (at the readout h/d)",
                x_axis_label="θ (°)", y_axis_label="Q̃", tools=tools)
    fq.varea("h_over_d", "lo", "hi", source=band_src, fill_alpha=0.25, color="#1f77b4",
             legend_label="95 % band (posterior)" if posterior is not None else "no posterior")
    if flow is not None:
        data_all.data = {"h_over_d": np.asarray(flow.h_over_d), "Q_tilde": np.asarray(flow.Q_tilde)}
        fq.scatter("h_over_d", "Q_tilde", source=data_all, color="#bbbbbb", size=4,
                   legend_label="flow table (all)")
        fq.scatter("h_over_d", "Q_tilde", source=data_near, color="#d62728", size=7,
                   legend_label="flow table (this θ, χ)")
        ft.scatter("theta_deg", "Q_tilde", source=data_theta, color="#d62728", size=7,
                   legend_label="flow table (this χ, h/d ± 1)")
    fq.line("h_over_d", "Q_tilde", source=src, line_width=2, legend_label="model")
    fu.line("h_over_d", "U_m_s", source=src, line_width=2, color="#2ca02c")
    ff.line("h_over_d", "Fr", source=src, line_width=2, color="#9467bd")
    ft.line("theta_deg", "Q_tilde", source=src_t, line_width=2)
    for f, ycol in ((fq, "Q_tilde"), (fu, "U_m_s"), (ff, "Fr")):
        f.scatter("h_over_d", ycol, source=pt_src, size=9, color="black")
    ft.scatter("theta_deg", "Q_tilde", source=pt_src, size=9, color="black")
    for f in (fq, ft):
        if f.legend:
            f.legend.location = "top_right" if f is fq else "top_left"
            f.legend.label_text_font_size = "8pt"
            f.legend.background_fill_alpha = 0.6

    spans = {}
    boxes = {}
    for f in (fq, fu, ff):
        spans[(f, "stop")] = Span(location=0, dimension="height", line_dash="dashed",
                                  line_color="#8c564b")
        spans[(f, "arrest")] = Span(location=0, dimension="height", line_dash="dotdash",
                                    line_color="#d62728")
        boxes[(f, "stop")] = BoxAnnotation(right=0, fill_color="#8c564b", fill_alpha=0.08)
        boxes[(f, "arrest")] = BoxAnnotation(left=H_MAX, fill_color="#d62728",
                                             fill_alpha=0.08)
        for a in (spans[(f, "stop")], spans[(f, "arrest")], boxes[(f, "stop")],
                  boxes[(f, "arrest")]):
            f.add_layout(a)
    frc_span = Span(location=0, dimension="width", line_dash="dashed", line_color="#ff7f0e")
    ff.add_layout(frc_span)
    t1_span = Span(location=0, dimension="height", line_dash="dashed", line_color="#8c564b")
    t2_span = Span(location=0, dimension="height", line_dash="dashed", line_color="#8c564b")
    ft.add_layout(t1_span)
    ft.add_layout(t2_span)

    # fixed sizes: a new text then repaints the Div without a layout of the whole page
    readout = Div(text="", name="readout", width=900, height=24,
                  styles={"font-size": "14px"})
    regimes = Div(text="", name="regimes", width=900, height=20)
    band_note = Div(text=("95 % band: " + (f"{N_BAND_DRAWS} draws of {posterior.source}"
                                            if posterior is not None else
                                            "load a fits.json (or a reproduce folder) to "
                                            "see it")), width=900)

    state: dict[str, Any] = {"curves": c}

    def refresh(*, band_too: bool = True) -> None:
        v = {n: s.value for n, s in sliders.items()}
        law = law_select.value
        cur = curves(v, law)
        state["curves"] = cur
        # only the columns that change go to the browser (the h/d grid is fixed; the θ grid
        # moves with θ1, θ2 only): smaller patches, the same redraws
        src.data.update({k: cur[k] for k in ("Q_tilde", "U_m_s", "Fr")})
        if np.array_equal(src_t.data["theta_deg"], cur["theta_deg"]):
            src_t.data.update({"Q_tilde": cur["Q_tilde_theta"]})
        else:
            src_t.data = {"theta_deg": cur["theta_deg"], "Q_tilde": cur["Q_tilde_theta"]}
        pred = point_prediction(v, law)
        pt_src.data = {"h_over_d": [float(pred.h_over_d)], "theta_deg": [float(pred.theta_deg)],
                       **{k: [float(getattr(pred, k)) if math.isfinite(float(getattr(pred, k)))
                              else float("nan")] for k in ("Q_tilde", "U_m_s", "Fr")}}
        readout.text = readout_text(pred)
        b = boundaries(v)
        hs, ha, frc = b["hstop_over_d"], b["harrest_over_d"], b["Fr_c"]
        for f in (fq, fu, ff):
            spans[(f, "stop")].location = hs if math.isfinite(hs) else H_MAX
            spans[(f, "arrest")].location = ha if math.isfinite(ha) else None
            spans[(f, "arrest")].visible = math.isfinite(ha)
            boxes[(f, "stop")].right = hs if math.isfinite(hs) else H_MAX
            boxes[(f, "arrest")].left = ha if math.isfinite(ha) else 1e9
        frc_span.location = frc if math.isfinite(frc) else None
        frc_span.visible = math.isfinite(frc)
        t1_span.location = float(v["theta1_deg"])
        t2_span.location = float(v["theta2_deg"])
        regimes.text = (f"regimes: no flow below h_stop/d = {hs:.4g} (Pouliquen, bare bed); "
                        f"arrest by the forest above h_arrest/d = "
                        f"{ha:.4g}; " if math.isfinite(ha) else
                        f"regimes: no flow below h_stop/d = {hs:.4g} (Pouliquen, bare bed); "
                        "no forest arrest (χ = 0 or β = 0); ")
        regimes.text += (f"inertial drag dominates above Fr_c = √(β/C_d) = {frc:.4g}"
                         if math.isfinite(frc) else "no inertial drag (C_d = 0)")
        if flow is not None:
            th = np.asarray(flow.theta_deg)
            ch = np.asarray(flow.chi_per_cm2)
            near = (np.abs(th - v["theta_deg"]) <= 0.25) & (np.abs(ch - v["chi_per_cm2"]) <= 0.02)
            hd = np.asarray(flow.h_over_d)
            qt = np.asarray(flow.Q_tilde)
            at_h = (np.abs(ch - v["chi_per_cm2"]) <= 0.02) & (np.abs(hd - v["h_over_d"]) <= 1.0)
            # the table points change only when the selection does: no redraw otherwise
            if not np.array_equal(state.get("near", ()), near):
                data_near.data = {"h_over_d": hd[near], "Q_tilde": qt[near],
                                  "theta_deg": th[near]}
                state["near"] = near
            if not np.array_equal(state.get("at_h", ()), at_h):
                data_theta.data = {"h_over_d": hd[at_h], "Q_tilde": qt[at_h],
                                   "theta_deg": th[at_h]}
                state["at_h"] = at_h
        if band_too and posterior is not None:
            lo, hi = band(v, posterior, law=law)
            band_src.data.update({"lo": lo, "hi": hi})
            state["band"] = (lo, hi)

    def on_change(attr: str, old: Any, new: Any) -> None:
        with batched():
            refresh()

    for s in sliders.values():
        s.on_change("value", on_change)
    law_select.on_change("value", on_change)
    refresh()

    def collect() -> tuple[dict[str, Any], Any]:
        cur = state["curves"]
        lo, hi = state.get("band", (np.full(N_CURVE, np.nan), np.full(N_CURVE, np.nan)))
        cols = {"h_over_d": cur["h_over_d"], "Q_tilde": cur["Q_tilde"], "U_m_s": cur["U_m_s"],
                "Fr": cur["Fr"], "Q_tilde_band_lo": lo, "Q_tilde_band_hi": hi,
                "theta_deg": cur["theta_deg"], "Q_tilde_vs_theta": cur["Q_tilde_theta"]}
        v = {n: s.value for n, s in sliders.items()}

        def draw(fig: Any) -> None:
            axs = fig.subplots(1, 3)
            axs[0].fill_between(cur["h_over_d"], lo, hi, alpha=0.25)
            axs[0].plot(cur["h_over_d"], cur["Q_tilde"])
            if flow is not None:
                axs[0].plot(data_near.data["h_over_d"], data_near.data["Q_tilde"], "o", ms=4)
            axs[0].set(xlabel="h/d", ylabel="Q̃")
            axs[1].plot(cur["h_over_d"], cur["U_m_s"])
            axs[1].set(xlabel="h/d", ylabel="U (m/s)")
            axs[2].plot(cur["h_over_d"], cur["Fr"])
            axs[2].set(xlabel="h/d", ylabel="Fr")
            fig.suptitle(f"θ = {v['theta_deg']:.4g}°, χ = {v['chi_per_cm2']:.4g} cm⁻²")
            fig.tight_layout()

        return cols, draw

    controls = column(law_select, *sliders.values())
    figs = gridplot([[fq, fu], [ff, ft]], toolbar_location="right")
    layout = row(controls, column(readout, regimes, band_note, figs,
                                  export_button(ctx, "model", collect)))
    return "Model", layout
