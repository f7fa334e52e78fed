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
