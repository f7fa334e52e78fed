"""Design view: the forest density that cuts the steady flux to a target ratio.

The numbers are those of :func:`pillarflow.design.critical_density` (χ_c, stems per
hectare, spacing χ^(-1/2), forest term βχhD) and, with a loaded posterior, of
:func:`pillarflow.ensemble.design.design_with_confidence` (the density reaching the
target with the chosen probability over the fit's posterior). The curve is
Q(χ)/Q(0) from :func:`pillarflow.steady.flux_ratio` at the same θ and h.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...design import M2_PER_HECTARE, critical_density
from ...errors import PillarflowError
from ...params import PAPER, PER_CM2
from ...steady import flux_ratio
from ._common import export_button

N_CURVE = 160

PRESETS = {
    "lab (paper: D = 2 mm, h = 4.5 mm)": (PAPER.drag.pillar_diameter_m,
                                          10 * PAPER.grains.diameter_m),
    "field (trees: D = 0.2 m, h = 1 m)": (0.2, 1.0),
}


def design_point(theta_deg: float, h_m: float, pillar_diameter_m: float, target_ratio: float,
                 *, inertial: bool = True, posterior: Any = None, confidence: float = 0.95,
                 n_draws: int = 200, seed: int = 0) -> dict[str, Any]:
    """χ_c and its derived numbers (and the confident density with a posterior)."""
    params = PAPER.replace(pillar_diameter_m=pillar_diameter_m)
    theta = math.radians(theta_deg)
    res = critical_density(theta, h_m, target_ratio, params=params, inertial=inertial)
    out: dict[str, Any] = {"chi_c_m2": res.chi_m2, "chi_c_per_cm2": res.chi_per_cm2,
                           "stems_per_ha": res.stems_per_hectare, "spacing_m": res.spacing_m,
                           "forest_term": res.forest_term, "inertial": res.inertial}
    if posterior is not None:
        from ...ensemble.design import design_with_confidence

        conf = design_with_confidence(theta, h_m, target_ratio, posterior,
                                      confidence=confidence, params=params,
                                      inertial=inertial, n_draws=n_draws, seed=seed)
        out["confident"] = conf.to_dict()
    return out


def confident_text(cd: dict[str, Any], source: str) -> str:
    """The readout of :meth:`ConfidentDensity.to_dict` ``cd``: four numbers, each named.

    The c-quantile of χ_c over the posterior (the design density), its Monte-Carlo
    interval (the sampling error of that quantile from the finite draws, not the spread of
    χ_c), the best-fit χ_c (at the fit's mean parameters) and the central interval of χ_c
    (its 2.5 % and 97.5 % quantiles: the uncertainty of χ_c itself); densities in m⁻².
    """
    q = cd["chi_c_quantile_per_m2"]
    mlo, mhi = cd["chi_c_quantile_mc_interval_per_m2"]
    clo, chi = cd["chi_c_central_interval_per_m2"]
    mc_pct = 100 * cd.get("chi_c_quantile_mc_interval_level", 0.95)
    ce_pct = 100 * cd.get("chi_c_central_interval_level", 0.95)
    return (f"<b>with {cd['confidence']:.0%} confidence</b> (posterior {source}, "
            f"{cd['n_used']} of {cd['n_draws']} draws): "
            f"<b>c-quantile of χ_c</b> χ = <span class='chi_quantile'>{q:.5g}</span> m⁻² = "
            f"{cd['chi_c_quantile_per_cm2']:.5g} cm⁻² = {q * 1e4:.5g} stems/ha, spacing "
            f"{cd['spacing_m']:.4g} m"
            f"<br>Monte-Carlo {mc_pct:.0f} % interval of that quantile (finite draws): "
            f"<span class='chi_mc'>{mlo:.4g}–{mhi:.4g}</span> m⁻²"
            f"<br>best-fit χ_c (fit's mean parameters): "
            f"<span class='chi_best'>{cd['chi_c_best_fit_per_m2']:.5g}</span> m⁻²"
            f"<br>central {ce_pct:.0f} % interval of χ_c over the posterior: "
            f"<span class='chi_central'>{clo:.4g}–{chi:.4g}</span> m⁻² "
            f"(shaded; solid orange line: the c-quantile, dotted: the best fit)")


def build(ctx: Any) -> tuple[str, Any]:
    from bokeh.layouts import column, row
    from bokeh.models import (
        BoxAnnotation,
        Checkbox,
        ColumnDataSource,
        Div,
        NumericInput,
        Select,
        Slider,
        Span,
    )
    from bokeh.plotting import figure

    posterior = ctx.loaded.posterior[0] if ctx.loaded.posterior else None
    preset = Select(title="scale", value=next(iter(PRESETS)), options=list(PRESETS),
                    name="design_preset", width=280)
    theta = Slider(title="θ (°)", start=22.5, end=36.0, step=0.1, value=29.5,
                   name="design_theta_deg", width=280)
    h_in = NumericInput(title="flow thickness h (m)", value=PRESETS[preset.value][1],
                        mode="float", low=1e-5, high=50.0, name="design_h_m", width=280)
    d_in = NumericInput(title="pillar / trunk diameter D (m)", value=PRESETS[preset.value][0],
                        mode="float", low=1e-4, high=5.0, name="design_D_m", width=280)
    target = Slider(title="target Q(χ)/Q(0)", start=0.05, end=0.95, step=0.01, value=0.67,
                    name="design_target", width=280)
    conf = Slider(title="confidence (with a posterior)", start=0.5, end=0.99, step=0.01,
                  value=0.95, name="design_confidence", width=280,
                  disabled=posterior is None)
    draws = NumericInput(title="posterior draws", value=200, mode="int", low=10, high=5000,
                         name="design_draws", width=280, disabled=posterior is None)
    inertial = Checkbox(label="inertial drag (C_d term)", active=True, name="design_inertial")
    readout = Div(text="", name="design_readout", width=620, styles={"font-size": "14px"})
    src = ColumnDataSource({"chi_per_cm2": [], "ratio": []})
    fig = figure(width=620, height=360, title="flux ratio Q(χ)/Q(0) at this θ and h",
                 x_axis_label="χ (cm⁻²)", y_axis_label="Q(χ)/Q(0)",
                 tools="pan,wheel_zoom,box_zoom,reset,save,hover", name="design_fig")
    fig.line("chi_per_cm2", "ratio", source=src, line_width=2)
    t_span = Span(location=0.67, dimension="width", line_dash="dashed", line_color="#d62728")
    c_span = Span(location=0, dimension="height", line_color="black")
    ci_box = BoxAnnotation(left=0, right=0, fill_color="#ff7f0e", fill_alpha=0.2,
                           visible=False)
    conf_span = Span(location=0, dimension="height", line_color="#ff7f0e", line_width=2,
                     visible=False)
    best_span = Span(location=0, dimension="height", line_color="#ff7f0e", line_width=1,
                     line_dash="dotted", visible=False)
    for a in (t_span, c_span, ci_box, conf_span, best_span):
        fig.add_layout(a)
    state: dict[str, Any] = {}

    def refresh(*_: Any) -> None:
        th, h, big_d, r = float(theta.value), float(h_in.value or 0), float(d_in.value or 0), \
            float(target.value)
        t_span.location = r
        try:
            res = design_point(th, h, big_d, r, inertial=bool(inertial.active),
                               posterior=posterior, confidence=float(conf.value),
                               n_draws=int(draws.value or 200))
        except (PillarflowError, ValueError) as exc:
            readout.text = f"<b>no design:</b> {exc}"
            src.data = {"chi_per_cm2": [], "ratio": []}
            state.clear()
            return
        chi_c = res["chi_c_per_cm2"]
        top = chi_c * 2.0 if chi_c > 0 else 1.0
        if "confident" in res:
            top = max(top, 1.3 * res["confident"]["chi_c_quantile_per_cm2"])
        params = PAPER.replace(pillar_diameter_m=big_d)
        if not inertial.active:
            params = params.replace(cd=0.0)
        chi_max_cm2 = 0.999 / (big_d**2 * PER_CM2)
        grid = np.linspace(0.0, min(top, chi_max_cm2), N_CURVE)
        ratio = np.asarray(flux_ratio(math.radians(th), h, grid * PER_CM2, params=params),
                           dtype=float)
        src.data = {"chi_per_cm2": grid, "ratio": np.where(np.isfinite(ratio), ratio, np.nan)}
        c_span.location = chi_c
        text = (f"<b>χ_c = {res['chi_c_m2']:.5g} m⁻² = {chi_c:.5g} cm⁻² = "
                f"<span class='stems'>{res['stems_per_ha']:.5g}</span> stems/ha</b>, spacing "
                f"{res['spacing_m']:.4g} m, forest term βχhD = {res['forest_term']:.4g} "
                f"({'inertial' if res['inertial'] else 'non-inertial, C_d = 0'})")
        if "confident" in res:
            cd = res["confident"]
            text += "<br>" + confident_text(cd, posterior.source)
            lo, hi = cd["chi_c_central_interval_per_m2"]
            conf_span.location = cd["chi_c_quantile_per_cm2"]
            conf_span.visible = True
            best_span.location = cd["chi_c_best_fit_per_cm2"]
            best_span.visible = bool(np.isfinite(best_span.location))
            ci_box.left, ci_box.right = lo / PER_CM2, hi / PER_CM2
            ci_box.visible = bool(np.isfinite(lo) and np.isfinite(hi))
        else:
            text += "<br>load a fits.json to design at a confidence over the fit's posterior"
        readout.text = text
        state.update(res=res, grid=grid, ratio=ratio, inputs=(th, h, big_d, r))

    def on_preset(attr: str, old: Any, new: Any) -> None:
        big_d, h = PRESETS[new]
        d_in.value, h_in.value = big_d, h  # each fires refresh

    preset.on_change("value", on_preset)
    for w in (theta, target, conf):
        w.on_change("value", lambda a, o, n: refresh())
    for w in (h_in, d_in, draws):
        w.on_change("value", lambda a, o, n: refresh())
    inertial.on_change("active", lambda a, o, n: refresh())
    refresh()

    def collect() -> tuple[dict[str, Any], Any]:
        res = state.get("res", {})
        th, h, big_d, r = state.get("inputs", (np.nan,) * 4)
        cols = {"chi_per_cm2": state.get("grid", []), "flux_ratio": state.get("ratio", []),
                "theta_deg": [th], "h_m": [h], "pillar_diameter_m": [big_d],
                "target_ratio": [r], "chi_c_m2": [res.get("chi_c_m2", np.nan)],
                "chi_c_stems_per_ha": [res.get("stems_per_ha", np.nan)],
                "spacing_m": [res.get("spacing_m", np.nan)]}
        if "confident" in res:
            cd = res["confident"]
            cols["chi_c_quantile_per_m2"] = [cd["chi_c_quantile_per_m2"]]
            cols["chi_c_quantile_mc_interval_per_m2"] = [cd["chi_c_quantile_mc_interval_per_m2"]]
            cols["chi_c_best_fit_per_m2"] = [cd["chi_c_best_fit_per_m2"]]
            cols["chi_c_central_interval_per_m2"] = [cd["chi_c_central_interval_per_m2"]]
            cols["confidence"] = [res["confident"]["confidence"]]

        def draw(f: Any) -> None:
            ax = f.subplots()
            ax.plot(state.get("grid", []), state.get("ratio", []))
            ax.axhline(r, ls="--", color="C3")
            if res:
                ax.axvline(res["chi_c_per_cm2"], color="k")
            ax.set(xlabel="χ (cm⁻²)", ylabel="Q(χ)/Q(0)",
                   title=f"θ = {th:.4g}°, h = {h:.4g} m, D = {big_d:.4g} m")

        return cols, draw

    controls = column(preset, theta, h_in, d_in, target, inertial, conf, draws)
    layout = row(controls, column(readout, fig, export_button(ctx, "design", collect)))
    return "Design", layout


__all__ = ["M2_PER_HECTARE", "build", "confident_text", "design_point"]
