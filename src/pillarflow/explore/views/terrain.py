"""Terrain run view: peak fields over a hillshade, snapshots in time, a cell's history.

What is drawn is read from the run's own files (``terrain_run.nc``, ``path.geojson``,
``case.toml``): the peak thickness, speed, pressure (ρ|u|², kPa), travel time and final
thickness; the release (its outline), the forest (the outline of n·D > 0) and the runout
path; the snapshots of h and |u| on a time slider. Tapping a cell shows its series
h(t), |u|(t) and ρ|u|²(t) from the snapshots (ρ the run's flow density). With two runs
loaded, a second run can be chosen: the map then shows the difference A − B of the field
and the profile plot the two runs along A's path.

The ``design map`` layer is :func:`pillarflow.terrain.design_map.design_map` computed on
demand on the run's DEM and forest (from its ``case.toml``) for a chosen flow depth h,
target ratio and design trunk diameter: the required stems per hectare of map, or the same
as χ_c in cm⁻²; the cells outside θ1 < θ < θ2 are drawn in the classes and colours of the
static ``design_map.png`` (:data:`pillarflow.terrain.design_map.REGIME_STYLE`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..loaders import TerrainRun
from ._common import batched, export_button, for_image, hillshade, image_frame

FIELDS = {
    "peak_thickness_m": ("peak thickness (m)", "Viridis256"),
    "peak_speed_m_s": ("peak speed (m/s)", "Plasma256"),
    "peak_pressure_kPa": ("peak pressure ρ|u|² (kPa)", "Inferno256"),
    "travel_time_s": ("travel time to first arrival (s)", "Turbo256"),
    "final_thickness_m": ("final thickness, the deposit (m)", "Viridis256"),
}
DESIGN_LAYERS = {
    "none": "no design layer",
    "required_stems_per_ha": "design map: required stems per ha of map",
    "chi_c_per_cm2": "design map: required density χ_c (cm⁻², per map area)",
}
"""The design-map layers (``required_stems_per_ha`` / 10⁸ is χ_c in cm⁻²)."""
EMPTY_IS_ZERO = {"peak_thickness_m", "peak_speed_m_s", "peak_pressure_kPa",
                 "final_thickness_m"}


def outlines(run: TerrainRun, mask: np.ndarray | None) -> dict[str, list]:
    """Outline of a boolean mask as Bokeh multi_line columns (contour 0.5 of the mask)."""
    if mask is None or not np.any(mask):
        return {"xs": [], "ys": []}
    import contourpy

    xx, yy = np.meshgrid(run.x_m, run.y_m)
    lines = contourpy.contour_generator(xx, yy, mask.astype(float)).lines(0.5)
    return {"xs": [ln[:, 0] for ln in lines], "ys": [ln[:, 1] for ln in lines]}


def path_profile(run: TerrainRun, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``values`` sampled at the path's vertices (nearest cell) against distance s (m)."""
    if run.path_xy_m is None or len(run.path_xy_m) < 2:
        return np.zeros(0), np.zeros(0)
    xy = run.path_xy_m
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    out = np.full(len(xy), np.nan)
    for i, (x, y) in enumerate(xy):
        cell = run.cell_of(float(x), float(y))
        if cell is not None:
            out[i] = values[cell]
    return s, out


def cell_series(run: TerrainRun, row: int, col: int) -> dict[str, np.ndarray]:
    """h, |u| and ρ|u|² (kPa) of one cell at every snapshot."""
    h = np.asarray(run.snap_h_m[:, row, col], float)
    u = np.asarray(run.snap_speed_m_s[:, row, col], float)
    return {"time_s": run.snap_time_s, "h_m": h, "speed_m_s": u,
            "pressure_kPa": run.flow_density_kg_m3 * u**2 / 1e3}


def run_grid(run: TerrainRun) -> Any:
    """The :class:`~pillarflow.terrain.rasters.Grid` of a run (from its cell centres)."""
    from ...terrain.rasters import Grid

    dx = run.cell_size_m
    ny, nx = run.shape
    return Grid(nrows=ny, ncols=nx, cell_size_m=dx, x_west_m=float(run.x_m[0]) - dx / 2,
                y_north_m=float(run.y_m[0]) + dx / 2)


def design_layer(run: TerrainRun, layer: str, *, h_m: float, target_ratio: float,
                 design_diameter_m: float | None = None, theta1_deg: float | None = None,
                 theta2_deg: float | None = None, beta: float | None = None
                 ) -> tuple[np.ndarray, Any]:
    """``(values, design_map)`` of a design layer on the run's DEM and forest.

    ``values`` is the :class:`~pillarflow.terrain.design_map.DesignMap`'s
    ``required_stems_per_ha`` (``layer = "required_stems_per_ha"``) or that divided by
    10⁸ (stems per cm² of map, ``"chi_c_per_cm2"``), NaN outside θ1 < θ < θ2 (those cells
    are in ``design_map.regime``). Without the run's stems and diameters (a case given as
    n·D only, or no case) the map is bare and ``design_diameter_m`` is needed.
    """
    from ...errors import ParameterError
    from ...terrain.design_map import STEADY, design_map

    if layer not in DESIGN_LAYERS or layer == "none":
        raise ParameterError(f"layer = {layer!r}; valid: "
                             + ", ".join(k for k in DESIGN_LAYERS if k != "none"))
    n, d = run.forest_stems_per_m2, run.tree_diameter_m
    if n is None or d is None:
        n = d = np.zeros(run.shape)
    # θ1, θ2, β left out take design_map's own defaults (the paper's, one source)
    law = {k: v for k, v in (("theta1_deg", theta1_deg), ("theta2_deg", theta2_deg),
                             ("beta", beta)) if v is not None}
    dm = design_map(run.elevation_m, run_grid(run), n, d, h_m=h_m, target_ratio=target_ratio,
                    design_diameter_m=design_diameter_m, **law)
    need = np.where(dm.regime == STEADY, dm.required_stems_per_ha, np.nan)
    return (need if layer == "required_stems_per_ha" else need / 1e8), dm


def _shade(run: TerrainRun) -> np.ndarray:
    cached = getattr(run, "_hillshade", None)
    if cached is None:
        cached = for_image(hillshade(run.elevation_m, run.cell_size_m))
        object.__setattr__(run, "_hillshade", cached)
    return cached


def build(ctx: Any) -> tuple[str, Any]:
    from bokeh.events import Tap
    from bokeh.layouts import column, row
    from bokeh.models import (
        ColorBar,
        ColumnDataSource,
        Div,
        LinearColorMapper,
        NumericInput,
        Select,
        Slider,
    )
    from bokeh.palettes import Greys256, RdBu11
    from bokeh.plotting import figure

    runs = {r.name: r for r in ctx.loaded.terrain}
    names = list(runs)
    if len(set(names)) != len(names):  # two runs of the same folder name
        runs = {f"{i + 1}: {r.name}": r for i, r in enumerate(ctx.loaded.terrain)}
        names = list(runs)
    run_sel = Select(title="run A", value=names[0], options=names, name="terrain_run",
                     width=240)
    cmp_sel = Select(title="compare with run B (map shows A − B)", value="none",
                     options=["none", *names[1:]], name="terrain_compare", width=240,
                     disabled=len(names) < 2)
    field_sel = Select(title="field", value="peak_pressure_kPa", name="terrain_field",
                       options=[(k, v[0]) for k, v in FIELDS.items()], width=240)
    run0 = runs[names[0]]
    design_sel = Select(title="design map layer (pillarflow design map, on demand)",
                        value="none", options=list(DESIGN_LAYERS.items()),
                        name="terrain_design_layer", width=300)
    design_h = NumericInput(title="design: flow depth h (m)", value=1.0, mode="float",
                            low=1e-3, high=1e4, name="terrain_design_h_m", width=160)
    design_r = NumericInput(title="design: target Q/Q0", value=0.67, mode="float", low=0.01,
                            high=0.99, name="terrain_design_target", width=160)
    design_d = NumericInput(title="design: trunk D where no trees (m)", value=0.2,
                            mode="float", low=0.01, high=3.0, name="terrain_design_D_m",
                            width=200)
    n_snap = max(len(run0.snap_time_s), 1)
    tslider = Slider(title="snapshot (the time is shown below)", start=0,
                     end=max(n_snap - 1, 1), step=1, value=min(n_snap - 1, n_snap // 2),
                     name="terrain_time", width=480)
    frame = image_frame(run0.x_m, run0.y_m)
    ny, nx = run0.shape
    w_px = 560
    h_px = int(max(260, min(600, w_px * frame["dh"] / frame["dw"] + 110)))

    def new_map(title: str, fig_name: str) -> Any:
        f = figure(width=w_px, height=h_px, title=title, match_aspect=True,
                   x_axis_label="x (m)", y_axis_label="y (m)", name=fig_name,
                   tools="pan,wheel_zoom,box_zoom,reset,save,tap")
        f.x_range.range_padding = f.y_range.range_padding = 0
        return f

    shade_src = ColumnDataSource({"image": [_shade(run0)], **{k: [v] for k, v in frame.items()}})
    field_src = ColumnDataSource({"image": [np.zeros((ny, nx), np.float32)],
                                  **{k: [v] for k, v in frame.items()}}, name="field_source")
    snap_src = ColumnDataSource({"image": [np.zeros((ny, nx), np.float32)],
                                 **{k: [v] for k, v in frame.items()}}, name="snap_source")
    release_src = ColumnDataSource(outlines(run0, None))
    forest_src = ColumnDataSource(outlines(run0, None))
    path_src = ColumnDataSource({"x": [], "y": []})
    runout_src = ColumnDataSource({"x": [], "y": []})
    tap_src = ColumnDataSource({"x": [], "y": []})
    grey = LinearColorMapper(palette=Greys256, low=0, high=1)
    field_map = LinearColorMapper(palette="Inferno256", low=0, high=1, nan_color=(0, 0, 0, 0))
    snap_map = LinearColorMapper(palette="Viridis256", low=0, high=1, nan_color=(0, 0, 0, 0))

    from ...terrain.design_map import ABOVE_THETA2, BELOW_THETA1, REGIME_STYLE, STEADY

    regime_src = ColumnDataSource({"image": [np.full((ny, nx), np.nan, np.float32)],
                                   **{k: [v] for k, v in frame.items()}},
                                  name="design_regime_source")
    regime_map = LinearColorMapper(palette=[REGIME_STYLE[BELOW_THETA1][0],
                                            REGIME_STYLE[ABOVE_THETA2][0]],
                                   low=0.5, high=2.5, nan_color=(0, 0, 0, 0))
    fmap = new_map("peak pressure", "terrain_map")
    smap = new_map("thickness at t", "terrain_snapshot")
    for f, src, cmap in ((fmap, field_src, field_map), (smap, snap_src, snap_map)):
        f.image("image", x="x", y="y", dw="dw", dh="dh", source=shade_src, color_mapper=grey)
        f.image("image", x="x", y="y", dw="dw", dh="dh", source=src, color_mapper=cmap,
                global_alpha=0.8)
        f.multi_line("xs", "ys", source=release_src, line_color="#1f77b4", line_width=2,
                     legend_label="release")
        f.multi_line("xs", "ys", source=forest_src, line_color="#2ca02c", line_width=2,
                     legend_label="forest")
        f.line("x", "y", source=path_src, line_color="white", line_dash="dashed",
               line_width=2, legend_label="path")
        f.scatter("x", "y", source=runout_src, marker="x", size=14, line_width=3,
                  color="red", legend_label="runout")
        f.scatter("x", "y", source=tap_src, marker="circle", size=10, fill_color=None,
                  line_color="cyan", line_width=2)
        f.legend.label_text_font_size = "8pt"
        f.legend.background_fill_alpha = 0.6
        f.legend.location = "top_left"
        f.add_layout(f.legend[0], "below")
        f.legend.orientation = "horizontal"
        f.add_layout(ColorBar(color_mapper=cmap, width=10), "right")

    regime_img = fmap.image("image", x="x", y="y", dw="dw", dh="dh", source=regime_src,
                            color_mapper=regime_map, global_alpha=0.85, visible=False)
    regime_keys = []
    for code in (BELOW_THETA1, ABOVE_THETA2):
        colour, _hatch, _text = REGIME_STYLE[code]
        # one NaN point: drawn nowhere, but the legend gets its swatch
        regime_keys.append(fmap.scatter([math.nan], [math.nan], marker="square", size=12,
                                        fill_color=colour, line_color="#333333",
                                        legend_label=f"regime {code}", visible=False))
    fmap.legend.ncols = 2  # three rows: the regime texts are long
    ts_src = ColumnDataSource({"time_s": [], "h_m": [], "speed_m_s": [], "pressure_kPa": []},
                              name="cell_series")
    ts_figs = []
    for col, label, color in (("h_m", "h (m)", "#1f77b4"), ("speed_m_s", "|u| (m/s)", "#ff7f0e"),
                              ("pressure_kPa", "ρ|u|² (kPa)", "#d62728")):
        f = figure(width=300, height=200, title=f"tapped cell: {label}", x_axis_label="t (s)",
                   y_axis_label=label, tools="pan,wheel_zoom,reset,save,hover")
        f.line("time_s", col, source=ts_src, color=color, line_width=2)
        f.scatter("time_s", col, source=ts_src, color=color, size=4)
        ts_figs.append(f)
    prof_src = ColumnDataSource({"s_m": [], "a": [], "b": []})
    prof = figure(width=560, height=240, title="along the path: peak pressure (kPa)",
                  x_axis_label="s along the path (m)", y_axis_label="peak pressure (kPa)",
                  tools="pan,wheel_zoom,reset,save,hover")
    prof.line("s_m", "a", source=prof_src, line_width=2, legend_label="run A")
    prof.line("s_m", "b", source=prof_src, line_width=2, color="#ff7f0e", line_dash="dashed",
              legend_label="run B")
    prof.legend.label_text_font_size = "8pt"

    info = Div(text="", name="terrain_info", width=1100)
    snap_info = Div(text="", name="terrain_snapshot_readout", width=560, height=20)
    cell_info = Div(text="tap a cell on either map for its time series",
                    name="terrain_cell_readout", width=900)
    state: dict[str, Any] = {"cell": None}

    def current() -> tuple[TerrainRun, TerrainRun | None]:
        a = runs[run_sel.value]
        b = runs.get(cmp_sel.value) if cmp_sel.value != "none" else None
        if b is not None and (b.shape != a.shape or b is a):
            b = None
        return a, b

    def show_field() -> None:
        a, b = current()
        key = field_sel.value
        label, palette = FIELDS[key]
        va = a.fields.get(key, np.full(a.shape, np.nan))
        on = design_sel.value != "none"
        regime_img.visible = on
        for k in regime_keys:
            k.visible = on
        for item in fmap.legend[0].items:
            if any(k in item.renderers for k in regime_keys):
                item.visible = on
        if on:
            show_design(a)
        elif b is not None:
            vb = b.fields.get(key, np.full(b.shape, np.nan))
            diff = np.where(np.isnan(va) & np.isnan(vb), np.nan,
                            np.nan_to_num(va) - np.nan_to_num(vb))
            img = for_image(diff)
            lim = float(np.nanmax(np.abs(diff))) if np.any(np.isfinite(diff)) else 1.0
            field_map.palette = list(reversed(RdBu11))
            field_map.low, field_map.high = -(lim or 1.0), lim or 1.0
            img = np.where(img == 0, np.nan, img).astype(np.float32)
            fmap.title.text = f"{label}: {run_sel.value} − {cmp_sel.value}"
            state["shown"] = diff
        else:
            img = for_image(va, zero_is_empty=key in EMPTY_IS_ZERO)
            field_map.palette = palette
            finite = img[np.isfinite(img)]
            field_map.low = float(finite.min()) if finite.size and key == "travel_time_s" else 0.0
            field_map.high = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
            fmap.title.text = f"{label}: {run_sel.value}"
            state["shown"] = va
        if not on:
            field_src.data = {"image": [img],
                              **{k: [v] for k, v in image_frame(a.x_m, a.y_m).items()}}
        s, pa = path_profile(a, a.fields.get(key, np.full(a.shape, np.nan)))
        # run B on the same grid, sampled along run A's path (the two runout profiles)
        pb = (path_profile(a, b.fields.get(key, np.full(b.shape, np.nan)))[1]
              if b is not None else np.full(s.shape, np.nan))
        prof_src.data = {"s_m": s, "a": pa, "b": pb}
        prof.title.text = f"along run A's path: {label}"
        prof.yaxis.axis_label = label

    def show_design(a: TerrainRun) -> None:
        """The design layer on the left map, the regime classes over it."""
        from ...errors import PillarflowError

        frame_a = {k: [v] for k, v in image_frame(a.x_m, a.y_m).items()}
        has_trees = a.forest_stems_per_m2 is not None and np.any(a.forest_stems_per_m2 > 0)
        try:
            vals, dm = design_layer(a, design_sel.value, h_m=float(design_h.value or 0),
                                    target_ratio=float(design_r.value or 0),
                                    design_diameter_m=None if has_trees
                                    else float(design_d.value or 0))
        except PillarflowError as exc:
            fmap.title.text = f"design map: {exc}"
            field_src.data = {"image": [np.full(a.shape, np.nan, np.float32)], **frame_a}
            regime_src.data = {"image": [np.full(a.shape, np.nan, np.float32)], **frame_a}
            state["shown"] = np.full(a.shape, np.nan)
            return
        img = for_image(vals)
        finite = img[np.isfinite(img)]
        field_map.palette = "Viridis256"
        field_map.low = float(finite.min()) if finite.size else 0.0
        field_map.high = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
        reg = for_image(np.where(dm.regime == STEADY, np.nan, dm.regime))
        field_src.data = {"image": [img], **frame_a}
        regime_src.data = {"image": [reg], **frame_a}
        for k, code in zip(regime_keys, (BELOW_THETA1, ABOVE_THETA2), strict=True):
            text = REGIME_STYLE[code][2].format(t1=dm.theta1_deg, t2=dm.theta2_deg)
            for item in fmap.legend[0].items:
                if k in item.renderers:
                    item.label = {"value": text}
        fmap.title.text = (f"{DESIGN_LAYERS[design_sel.value]}: h = {dm.h_m:g} m, "
                           f"Q/Q0 = {dm.target_ratio:g} ({run_sel.value})")
        state["shown"] = vals
        state["design"] = dm

    def show_run() -> None:
        a, _ = current()
        state["cell"] = default_cell(a)
        frame_a = {k: [v] for k, v in image_frame(a.x_m, a.y_m).items()}
        shade_src.data = {"image": [_shade(a)], **frame_a}
        release_src.data = outlines(a, None if a.release_m is None else a.release_m > 0)
        forest = a.forest_nd_per_m
        forest_src.data = outlines(a, None if forest is None else forest > 0)
        path_src.data = ({"x": a.path_xy_m[:, 0], "y": a.path_xy_m[:, 1]}
                         if a.path_xy_m is not None else {"x": [], "y": []})
        sm = a.summary
        if "runout_x_m" in sm and "runout_y_m" in sm:
            runout_src.data = {"x": [sm["runout_x_m"]], "y": [sm["runout_y_m"]]}
        n = max(len(a.snap_time_s), 1)
        tslider.end = max(n - 1, 1)
        if tslider.value > n - 1:
            tslider.value = n - 1
        hmax = float(np.nanmax(a.snap_h_m)) if a.snap_h_m.size else 1.0
        snap_map.high = hmax if hmax > 0 else 1.0
        bits = [f"<b>{run_sel.value}</b>: {ny}×{nx} cells of {a.cell_size_m:g} m"]
        for k, lab, unit in (("runout_m", "runout", "m"), ("max_pressure_kPa", "max pressure",
                             "kPa"), ("max_speed_m_s", "max speed", "m/s"),
                             ("max_thickness_m", "max thickness", "m"),
                             ("affected_area_m2", "affected area", "m²"),
                             ("t_stop_s", "stopped at", "s")):
            if isinstance(sm.get(k), (int, float)):
                bits.append(f"{lab} {sm[k]:.4g} {unit}")
        bits.extend(a.notes)
        info.text = "; ".join(bits)
        show_field()
        show_snapshot()
        show_cell()

    def show_snapshot() -> None:
        a, _ = current()
        if not len(a.snap_time_s):
            snap_info.text = "this run has no snapshots"
            return
        k = int(min(max(tslider.value, 0), len(a.snap_time_s) - 1))
        h = a.snap_h_m[k]
        snap_src.data = {"image": [for_image(h, zero_is_empty=True)],
                         **{kk: [v] for kk, v in image_frame(a.x_m, a.y_m).items()}}
        t = float(a.snap_time_s[k])
        smap.title.text = f"thickness at t = {t:.4g} s (snapshot {k + 1} of {len(a.snap_time_s)})"
        vol = float(np.sum(h, dtype=float)) * a.cell_size_m**2
        text = (f"t = <span class='t'>{t:.6g}</span> s: max h = "
                f"<span class='hmax'>{float(np.max(h)):.6g}</span> m, Σh·ΔA = {vol:.5g} m³")
        cell = state["cell"]
        if cell is not None:
            text += f"; tapped cell h = {float(h[cell]):.4g} m"
        snap_info.text = text

    def show_cell() -> None:
        a, _ = current()
        cell = state["cell"]
        if cell is None:
            ts_src.data = {"time_s": [], "h_m": [], "speed_m_s": [], "pressure_kPa": []}
            tap_src.data = {"x": [], "y": []}
            return
        r, c = cell
        ts_src.data = cell_series(a, r, c)
        tap_src.data = {"x": [float(a.x_m[c])], "y": [float(a.y_m[r])]}
        tt = a.fields.get("travel_time_s", np.full(a.shape, np.nan))[r, c]
        cell_info.text = (f"cell (x = {a.x_m[c]:.1f} m, y = {a.y_m[r]:.1f} m): peak pressure "
                          f"{a.fields['peak_pressure_kPa'][r, c]:.4g} kPa, peak speed "
                          f"{a.fields['peak_speed_m_s'][r, c]:.4g} m/s, peak thickness "
                          f"{a.fields['peak_thickness_m'][r, c]:.4g} m, first arrival "
                          + (f"{tt:.4g} s" if math.isfinite(tt) else "never"))

    def default_cell(a: TerrainRun) -> tuple[int, int] | None:
        """Where the path enters the forest (else the cell of the largest peak pressure)."""
        if a.path_xy_m is not None and a.forest_nd_per_m is not None:
            for x, y in a.path_xy_m:
                cell = a.cell_of(float(x), float(y))
                if cell is not None and a.forest_nd_per_m[cell] > 0:
                    return cell
        p = a.fields.get("peak_pressure_kPa")
        if p is None or not np.any(np.isfinite(p)):
            return None
        return tuple(int(i) for i in np.unravel_index(np.nanargmax(p), p.shape))

    def on_tap(event: Any) -> None:
        a, _ = current()
        cell = a.cell_of(float(event.x), float(event.y))
        if cell is not None:
            state["cell"] = cell
            show_cell()
            show_snapshot()

    fmap.on_event(Tap, on_tap)
    smap.on_event(Tap, on_tap)
    run_sel.on_change("value", lambda at, o, n: show_run())
    cmp_sel.on_change("value", lambda at, o, n: show_field())
    field_sel.on_change("value", lambda at, o, n: show_field())
    for w in (design_sel, design_h, design_r, design_d):
        w.on_change("value", lambda at, o, n: show_field())
    def on_time(attr: str, old: Any, new: Any) -> None:
        with batched():
            show_snapshot()

    tslider.on_change("value", on_time)
    show_run()

    def collect() -> tuple[dict[str, Any], Any]:
        a, b = current()
        xx, yy = np.meshgrid(a.x_m, a.y_m)
        k = int(min(max(tslider.value, 0), max(len(a.snap_time_s) - 1, 0)))
        shown = state["shown"]
        if design_sel.value != "none":
            shown_name = design_sel.value
        else:
            shown_name = field_sel.value + ("_A_minus_B" if b is not None else "")
        cols = {"x_m": xx.ravel(), "y_m": yy.ravel(), shown_name: shown.ravel()}
        if len(a.snap_time_s):
            cols[f"thickness_m_at_t_{a.snap_time_s[k]:.4g}_s"] = a.snap_h_m[k].ravel()

        def draw(fig: Any) -> None:
            ax = fig.subplots()
            fr = image_frame(a.x_m, a.y_m)
            ext = (fr["x"], fr["x"] + fr["dw"], fr["y"], fr["y"] + fr["dh"])
            ax.imshow(hillshade(a.elevation_m, a.cell_size_m), cmap="gray", extent=ext)
            data = np.where(shown == 0, np.nan, shown)
            im = ax.imshow(data, extent=ext, alpha=0.8,
                           cmap="RdBu_r" if b is not None else "inferno")
            fig.colorbar(im, ax=ax, label=DESIGN_LAYERS[design_sel.value]
                         if design_sel.value != "none" else FIELDS[field_sel.value][0])
            if a.path_xy_m is not None:
                ax.plot(a.path_xy_m[:, 0], a.path_xy_m[:, 1], "w--")
            ax.set(xlabel="x (m)", ylabel="y (m)", title=fmap.title.text)

        return cols, draw

    layout = column(row(run_sel, cmp_sel, field_sel), row(design_sel, design_h, design_r,
                                                          design_d), info,
                    row(fmap, column(smap, tslider, snap_info)),
                    cell_info, row(*ts_figs), prof,
                    export_button(ctx, "terrain", collect))
    return "Terrain run", layout
