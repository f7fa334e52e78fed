"""Parts of `pillarflow reproduce`: the plan, parallel virtual runs, the cache key."""

from __future__ import annotations

import dataclasses

import pytest

from pillarflow.errors import ParameterError
from pillarflow.lab import read_scale_record
from pillarflow.reproduce.pipeline import simulate_flow_runs
from pillarflow.reproduce.plan import paper_plan
from pillarflow.reproduce.run import plan_hash, prepare_directory
from pillarflow.steady import arrest_thickness


def test_plan_follows_the_protocol_and_skips_arrested_layers():
    plan = paper_plan(quick=False)
    thick = [r for r in plan.flow_runs if r.series == "thickness"]
    assert {r.theta_deg for r in thick} == {29.5}
    assert min(r.target_h_over_d for r in thick) == 5.0
    assert max(r.target_h_over_d for r in thick) == 22.0
    slopes = {r.theta_deg for r in plan.flow_runs if r.series == "slope"}
    assert min(slopes) >= 24.5 and max(slopes) <= 32.5
    assert {r.repeat for r in plan.flow_runs} == {0, 1, 2}
    # h_arrest = (tan θ − tan θ1)/(βχD): no run at or above it (paper Sec. III)
    import math

    h_arr = float(arrest_thickness(math.radians(29.5), 1e4)) / 450e-6
    assert all(r.target_h_over_d < h_arr for r in thick if r.chi_per_cm2 == 1.0)
    assert {s.chi_per_cm2 for s in plan.stop_runs} == {0.0, 0.25, 0.51, 1.0}


def test_parallel_runs_write_the_same_records_as_serial(tmp_path):
    plan = paper_plan(quick=True)
    small = dataclasses.replace(plan, flow_runs=plan.flow_runs[:2])
    serial, n1 = simulate_flow_runs(small, tmp_path / "a", jobs=1, progress=None)
    parallel, n2 = simulate_flow_runs(small, tmp_path / "b", jobs=2, progress=None)
    assert n1 == n2 == 2
    for p, q in zip(serial, parallel, strict=True):
        assert p.read_text() == q.read_text()
    assert read_scale_record(serial[0]).metadata["run_id"] == small.flow_runs[0].run_id
    # cached: nothing simulated again
    _, n3 = simulate_flow_runs(small, tmp_path / "a", jobs=1, progress=None)
    assert n3 == 0


def test_cache_key_and_directory_rules(tmp_path):
    quick, full = paper_plan(quick=True), paper_plan(quick=False)
    assert plan_hash(quick) == plan_hash(paper_plan(quick=True))
    assert plan_hash(quick) != plan_hash(full)
    out = tmp_path / "out"
    assert prepare_directory(out, quick, force=False) is False
    (out / "runs").mkdir()
    assert prepare_directory(out, quick, force=False) is True  # same plan: resume
    with pytest.raises(ParameterError, match="--force"):
        prepare_directory(out, full, force=False)
    assert prepare_directory(out, full, force=True) is False


def test_conditions_without_a_thickness_leave_flow_csv_and_the_fits():
    """Review of issue 11: a steady scale record whose run reported no thickness (h/d = nan;
    the virtual lab does that for a run it judges not steady) made `reproduce` stop with
    "column 'h_over_d' row 31 is nan". Such a condition cannot enter Q̃(h) fits: it leaves
    flow.csv and the fits alike (and the CLI then reads the table the report used)."""
    from pillarflow.reproduce.pipeline import fittable_rows, flow_data_from_rows
    good = {"chi_per_cm2": 1.0, "theta_deg": 30.0, "h_over_d": 9.8, "Q_tilde": 4.0,
            "Q_tilde_std": 0.01, "run_ids": "a"}
    rows = [good, dict(good, h_over_d=float("nan"), run_ids="b"),
            dict(good, theta_deg=31.0, Q_tilde=None, run_ids="c")]
    kept, dropped = fittable_rows(rows)
    assert [r["run_ids"] for r in kept] == ["a"]
    assert [r["run_ids"] for r in dropped] == ["b", "c"]
    assert len(flow_data_from_rows(kept)) == 1
