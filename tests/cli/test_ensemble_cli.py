"""`pillarflow ensemble`: the JSON contract, bad input (one line, exit 2), kill and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ENV = {**os.environ, "NUMBA_NUM_THREADS": "1"}


def run_cli(*args: str, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pillarflow.cli", "ensemble", *args],
                          capture_output=True, text=True, timeout=timeout, env=ENV)


def _fits(tmp_path: Path) -> Path:
    p = tmp_path / "fits.json"
    p.write_text(json.dumps({"flow_inertial": {
        "kind": "flow", "I0": 0.35, "I0_std": 0.007, "beta": 1.5, "beta_std": 0.05,
        "cd": 2.8, "cd_std": 0.3, "free": ["I0", "beta", "cd"],
        "correlation": {"names": ["I0", "beta", "cd"],
                        "matrix": [[1, 0.76, 0.58], [0.76, 1, 0.04], [0.58, 0.04, 1]]}}}))
    return p


def cli(capsys, *args: str) -> tuple[int, str, str]:
    """The command in this process (the console script's entry point)."""
    from pillarflow.cli import main

    status = main(["ensemble", *args])
    cap = capsys.readouterr()
    return status, cap.out, cap.err


def test_steady_json_contract(tmp_path, capsys):
    out = tmp_path / "ens"
    args = ["--scenario", "steady", "--posterior", str(_fits(tmp_path)), "--vary",
            "theta_deg=28:31", "--members", "64", "--workers", "0", "--seed", "3",
            "--out", str(out), "--json"]
    status, stdout, stderr = cli(capsys, *args)
    assert status == 0, stderr
    doc = json.loads(stdout)
    for key in ("members_done", "members_failed", "wall_s", "workers"):
        assert key in doc
    assert doc["members_done"] + doc["members_failed"] == 64
    q = doc["Q_tilde"]
    assert q["p05"] <= q["p50"] <= q["p95"]
    assert "members" in stderr and "ETA" in stderr  # progress on stderr
    assert (out / "report.html").exists() and (out / "Q_tilde_cdf.csv").exists()
    # the same command again: same numbers from the cache
    status, stdout, stderr = cli(capsys, *args, "--no-report")
    assert status == 0 and json.loads(stdout)["Q_tilde"] == doc["Q_tilde"]
    assert "read from the cache" in stderr


@pytest.mark.parametrize("args, words", [
    (["--members", "0"], "members"),
    (["--members", "4", "--vary", "beta=2:1"], "no support"),
    (["--members", "4", "--vary", "beta=1:1"], "no support"),
    (["--members", "4", "--vary", "nope=1:2"], "not an input"),
    (["--members", "4", "--workers", "-1"], "workers"),
])
def test_bad_input_one_line_exit_2(tmp_path, capsys, args, words):
    from pillarflow.cli import main

    status = main(["ensemble", "--scenario", "steady", "--seed", "1", "--out",
                   str(tmp_path / "o"), *args])
    err = capsys.readouterr()
    assert status == 2
    lines = err.err.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], err.err
    assert err.out == ""
    assert not (tmp_path / "o").exists()


def test_posterior_that_is_not_a_fit_refused(tmp_path, capsys):
    bad = tmp_path / "x.json"
    bad.write_text('{"hello": 1}')
    status, stdout, stderr = cli(capsys, "--scenario", "steady", "--posterior", str(bad),
                                 "--members", "4", "--seed", "1", "--out", str(tmp_path / "o"))
    assert status == 2 and len(stderr.strip().splitlines()) == 1 and stdout == ""
    assert "not a fit result" in stderr


def test_unreachable_scheduler_exit_2_within_seconds(tmp_path):
    t0 = time.perf_counter()
    r = run_cli("--scenario", "steady", "--members", "4", "--seed", "1", "--out",
                str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:9",
                "--connect-timeout-s", "2")
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "scheduler" in r.stderr
    assert time.perf_counter() - t0 < 30  # interpreter + imports + 2 s timeout
    assert not (tmp_path / "o").exists()


def test_kill_and_resume_gives_the_uninterrupted_result(tmp_path, capsys):
    args = ["--scenario", "steady", "--vary", "theta_deg=28:31", "--vary", "beta=1.3:1.7",
            "--members", "1500", "--chunk-size", "5", "--workers", "0", "--seed", "8",
            "--no-report"]
    ref = tmp_path / "ref"
    assert cli(capsys, *args, "--out", str(ref))[0] == 0
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "pillarflow.cli", "ensemble", *args,
                             "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=ENV)
    deadline = time.time() + 120
    while time.time() < deadline:
        chunks = list((out / "members").glob("chunk_*")) if (out / "members").exists() else []
        if len(chunks) >= 20:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    n_cached = len(list((out / "members").glob("chunk_*")))
    assert 20 <= n_cached < 300, "the kill came too late to test a resume"
    status, _, stderr = cli(capsys, *args, "--out", str(out), "--json")
    assert status == 0, stderr
    assert (out / "members.csv").read_text() == (ref / "members.csv").read_text()
    assert (out / "Q_tilde_cdf.csv").read_text() == (ref / "Q_tilde_cdf.csv").read_text()


def test_design_with_posterior_and_confidence(tmp_path, capsys):
    from pillarflow.cli import main

    fits = _fits(tmp_path)
    base = ["design", "--theta-deg", "29.5", "--h-over-d", "10", "--target-ratio", "0.667",
            "--posterior", str(fits), "--draws", "200", "--json"]
    assert main([*base, "--confidence", "0.95"]) == 0
    hi = json.loads(capsys.readouterr().out)
    assert main([*base, "--confidence", "0.5"]) == 0
    mid = json.loads(capsys.readouterr().out)
    assert hi["confidence"] == 0.95 and hi["n_used"] == 200
    # more confidence needs more trees; the median is near the best-fit density
    assert hi["chi_c_m2"] > mid["chi_c_m2"]
    assert mid["chi_c_m2"] == pytest.approx(mid["chi_c_point_m2"], rel=0.05)
    assert main([*base[:-1], "--confidence", "1.2"]) == 2
    assert "confidence" in capsys.readouterr().err


# --- issue 22: refusals before work, --force safety, damaged cache, fixed parameters -------

STEADY = ["--scenario", "steady", "--seed", "1", "--workers", "0", "--no-report"]


@pytest.mark.parametrize("args, words", [
    (["--members", "100000000", "--sensitivity", "--vary", "beta=1:2"], "needs about"),
    (["--members", "1000000000"], "needs about"),
    (["--members", "4", "--workers", "100000"], "workers = 100000"),
    (["--members", "4", "--posterior-params", "beta"], "--posterior-params goes with"),
    (["--members", "4", "--vary", "theta_deg=steep,flat"], "theta_deg"),
])
def test_requests_refused_up_front(tmp_path, capsys, args, words):
    args = [a for a in STEADY if a not in ("--workers", "0")] + args if "--workers" in args \
        else [*STEADY, *args]
    status, stdout, stderr = cli(capsys, *args, "--out", str(tmp_path / "o"))
    lines = stderr.strip().splitlines()
    assert status == 2 and len(lines) == 1 and words in lines[0], stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("content, words", [
    (b"\x00\x01\x02binary", "not a dask scheduler file"),
    (b'{"id": "x"}', "no 'address'"),
    (b'{"address": "http://127.0.0.1:8787"}', "http:// is not a dask scheduler address"),
])
def test_bad_scheduler_files_are_one_line(tmp_path, capsys, content, words):
    f = tmp_path / "sched.json"
    f.write_bytes(content)
    status, _, stderr = cli(capsys, "--scenario", "steady", "--seed", "1", "--members", "4",
                            "--scheduler", str(f), "--out", str(tmp_path / "o"))
    lines = stderr.strip().splitlines()
    assert status == 2 and len(lines) == 1 and words.split(":")[0] in lines[0], stderr


def test_http_scheduler_and_huge_timeout_refused(tmp_path, capsys):
    base = ["--scenario", "steady", "--seed", "1", "--members", "4", "--out",
            str(tmp_path / "o")]
    status, _, stderr = cli(capsys, *base, "--scheduler", "http://127.0.0.1:8787")
    assert status == 2 and "not a dask scheduler address" in stderr
    status, _, stderr = cli(capsys, *base, "--scheduler", "tcp://127.0.0.1:9",
                            "--connect-timeout-s", "1e308")
    assert status == 2 and "connect_timeout_s" in stderr


def test_force_never_writes_over_inputs_links_or_other_runs(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    post = out / "summary.json"
    post.write_bytes(_fits(tmp_path).read_bytes())
    before = post.read_bytes()
    status, _, stderr = cli(capsys, *STEADY, "--members", "4", "--posterior", str(post),
                            "--out", str(out), "--force")
    assert status == 2 and "a file the run writes" in stderr and post.read_bytes() == before
    other = out / "fit.json"          # any input inside the ensemble's directory
    other.write_bytes(before)
    status, _, stderr = cli(capsys, *STEADY, "--members", "4", "--posterior", str(other),
                            "--out", str(out), "--force")
    assert status == 2 and "inside" in stderr and other.read_bytes() == before
    # --out a link to a directory: refused, the target untouched
    target = tmp_path / "target"
    target.mkdir()
    (target / "mine.txt").write_text("mine")
    link = tmp_path / "link"
    link.symlink_to(target)
    status, _, stderr = cli(capsys, *STEADY, "--members", "4", "--out", str(link), "--force")
    assert status == 2 and "symbolic link" in stderr
    assert sorted(p.name for p in target.iterdir()) == ["mine.txt"]
    # a directory of another tool's run (reproduce): refused even with --force
    rep = tmp_path / "rep"
    rep.mkdir()
    (rep / "pillarflow_reproduce.json").write_text("{}")
    status, _, stderr = cli(capsys, *STEADY, "--members", "4", "--out", str(rep), "--force")
    assert status == 2 and "pillarflow reproduce" in stderr
    assert sorted(p.name for p in rep.iterdir()) == ["pillarflow_reproduce.json"]


def test_noninertial_posterior_members_carry_its_cd(tmp_path, capsys):
    p = tmp_path / "fits.json"
    p.write_text(json.dumps({"flow_noninertial": {
        "kind": "flow", "param_names": ["I0", "beta"], "values": [0.35, 1.5],
        "covariance": [[1e-5, 0.0], [0.0, 1e-3]], "cd": 0.0, "theta1_deg": 21.0,
        "theta2_deg": 34.0, "fixed": ["theta1_deg", "theta2_deg", "cd"]}}))
    status, stdout, stderr = cli(capsys, *STEADY, "--members", "8", "--posterior", str(p),
                                 "--posterior-fit", "flow_noninertial", "--out",
                                 str(tmp_path / "o"), "--json")
    assert status == 0, stderr
    # every member's Q~ is the model's with cd = 0 and the fit's angles, not the defaults
    import csv

    from pillarflow.ensemble.members import SteadyScenario
    from pillarflow.params import PAPER

    rows = list(csv.DictReader((tmp_path / "o" / "members.csv").open()))
    assert len(rows) == 8
    r = rows[0]
    scen = SteadyScenario(params=PAPER)
    want = scen.run({"i0": float(r["i0"]), "beta": float(r["beta"]), "cd": 0.0,
                     "theta1_deg": 21.0, "theta2_deg": 34.0}).scalars["Q_tilde"]
    mixed = scen.run({"i0": float(r["i0"]), "beta": float(r["beta"])}).scalars["Q_tilde"]
    assert float(r["Q_tilde"]) == pytest.approx(want, rel=1e-9)
    assert abs(mixed - want) > 1e-3 * abs(want)


@pytest.mark.parametrize("damage", ["truncate_npy", "empty_records", "zero_npy"])
def test_resume_recomputes_damaged_cache_entries(tmp_path, capsys, damage):
    pytest.importorskip("pillarflow.terrain.solver")
    case = tmp_path / "case.toml"
    case.write_text("demo = true\ndemo_cell_size_m = 80.0\nt_end_s = 20.0\n")
    args = ["--scenario", "terrain", "--case", str(case), "--vary", "mu=0.14:0.2",
            "--members", "2", "--chunk-size", "1", "--workers", "0", "--seed", "2",
            "--no-report", "--json"]
    out = tmp_path / "ens"
    status, ref, stderr = cli(capsys, *args, "--out", str(out))
    assert status == 0, stderr
    chunk = out / "members" / "chunk_000001"
    npy = chunk / "peak_pressure_kPa.npy"
    if damage == "truncate_npy":
        npy.write_bytes(npy.read_bytes()[:100])
    elif damage == "zero_npy":
        npy.write_bytes(b"")
    else:
        (chunk / "records.json").write_text("")
    status, again, stderr = cli(capsys, *args, "--out", str(out))
    assert status == 0, stderr
    assert "damaged" in stderr
    a, b = json.loads(ref), json.loads(again)
    assert a["runout_m"] == b["runout_m"]


def test_resume_after_the_cases_raster_changed_is_another_ensemble(tmp_path, capsys):
    pytest.importorskip("pillarflow.terrain.solver")
    from pillarflow.ensemble.terrain_member import TerrainScenario
    from pillarflow.terrain.demo import demo_inputs
    from pillarflow.terrain.rasters import write_raster

    dem, rel = demo_inputs(80.0)
    write_raster(tmp_path / "dem.asc", dem.values, dem.grid)
    write_raster(tmp_path / "rel.asc", rel.values, rel.grid)
    case = tmp_path / "case.toml"
    case.write_text('dem = "dem.asc"\nrelease = "rel.asc"\n')
    d1 = TerrainScenario.from_case(case).describe()
    write_raster(tmp_path / "rel.asc", rel.values * 2.0, rel.grid)
    d2 = TerrainScenario.from_case(case).describe()
    assert d1["case_toml"] == d2["case_toml"] and d1 != d2
