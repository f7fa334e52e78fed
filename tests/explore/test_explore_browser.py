"""``pillarflow explore`` in a real browser (Debian's Chromium through Selenium).

Each view loads with no console error and no request leaving localhost; a control moved
in the page changes the shown number to what the Python API returns for that input; the
terrain time slider shows the snapshot's thickness as stored in terrain_run.nc. The
screenshots of every view are written to docs/img/explore_<view>.png.
"""

from __future__ import annotations

import math
import re
import time

import numpy as np
import pytest
from explore_helpers import (
    IMG_DIR,
    SKIP,
    console_errors,
    model_value,
    outside_requests,
    set_model,
    wait_for,
    wait_ready,
)

pytestmark = pytest.mark.skipif(SKIP is not None, reason=SKIP or "")

VIEWS = ("model", "design", "terrain", "lab", "ensemble")


def _open(driver, served, view: str) -> None:
    driver.get_log("browser")  # drop what earlier pages logged
    driver.get_log("performance")
    driver.get(served.url + view)
    wait_ready(driver)


def _number(text: str, cls: str) -> float:
    m = re.search(rf"class='{cls}'>([^<]+)<", text)
    assert m, f"no {cls} in {text!r}"
    return float(m.group(1))


@pytest.mark.parametrize("view", VIEWS)
def test_view_loads_offline_without_errors(driver, served, view):
    assert view in served.info["views"], served.info
    _open(driver, served, view)
    time.sleep(1.5)  # images and late requests
    IMG_DIR.mkdir(parents=True, exist_ok=True)
    driver.save_screenshot(str(IMG_DIR / f"explore_{view}.png"))
    assert console_errors(driver) == []
    assert outside_requests(driver) == []
    # BokehJS came from this server (not a CDN)
    scripts = driver.execute_script(
        "return Array.from(document.scripts).map(s => s.src).filter(s => s);")
    assert scripts and all(s.startswith(served.url.rstrip("/")) for s in scripts), scripts


def _readout_q(driver) -> float:
    return _number(model_value(driver, "readout", "text"), "qtilde")


def test_model_slider_shows_what_predict_returns(driver, served):
    import pillarflow

    _open(driver, served, "model")
    # the paper's point: predict(29.5, 10, 0.51) = 9.28 (its doctest); move θ away and back
    set_model(driver, "theta_deg", 31.0)
    want = float(pillarflow.predict(31.0, 10.0, 0.51).Q_tilde)
    wait_for(lambda: math.isclose(_readout_q(driver), want, rel_tol=2e-6), what="θ = 31")
    set_model(driver, "theta_deg", 29.5)
    wait_for(lambda: "θ = 29.5°" in model_value(driver, "readout", "text"), what="θ = 29.5")
    q = _readout_q(driver)
    assert q == pytest.approx(float(pillarflow.predict(29.5, 10.0, 0.51).Q_tilde), rel=2e-6)
    assert round(q, 2) == 9.28
    # a law parameter and the forest: C_d = 1.5, D = 3 mm, χ = 0.25, h/d = 12
    for name, v in (("cd", 1.5), ("pillar_diameter_mm", 3.0), ("chi_per_cm2", 0.25),
                    ("h_over_d", 12.0)):
        set_model(driver, name, v)
    want = float(pillarflow.predict(29.5, 12.0, 0.25, cd=1.5, pillar_diameter_m=0.003).Q_tilde)
    wait_for(lambda: math.isclose(_readout_q(driver), want, rel_tol=2e-6),
             what="the readout at C_d = 1.5, D = 3 mm")
    # the posterior band of the loaded fits.json is drawn: finite, and lo < hi somewhere
    lo = np.asarray(driver.execute_script(
        "return Array.from(Bokeh.documents[0].get_model_by_name('model_band').data.lo);"),
        dtype=float)
    hi = np.asarray(driver.execute_script(
        "return Array.from(Bokeh.documents[0].get_model_by_name('model_band').data.hi);"),
        dtype=float)
    ok = np.isfinite(lo) & np.isfinite(hi)
    assert ok.sum() > 50 and np.all(lo[ok] <= hi[ok]) and np.any(lo[ok] < hi[ok])
    assert console_errors(driver) == []


def test_design_target_shows_the_critical_density(driver, served):
    import math as m

    from pillarflow.design import critical_density
    from pillarflow.params import PAPER

    _open(driver, served, "design")
    set_model(driver, "design_target", 0.5)
    want = critical_density(m.radians(29.5), 10 * PAPER.grains.diameter_m, 0.5,
                            params=PAPER).stems_per_hectare

    def shown() -> float | None:
        text = model_value(driver, "design_readout", "text") or ""
        got = re.search(r"class='stems'>([^<]+)<", text)
        return float(got.group(1)) if got else None

    wait_for(lambda: shown() is not None and math.isclose(shown(), want, rel_tol=1e-4),
             what="χ_c at target 0.5")
    assert "with 95% confidence" in model_value(driver, "design_readout", "text")


def _snapshot_image(driver) -> np.ndarray:
    flat = driver.execute_script(
        "const d = Bokeh.documents[0].get_model_by_name('snap_source').data.image[0];"
        "return Array.from(d.flat ? d.flat() : d);")
    return np.asarray(flat, dtype=float)


def test_terrain_time_slider_shows_the_snapshot(driver, served, terrain_runs):
    import xarray as xr

    with xr.open_dataset(terrain_runs[0] / "terrain_run.nc", engine="h5netcdf") as ds:
        times = ds["snapshot_time_s"].values
        snaps = ds["snapshot_thickness_m"].values
    _open(driver, served, "terrain")
    for k in (2, len(times) - 1):
        set_model(driver, "terrain_time", k)
        wait_for(lambda k=k: f"{times[k]:.6g}" in
                 (model_value(driver, "terrain_snapshot_readout", "text") or ""),
                 what=f"snapshot {k}")
        text = model_value(driver, "terrain_snapshot_readout", "text")
        assert _number(text, "hmax") == pytest.approx(float(snaps[k].max()), rel=1e-5)
        img = _snapshot_image(driver)
        want = snaps[k][::-1].ravel().astype(float)  # drawn south-up
        shown = np.where(np.isnan(img), 0.0, img)
        np.testing.assert_allclose(shown, np.where(want > 0, want, 0.0), rtol=1e-6)


def test_terrain_difference_of_two_runs(driver, served, terrain_runs):
    import xarray as xr

    fields = []
    for r in terrain_runs:
        with xr.open_dataset(r / "terrain_run.nc", engine="h5netcdf") as ds:
            fields.append(ds["peak_pressure_kPa"].values)
    _open(driver, served, "terrain")
    b_name = model_value(driver, "terrain_compare", "options")[1]
    set_model(driver, "terrain_compare", b_name)
    wait_for(lambda: "−" in driver.execute_script(
        "return Bokeh.documents[0].get_model_by_name('terrain_map').title.text;"),
        what="the difference map")
    flat = driver.execute_script(
        "const d = Bokeh.documents[0].get_model_by_name('field_source').data.image[0];"
        "return Array.from(d.flat ? d.flat() : d);")
    shown = np.nan_to_num(np.asarray(flat, dtype=float))
    want = (fields[0] - fields[1])[::-1].ravel()
    np.testing.assert_allclose(shown, want, rtol=1e-5, atol=1e-4)
    assert np.abs(want).max() > 1.0  # the forest changes the pressure somewhere


def test_ensemble_threshold_recomputes_the_probability(driver, served, ensemble_dir):
    import xarray as xr

    with xr.open_dataset(ensemble_dir / "ensemble_maps.nc", engine="h5netcdf") as ds:
        p30 = ds["probability_pressure_gt_30kPa"].values
        cell = abs(float(ds["x_m"][1] - ds["x_m"][0]) * float(ds["y_m"][1] - ds["y_m"][0]))
    _open(driver, served, "ensemble")
    set_model(driver, "ens_field", "peak_pressure_kPa")
    set_model(driver, "ens_threshold", 30.0)
    # the ensemble's own 30 kPa map (its reducer) against the view's recomputation
    wait_for(lambda: "&gt; 30)" in (model_value(driver, "ens_map_readout", "text") or "")
             or "> 30)" in (model_value(driver, "ens_map_readout", "text") or ""),
             what="the 30 kPa map")
    area = _number(model_value(driver, "ens_map_readout", "text"), "area")
    assert area == pytest.approx(float(np.nansum(p30)) * cell, rel=1e-6)


def test_export_writes_png_and_csv(driver, served):
    import csv
    from pathlib import Path

    _open(driver, served, "model")
    driver.execute_script("""
        const all = [document];
        const found = [];
        while (all.length) {
          const root = all.pop();
          for (const el of root.querySelectorAll('*')) {
            if (el.shadowRoot) all.push(el.shadowRoot);
            if (el.tagName === 'BUTTON' && el.textContent.includes('Export')) found.push(el);
          }
        }
        found[0].click();""")
    text = wait_for(lambda: model_value(driver, "model_export_status", "text"), what="export")
    paths = [Path(p) for p in re.findall(r"(/\S+\.(?:csv|png))", text)]
    assert len(paths) == 2 and all(p.is_file() and p.stat().st_size > 0 for p in paths)
    rows = list(csv.DictReader(paths[0].open()))
    assert rows[0].keys() >= {"h_over_d", "Q_tilde", "U_m_s", "Fr"}
    from pillarflow.explore.views.model import N_CURVE

    assert len(rows) == N_CURVE
    assert paths[1].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_tapping_the_map_shows_that_cells_history(driver, served, terrain_runs):
    import xarray as xr
    from selenium.webdriver.common.action_chains import ActionChains

    with xr.open_dataset(terrain_runs[0] / "terrain_run.nc", engine="h5netcdf") as ds:
        x_m, y_m = ds["x_m"].values, ds["y_m"].values
        peak = ds["peak_pressure_kPa"].values
        snap_h = ds["snapshot_thickness_m"].values
    _open(driver, served, "terrain")
    before = model_value(driver, "terrain_cell_readout", "text")
    # the peak-field map's canvas: the widest figure canvas highest up and leftmost on the
    # page (found through the shadow roots)
    rects = driver.execute_script("""
        const stack = [document]; const out = [];
        while (stack.length) {
          const root = stack.shift();
          for (const el of root.querySelectorAll('*')) {
            if (el.shadowRoot) stack.push(el.shadowRoot);
            if (el.tagName === 'CANVAS') {
              const r = el.getBoundingClientRect();
              out.push([r.left, r.top, r.width, r.height]);
            }
          }
        }
        return out;""")
    rect = sorted((r for r in rects if r[2] >= 500), key=lambda r: (r[1], r[0]))[0]
    left, top, width, height = rect
    ActionChains(driver).move_by_offset(left + 0.45 * width, top + 0.3 * height).click() \
        .perform()
    ActionChains(driver).move_by_offset(-(left + 0.45 * width), -(top + 0.3 * height)) \
        .perform()
    text = wait_for(lambda: (t := model_value(driver, "terrain_cell_readout", "text")) != before
                    and t, what="the tapped cell's readout")
    m = re.search(r"x = ([-\d.]+) m, y = ([-\d.]+) m\): peak pressure ([-\d.e+]+) kPa", text)
    assert m, text
    col = int(np.argmin(np.abs(x_m - float(m.group(1)))))
    row = int(np.argmin(np.abs(y_m - float(m.group(2)))))
    assert float(m.group(3)) == pytest.approx(float(peak[row, col]), rel=1e-3)
    series = np.asarray(driver.execute_script(
        "return Array.from(Bokeh.documents[0].get_model_by_name('cell_series').data.h_m);"),
        dtype=float)
    np.testing.assert_allclose(series, snap_h[:, row, col], rtol=1e-6)


def test_terrain_design_layer_is_the_design_map(driver, served, terrain_runs):
    """The design-map layer drawn in the page is design_map on the run's DEM and forest."""
    from pillarflow.explore.loaders import load_terrain
    from pillarflow.explore.views.terrain import run_grid
    from pillarflow.terrain.design_map import STEADY, design_map

    run = load_terrain(terrain_runs[0])
    assert run.forest_stems_per_m2 is not None and run.forest_stems_per_m2.max() > 0
    want = design_map(run.elevation_m, run_grid(run), run.forest_stems_per_m2,
                      run.tree_diameter_m, h_m=1.0, target_ratio=0.67)
    _open(driver, served, "terrain")
    set_model(driver, "terrain_design_layer", "required_stems_per_ha")
    wait_for(lambda: "design map" in driver.execute_script(
        "return Bokeh.documents[0].get_model_by_name('terrain_map').title.text;"),
        what="the design map layer")

    def image(name: str) -> np.ndarray:
        flat = driver.execute_script(
            f"const d = Bokeh.documents[0].get_model_by_name('{name}').data.image[0];"
            "return Array.from(d.flat ? d.flat() : d);")
        return np.asarray([np.nan if v is None else v for v in flat], dtype=float)

    steady = (want.regime == STEADY)[::-1].ravel()
    shown = image("field_source")
    np.testing.assert_allclose(shown[steady],
                               want.required_stems_per_ha[::-1].ravel()[steady], rtol=1e-6)
    assert np.all(np.isnan(shown[~steady]))
    regime = image("design_regime_source")
    np.testing.assert_array_equal(np.nan_to_num(regime), want.regime[::-1].ravel())
    assert steady.any()
    assert console_errors(driver) == []
    driver.save_screenshot(str(IMG_DIR / "explore_terrain_design.png"))
