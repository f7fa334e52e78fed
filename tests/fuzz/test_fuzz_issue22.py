"""Issue 22's findings, each a regression case: wrong answers with exit 0, tracebacks,
inputs accepted silently. Every case obeys the invariants of ``_harness``."""

from __future__ import annotations

import json
import math
import os

import pytest
from _harness import check_outcome, run_cli


def _dem_result(theta_deg: float, fr: float) -> dict:
    """A ``dem run`` result with pillars and the drag law F/(ρ g h² D cos θ) = 1.5 + 3 Fr²."""
    return {"theta_deg": theta_deg, "chi_per_cm2": 1.0, "n_pillars": 1, "steady": True,
            "h_over_d": 10.0, "phi": 0.58, "U_m_s": 0.1, "Fr": fr,
            "U_reduced": fr * math.sqrt(10.0 * math.cos(math.radians(theta_deg))),
            "F_pillar_normalised": 1.5 + 3.0 * fr**2 + (0.05 if fr == 0.4 else 0.0)}


def _runs(tmp_path, docs):
    dirs = []
    for k, doc in enumerate(docs):
        d = tmp_path / f"run{k}"
        d.mkdir()
        (d / "result.json").write_text(json.dumps(doc))
        dirs.append(str(d))
    return dirs


def test_dem_calibrate_counts_a_repeated_run_once(tmp_path):
    dirs = _runs(tmp_path, [_dem_result(30, 0.2), _dem_result(33, 0.4), _dem_result(36, 0.6)])
    once = run_cli(["dem", "calibrate", "--runs", *dirs, "--json"])
    check_outcome(once, expect="ok")
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "result.json").write_bytes((tmp_path / "run1" / "result.json").read_bytes())
    os.symlink(tmp_path / "run1", tmp_path / "link")
    twice = run_cli(["dem", "calibrate", "--runs", *dirs, dirs[1], str(tmp_path / "link"),
                     str(copy), "--json"])
    check_outcome(twice, expect="ok")
    a, b = json.loads(once.out)["drag"], json.loads(twice.out)["drag"]
    assert a["beta"] == b["beta"] and a["cd"] == b["cd"]       # β moved 1.455 -> 1.329
    assert twice.err.count("counted once") == 3


@pytest.mark.parametrize("bad", [float("nan"), 1e308, -33.0, "2.0", True])
def test_dem_calibrate_refuses_bad_normalised_forces(tmp_path, bad):
    docs = [_dem_result(30, 0.2), _dem_result(33, 0.4), _dem_result(36, 0.6)]
    docs[1]["F_pillar_normalised"] = bad
    dirs = _runs(tmp_path, docs)
    o = run_cli(["dem", "calibrate", "--runs", *dirs, "--json"])
    check_outcome(o, expect="refused")
    assert "F_pillar_normalised" in o.err


@pytest.mark.parametrize("extra", [["--jobs", "0"], ["--n-boot", "100000000"], ["--seed", "-1"]])
def test_reproduce_refusals_are_one_line(tmp_path, extra):
    o = run_cli(["reproduce", "--quick", "--out", str(tmp_path / "r"), *extra])
    check_outcome(o, expect="refused")
    assert len(o.err.strip().splitlines()) == 1, o.err


def test_reproduce_never_writes_through_a_link_or_into_another_run(tmp_path):
    target = tmp_path / "target"
    target.mkdir()
    (target / "mine.txt").write_text("mine")
    (tmp_path / "link").symlink_to(target)
    o = run_cli(["reproduce", "--quick", "--out", str(tmp_path / "link"), "--force"])
    check_outcome(o, expect="refused")
    assert "symbolic link" in o.err and len(o.err.strip().splitlines()) == 1
    ens = tmp_path / "ens"
    (ens / "members").mkdir(parents=True)
    (ens / "manifest.json").write_text("{}")
    o = run_cli(["reproduce", "--quick", "--out", str(ens), "--force"])
    check_outcome(o, expect="refused")
    assert "pillarflow ensemble" in o.err
    assert sorted(p.name for p in ens.iterdir()) == ["manifest.json", "members"]


@pytest.mark.parametrize("std", ["1e308", "11", "-1"])
def test_fit_flow_angle_std_out_of_range_is_one_line(data_dir, std):
    o = run_cli(["fit", "flow", str(data_dir / "flow.csv"), "--theta1-std-deg", std,
                 "--n-boot", "0"])
    check_outcome(o, expect="refused")
    assert "theta1_std_deg" in o.err


@pytest.mark.parametrize("extra, needle", [
    (["--cells", "100000"], "cells = 100000"),
    (["--h-over-d", "1e6"], "h_over_d"),
    (["--h-over-d", "200", "--cells", "40"], "needs"),
    (["--max-steps", "10"], "max_steps = 10"),
    (["--max-steps", "0"], "max_steps = 0"),
])
def test_dem_run_sizes_refused_before_the_cell_is_built(tmp_path, extra, needle):
    base = ["dem", "run", "--theta-deg", "30", "--h-over-d", "10", "--chi-per-cm2", "0.51",
            "--out", str(tmp_path / "run")]
    o = run_cli([*base, *extra], timeout_s=60)
    check_outcome(o, expect="refused")
    assert needle in o.err.splitlines()[-1], o.err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("meta", ["inf", "-inf", "1e999"])
def test_process_refuses_infinite_metadata(tmp_path, data_dir, meta):
    text = (data_dir / "r0.csv").read_text()
    lines = text.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("# theta_deg"))
    lines[i] = f"# theta_deg = {meta}"
    p = tmp_path / "r.csv"
    p.write_text("\n".join(lines) + "\n")
    o = run_cli(["process", str(p), "--json"])
    check_outcome(o, expect="refused")
    assert "theta_deg" in o.err.splitlines()[-1]


def test_process_and_posterior_refuse_a_fifo(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    o = run_cli(["process", str(fifo)], timeout_s=20)
    check_outcome(o, expect="refused")
    assert "FIFO" in o.err
    o = run_cli(["ensemble", "--scenario", "steady", "--members", "2", "--seed", "1",
                 "--workers", "0", "--posterior", str(fifo), "--out", str(tmp_path / "o")],
                timeout_s=20)
    check_outcome(o, expect="refused")
    assert "FIFO" in o.err


def test_run_id_with_a_newline_refused_before_the_run(tmp_path):
    import time

    t0 = time.perf_counter()
    o = run_cli(["simulate", "lab", "--theta-deg", "29.5", "--chi-per-cm2", "0.51",
                 "--run-id", "a\nb", "--out", str(tmp_path / "r.nc")])
    check_outcome(o, expect="refused")
    assert "--run-id" in o.err and time.perf_counter() - t0 < 10
    assert not (tmp_path / "r.nc").exists()


def test_fit_hstop_of_one_constant_value_refused(tmp_path):
    p = tmp_path / "stop.csv"
    p.write_text("chi_per_cm2,theta_deg,hstop_over_d\n" + "0,25,3\n" * 6)
    o = run_cli(["fit", "hstop", str(p)])
    check_outcome(o, expect="refused")
    assert "same value" in o.err


def test_posterior_params_named_twice_names_the_cause(tmp_path):
    p = tmp_path / "fit.json"
    p.write_text(json.dumps({"kind": "flow", "param_names": ["beta", "cd"],
                             "values": [1.4, 2.9], "covariance": [[1e-4, 0], [0, 1e-2]]}))
    o = run_cli(["ensemble", "--scenario", "steady", "--members", "2", "--seed", "1",
                 "--workers", "0", "--posterior", str(p), "--posterior-params", "beta,beta",
                 "--out", str(tmp_path / "o")])
    check_outcome(o, expect="refused")
    assert "twice" in o.err and "positive definite" not in o.err


@pytest.mark.parametrize("line, needle", [('theta_deg = "29.5"', "theta_deg = '29.5'"),
                                          ("beta = true", "beta = True"),
                                          ("h_over_d = nan", "h_over_d = nan")])
def test_steady_ensemble_case_values_are_numbers(tmp_path, line, needle):
    case = tmp_path / "case.toml"
    case.write_text(line + "\n")
    o = run_cli(["ensemble", "--scenario", "steady", "--case", str(case), "--members", "2",
                 "--seed", "1", "--workers", "0", "--out", str(tmp_path / "o")])
    check_outcome(o, expect="refused")
    assert needle in o.err


def test_ensemble_case_that_is_a_directory_or_fifo(tmp_path):
    d = tmp_path / "case.toml"
    d.mkdir()
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    for path, needle in ((d, "directory"), (fifo, "FIFO")):
        for scen in ("steady", "terrain"):
            o = run_cli(["ensemble", "--scenario", scen, "--case", str(path), "--members",
                         "2", "--seed", "1", "--workers", "0", "--out", str(tmp_path / "o")],
                        timeout_s=20)
            check_outcome(o, expect="refused")
            assert needle in o.err, o.err
