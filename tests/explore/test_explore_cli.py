"""``pillarflow explore`` without a browser: bad input is one line and exit 2; PATH kinds."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from pillarflow.cli import main
from pillarflow.errors import ParameterError

bokeh = pytest.importorskip("bokeh", reason="the explore extra (bokeh) is not installed")


@pytest.mark.parametrize(("args", "needle"), [
    (["/no/such/path"], "PATH = '/no/such/path' does not exist"),
    (["--port", "70000"], "port = 70000 is out of range"),
])
def test_bad_input_is_one_line_and_exit_2(args, needle, capsys):
    assert main(["explore", "--no-browser", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err


def test_a_folder_of_no_known_kind_is_refused(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("x")
    assert main(["explore", "--no-browser", str(tmp_path)]) == 2
    assert "none of terrain_run.nc" in capsys.readouterr().err


def test_kinds_are_detected_from_the_files(tmp_path):
    from pillarflow.explore.loaders import detect_kind, load_paths

    (tmp_path / "flow.csv").write_text("chi_per_cm2,theta_deg,h_over_d,Q_tilde\n"
                                       "0.51,29.5,10,9.1\n0.51,29.5,12,11\n")
    fit = {"kind": "flow", "param_names": ["beta"], "values": [1.5], "covariance": [[0.01]]}
    (tmp_path / "fits.json").write_text(json.dumps({"flow_inertial": fit}))
    assert detect_kind(tmp_path) == "reproduce"
    assert detect_kind(tmp_path / "flow.csv") == "flow"
    assert detect_kind(tmp_path / "fits.json") == "fits"
    loaded = load_paths([str(tmp_path)])
    assert len(loaded.flow) == 1 and len(loaded.posterior) == 1
    np.testing.assert_array_equal(loaded.flow[0].Q_tilde, [9.1, 11.0])
    assert loaded.posterior[0].names == ("beta",)
    with pytest.raises(ParameterError, match="valid:"):
        detect_kind(tmp_path / "nope.txt")


def test_model_readout_is_predict(tmp_path):
    """The function behind the model view's readout is pillarflow.predict at the sliders."""
    import pillarflow
    from pillarflow.explore.views.model import SLIDERS, point_prediction, readout_text

    values = {n: spec[4] for n, spec in SLIDERS.items()}
    pred = point_prediction(values)
    assert float(pred.Q_tilde) == float(pillarflow.predict(29.5, 10.0, 0.51).Q_tilde)
    assert "Q̃ = <span class='qtilde'>9.27" in readout_text(pred)
    values.update(cd=1.0, grain_diameter_um=600.0)
    got = float(point_prediction(values).Q_tilde)
    assert got == float(pillarflow.predict(29.5, 10.0, 0.51, cd=1.0,
                                           grain_diameter_m=6e-4).Q_tilde)


def test_views_follow_the_paths():
    from pillarflow.explore.app import available_views
    from pillarflow.explore.loaders import Loaded

    assert available_views(Loaded()) == ["model", "design"]
    assert available_views(Loaded(terrain=[object()], ensemble=[object()])) == [
        "model", "design", "terrain", "ensemble"]


def test_design_readout_names_the_four_numbers(tmp_path):
    """The design view reads the current keys of design_with_confidence, each labelled.

    The deprecated aliases are removed from the dict before the readout is built, so a
    readout still reading ``chi_c_ci95_m2`` / ``chi_c_point_*`` fails with KeyError.
    """
    import math as m

    from pillarflow.ensemble.design import design_with_confidence
    from pillarflow.explore.loaders import load_paths
    from pillarflow.explore.views.design import confident_text, design_point
    from pillarflow.params import PAPER

    fit = {"kind": "flow", "param_names": ["beta"], "values": [1.5], "covariance": [[0.01]]}
    (tmp_path / "fits.json").write_text(json.dumps({"flow_inertial": fit}))
    post = load_paths([str(tmp_path / "fits.json")]).posterior[0]
    h = 10 * PAPER.grains.diameter_m
    got = design_point(29.5, h, PAPER.drag.pillar_diameter_m, 0.6, posterior=post,
                       n_draws=60, seed=3)["confident"]
    want = design_with_confidence(m.radians(29.5), h, 0.6, post, confidence=0.95,
                                  params=PAPER, n_draws=60, seed=3)
    cd = {k: v for k, v in got.items()
          if k not in ("chi_c_ci95_m2", "chi_c_point_m2", "chi_c_point_per_cm2")}
    text = confident_text(cd, post.source)

    def span(cls: str) -> list[float]:
        found = re.search(rf"class='{cls}'>([^<]+)<", text)
        assert found, f"{cls} not in the readout"
        return [float(v) for v in found.group(1).split("–")]

    assert span("chi_quantile")[0] == pytest.approx(want.chi_m2, rel=1e-4)
    assert span("chi_mc") == pytest.approx(list(want.chi_ci95_m2), rel=1e-3)
    assert span("chi_best")[0] == pytest.approx(want.chi_point_m2, rel=1e-4)
    assert span("chi_central") == pytest.approx(list(want.chi_central95_m2), rel=1e-3)
    lo, hi = want.chi_central95_m2
    assert lo < hi  # a real spread, so the interval test is not trivially equal
    for name in ("c-quantile of χ_c", "Monte-Carlo 95 % interval of that quantile",
                 "best-fit χ_c", "central 95 % interval of χ_c"):
        assert name in text


def test_explore_labels_put_units_in_parentheses():
    """House convention (pillarflow.viz.labels): ``θ (°)``, ``x (m)``, never ``[m]``."""
    import pathlib

    import pillarflow.explore as ex

    bad = re.compile(r"\[(deg|m|m/s|kPa|s|mm|cm⁻²|µm|kg/s|kg|m⁻²)\]")
    hits = [f"{p.name}: {m.group(0)}" for p in pathlib.Path(ex.__file__).parent.rglob("*.py")
            for m in bad.finditer(p.read_text(encoding="utf-8"))]
    assert hits == []


def _cone_run(with_trees: bool):
    """A cone of slopes 15° to 45° (below θ1, steady, above θ2), 30 x 30 cells of 10 m."""
    from pillarflow.explore.loaders import TerrainRun

    n, dx = 30, 10.0
    x = (np.arange(n) + 0.5) * dx
    y = x[::-1].copy()
    xx, yy = np.meshgrid(x, y)
    r = np.hypot(xx - 150.0, yy - 150.0)
    slope = np.radians(15.0 + 30.0 * r / r.max())
    z = 2000.0 - np.tan(slope) * r  # steeper outwards (the test checks all three regimes)
    stems = np.where(xx < 150.0, 0.08, 0.0) if with_trees else None
    diam = np.where(xx < 150.0, 0.3, 0.0) if with_trees else None
    empty = np.zeros((0, n, n), np.float32)
    return TerrainRun(name="cone", x_m=x, y_m=y, cell_size_m=dx, elevation_m=z, fields={},
                      snap_time_s=np.zeros(0), snap_h_m=empty, snap_speed_m_s=empty,
                      summary={}, flow_density_kg_m3=200.0, forest_stems_per_m2=stems,
                      tree_diameter_m=diam)


@pytest.mark.parametrize("with_trees", [True, False])
def test_terrain_design_layer_is_the_design_map(with_trees):
    """The terrain view's design layer equals design_map's output on the run's DEM/forest,
    and one steady cell's need matches the closed form of the module docstring."""
    from pillarflow.explore.views.terrain import design_layer, run_grid
    from pillarflow.terrain.design_map import (
        ABOVE_THETA2,
        BELOW_THETA1,
        STEADY,
        design_map,
        slope_rad,
    )

    run = _cone_run(with_trees)
    kw = dict(h_m=2.0, target_ratio=0.5, design_diameter_m=None if with_trees else 0.25)
    vals, dm = design_layer(run, "required_stems_per_ha", **kw)
    n = run.forest_stems_per_m2 if with_trees else np.zeros(run.shape)
    d = run.tree_diameter_m if with_trees else np.zeros(run.shape)
    want = design_map(run.elevation_m, run_grid(run), n, d, **kw)
    steady = want.regime == STEADY
    assert {BELOW_THETA1, STEADY, ABOVE_THETA2} <= set(np.unique(want.regime))
    np.testing.assert_array_equal(dm.regime, want.regime)
    np.testing.assert_array_equal(vals[steady], want.required_stems_per_ha[steady])
    assert np.all(np.isnan(vals[~steady]))
    chi, _ = design_layer(run, "chi_c_per_cm2", **kw)
    np.testing.assert_allclose(chi[steady], want.required_stems_per_ha[steady] / 1e8)
    # closed form n_c = s_c / (β h D cos θ), s_c = A0 B0 (1 - r)/(B0 + r A0)
    th = slope_rad(run.elevation_m, run.cell_size_m)
    i = tuple(np.argwhere(steady)[0])
    big_d = 0.3 if with_trees else 0.25  # with trees: the forest's (median) trunk everywhere
    a0 = np.tan(th[i]) - np.tan(np.radians(22.2))
    b0 = np.tan(np.radians(36.6)) - np.tan(th[i])
    s_c = a0 * b0 * 0.5 / (b0 + 0.5 * a0)
    assert vals[i] == pytest.approx(s_c / (1.5 * 2.0 * big_d * np.cos(th[i])) * 1e4,
                                    rel=1e-9)
    assert run_grid(run).cell_size_m == 10.0 and run_grid(run).x_west_m == 0.0
