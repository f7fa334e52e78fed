"""Generated inputs of issue 22's classes: ESRI rasters, terrain case files, posteriors.

Each input is drawn by a hypothesis strategy (headers with missing, repeated or
non-finite keys, grids of hostile numbers; case files with values of the wrong type;
fit documents of every JSON shape) and must be read correctly or refused with one line:
a :class:`~pillarflow.errors.PillarflowError` without a newline, never another exception,
and what is accepted is finite and of the right type. A few run through the CLI too.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _harness import check_outcome, run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pillarflow.errors import PillarflowError

GEN = settings(max_examples=30, deadline=None, database=None, derandomize=True,
               suppress_health_check=[HealthCheck.function_scoped_fixture,
                                      HealthCheck.too_slow])
CLI = settings(GEN, max_examples=8)

NUMBER_TEXT = st.sampled_from(["0", "1", "2", "10", "-1", "2.5", "1e308", "1e-308", "nan",
                               "inf", "-inf", "x", "1e30", "-9999", "3.0e2", ""])


def _one_line_refusal(exc: BaseException) -> None:
    assert isinstance(exc, PillarflowError), f"{type(exc).__name__}: {exc}"
    assert "\n" not in str(exc), str(exc)


# ------------------------------------------------------------------ ESRI ASCII rasters

@st.composite
def esri_text(draw) -> str:
    keys = ["ncols", "nrows", "xllcorner", "yllcorner", "cellsize", "nodata_value"]
    header = []
    for k in keys:
        action = draw(st.sampled_from(["good"] * 12 + ["missing", "twice", "bad"]))
        good = {"ncols": "3", "nrows": "3", "xllcorner": "0", "yllcorner": "0",
                "cellsize": "10", "nodata_value": "-9999"}[k]
        if action == "missing":
            continue
        value = good if action != "bad" else draw(NUMBER_TEXT)
        header.append(f"{k} {value}")
        if action == "twice":
            header.append(f"{k} {draw(NUMBER_TEXT)}")
    n = draw(st.one_of(st.just(9), st.just(9), st.just(9), st.integers(0, 12)))
    cell = st.one_of(st.sampled_from(["100", "101.5", "99", "120", "80.25"]),
                     st.sampled_from(["-9999", "1e30", "1e308", "nan", "x", "0"]))
    cells = draw(st.lists(st.one_of(*[cell.filter(lambda c: c[0].isdigit())] * 8, cell),
                          min_size=n, max_size=n))
    return "\n".join(header) + "\n" + " ".join(cells) + "\n"


@GEN
@given(text=esri_text())
def test_any_esri_raster_is_read_or_refused(text, tmp_path_factory):
    from pillarflow.terrain.case import _check_terrain
    from pillarflow.terrain.rasters import read_raster

    path = tmp_path_factory.mktemp("esri") / "dem.asc"
    path.write_text(text)
    try:
        r = read_raster(path, "--dem")
        _check_terrain(r)
    except Exception as exc:  # noqa: BLE001 - the assertion names what it was
        _one_line_refusal(exc)
        return
    g = r.grid
    assert g.nrows >= 1 and g.ncols >= 1 and math.isfinite(g.cell_size_m) and g.cell_size_m > 0
    assert math.isfinite(g.x_west_m) and math.isfinite(g.y_north_m)
    assert r.values.shape == g.shape and np.all(np.isfinite(r.values))
    assert np.all(np.abs(r.values) <= 1e5)   # undeclared NODATA such as 1e30 is refused


@CLI
@given(text=esri_text())
def test_design_map_on_any_esri_dem(text, tmp_path_factory):
    d = tmp_path_factory.mktemp("dm")
    (d / "dem.asc").write_text(text)
    o = run_cli(["design", "map", "--dem", str(d / "dem.asc"), "--forest-stems-per-ha", "500",
                 "--tree-diameter-m", "0.3", "--h-m", "1", "--target-ratio", "0.667",
                 "--out", str(d / "out"), "--no-maps", "--json"], timeout_s=60)
    check_outcome(o)
    if o.status == 0:
        doc = json.loads(o.out)
        assert all(not isinstance(v, float) or math.isfinite(v) for v in doc.values())


# ------------------------------------------------------------------ terrain case files

def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") \
            if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    return "[" + ", ".join(_toml(v) for v in value) + "]"


WRONG = st.one_of(st.booleans(), st.integers(-10, 10**6), st.sampled_from(
    [0.0, 0.5, 2.0, -1.0, 1e308, 1e-300, 1e300, float("nan"), float("inf")]),
    st.sampled_from(["", "false", "yes", "0.155", "dem.asc", "voellmy", "x" * 300]),
    st.lists(st.integers(0, 3), max_size=3))


GOOD_CASE_VALUES = {
    "demo": True, "dem_nodata_outside": False, "flow_density_kg_m3": 300.0, "t_end_s": 50.0,
    "ke_stop_fraction": 0.05, "order": 2, "cfl": 0.4, "g_m_s2": 5.0, "h_dry_m": 1e-5,
    "snapshot_every_s": 5.0, "pressure_threshold_kPa": 3.0, "path_half_width_m": 100.0,
    "release_thickness_m": 2.0, "friction": "voellmy", "forest_drag": "paper",
    "arrival_thickness_m": 0.05, "demo_cell_size_m": 40.0, "forest_nd_per_m": 0.02,
}
"""A valid value of each case key (a draw takes it two times in three)."""


@st.composite
def case_text(draw) -> str:
    from dataclasses import fields

    from pillarflow.terrain.case import TerrainCase

    names = [f.name for f in fields(TerrainCase) if f.name != "friction_params"]
    chosen = draw(st.lists(st.sampled_from(names), min_size=1, max_size=4, unique=True))
    lines = ["demo = true", "demo_cell_size_m = 80.0"]
    lines = [ln for ln in lines if ln.split(" = ")[0] not in chosen]
    for k in chosen:
        good = GOOD_CASE_VALUES.get(k)
        value = draw(WRONG) if good is None or draw(st.integers(0, 2)) == 0 else good
        lines.append(f"{k} = {_toml(value)}")
    if draw(st.booleans()):
        mu = draw(st.one_of(st.just(0.2), WRONG))
        lines += ["", "[friction_params]", f"mu = {_toml(mu)}"]
    return "\n".join(lines) + "\n"


@GEN
@given(text=case_text())
def test_any_case_file_is_read_or_refused(text, tmp_path_factory):
    from pillarflow.terrain.case import (
        BOOL_KEYS,
        FRICTION_RANGES,
        PHYSICAL_RANGES,
        TEXT_KEYS,
        read_case,
    )

    path = tmp_path_factory.mktemp("case") / "case.toml"
    path.write_text(text)
    try:
        case = read_case(path).check()
    except Exception as exc:  # noqa: BLE001
        _one_line_refusal(exc)
        return
    for k in BOOL_KEYS:
        assert isinstance(getattr(case, k), bool), k
    for k in TEXT_KEYS:
        assert getattr(case, k) is None or isinstance(getattr(case, k), str), k
    for k, (low, high) in PHYSICAL_RANGES.items():
        v = getattr(case, k)
        assert v is None or (not isinstance(v, bool) and low < v <= high), (k, v)
    for k, v in case.friction_params.items():
        assert isinstance(v, float) and math.isfinite(v)
        if k in FRICTION_RANGES:
            assert FRICTION_RANGES[k][0] < v <= FRICTION_RANGES[k][1]


# ------------------------------------------------------------------ posteriors

NAMES = st.one_of(st.sampled_from(["I0", "beta", "cd", "theta1_deg", "", "beta "]),
                  st.integers(0, 3), st.none())
ENTRY = st.one_of(st.sampled_from([0.0, 1e-4, 0.01, 1.0, -1.0, 1e300, 1e-300,
                                   float("nan"), float("inf")]),
                  st.integers(-2, 2), st.sampled_from(["1", "", None, True]))


@st.composite
def fit_doc(draw):
    k = draw(st.integers(0, 4))
    valid = draw(st.integers(0, 2)) > 0
    names = (["I0", "beta", "cd", "theta2_deg"][:k] if valid
             else draw(st.lists(NAMES, min_size=k, max_size=k)))
    values = ([0.35, 1.5, 2.8, 36.0][:k] if valid and draw(st.booleans())
              else draw(st.lists(ENTRY, min_size=0, max_size=k + 1)))
    doc: dict = {"kind": "flow", "param_names": names, "values": values}
    shape = draw(st.sampled_from(["square", "ragged", "flat", "none", "dict", "diag", "diag"]))
    if shape == "square":
        doc["covariance"] = [[draw(ENTRY) for _ in range(k)] for _ in range(k)]
    elif shape == "diag":
        doc["covariance"] = [[1e-3 if i == j else 0.0 for j in range(k)] for i in range(k)]
    elif shape == "ragged":
        doc["covariance"] = [[draw(ENTRY)] * (i + 1) for i in range(k)]
    elif shape == "flat":
        doc["correlation"] = draw(st.lists(ENTRY, max_size=4))
    elif shape == "dict":
        doc["correlation"] = {"names": draw(st.lists(NAMES, max_size=4)),
                              "matrix": draw(st.one_of(st.none(), st.lists(
                                  st.lists(ENTRY, max_size=3), max_size=3)))}
        for n in names:
            if isinstance(n, str):
                doc[f"{n}_std"] = draw(ENTRY)
    if draw(st.integers(0, 2)) == 0:
        doc["fixed"] = draw(st.lists(st.sampled_from(["cd", "theta1_deg", "x"]), max_size=2))
        doc["cd"] = draw(st.one_of(st.just(0.0), ENTRY))
        doc["theta1_deg"] = 21.0
    if draw(st.integers(0, 3)) == 0:
        doc["joint"] = {"param_names": draw(st.lists(NAMES, max_size=3)),
                        "values": draw(st.lists(ENTRY, max_size=2)),
                        "covariance": draw(st.lists(st.lists(ENTRY, max_size=3), max_size=3))}
    depth = draw(st.integers(0, 3))
    for _ in range(depth):
        doc = {"flow_inertial": doc}
    return doc


@GEN
@given(doc=fit_doc())
def test_any_posterior_document_is_read_or_refused(doc, tmp_path_factory):
    from pillarflow.ensemble.posterior import load_posterior

    path = tmp_path_factory.mktemp("post") / "fits.json"
    path.write_text(json.dumps(doc))
    try:
        post = load_posterior(path)
    except Exception as exc:  # noqa: BLE001
        _one_line_refusal(exc)
        return
    assert all(isinstance(n, str) and n.strip() for n in post.names)
    assert len(set(post.names)) == len(post.names)
    assert np.all(np.isfinite(post.mean)) and np.all(np.isfinite(post.cov))
    np.linalg.cholesky(post.cov)                      # positive definite
    assert all(math.isfinite(v) for v in post.fixed.values())
    draws = post.draw(16, 0)
    assert np.all(np.isfinite(draws))


@CLI
@given(doc=fit_doc())
def test_design_with_any_posterior(doc, tmp_path_factory):
    path = tmp_path_factory.mktemp("post_cli") / "fits.json"
    path.write_text(json.dumps(doc))
    o = run_cli(["design", "--theta-deg", "29.5", "--h-m", "1.0", "--pillar-diameter-m",
                 "0.2", "--target-ratio", "0.667", "--posterior", str(path), "--draws", "20",
                 "--json"], timeout_s=60)
    check_outcome(o)


@pytest.mark.parametrize("depth", [20, 10_000])
def test_deeply_nested_posterior_is_one_line(tmp_path, depth):
    path = tmp_path / "deep.json"
    path.write_text('{"a": ' * depth + "1" + "}" * depth)
    o = run_cli(["ensemble", "--scenario", "steady", "--members", "2", "--seed", "1",
                 "--workers", "0", "--posterior", str(path), "--out", str(tmp_path / "o")])
    check_outcome(o, expect="refused")
    assert "nested" in o.err
