"""The `pillarflow predict` and `pillarflow design` commands (DESIGN §4 contracts)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import pillarflow as pf
from pillarflow.cli import main


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pillarflow.cli", *args], capture_output=True,
                          text=True, timeout=120)


def test_predict_json_single_point(capsys):
    assert main(["predict", "--theta-deg", "29.5", "--h-over-d", "10", "--chi-per-cm2", "0.51",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    ref = pf.predict(29.5, 10.0, 0.51)
    assert doc["Q_tilde"] == pytest.approx(float(ref.Q_tilde), rel=1e-12)
    assert doc["state"] == "steady"
    for key in ("U_m_s", "Fr", "I_b", "theta_deg", "h_over_d", "chi_per_cm2"):
        assert key in doc
    assert doc["theta_deg"] == 29.5


def test_predict_table_and_overrides(capsys, tmp_path):
    assert main(["predict", "--theta-deg", "25:35:3", "--h-over-d", "5,10", "--cd", "0",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert len(doc["Q_tilde"]) == 6 and len(doc["state"]) == 6
    assert doc["params"]["cd"] == 0.0
    out = tmp_path / "t.csv"
    assert main(["predict", "--theta-deg", "30", "--h-over-d", "5:10:6", "--out", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert lines[0].startswith("theta_deg,h_over_d,chi_per_cm2,state,Q_tilde")
    assert len(lines) == 7
    # refuses to overwrite without --force
    assert main(["predict", "--theta-deg", "30", "--h-over-d", "5", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert len(out.read_text().splitlines()) == 7


def test_accelerating_state_is_null_in_json(capsys):
    assert main(["predict", "--theta-deg", "40", "--h-over-d", "10", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["state"] == "accelerating" and doc["U_m_s"] is None


@pytest.mark.parametrize(
    "args",
    [
        ["predict", "--theta-deg", "95", "--h-over-d", "10"],
        ["predict", "--theta-deg", "30", "--h-over-d", "-1"],
        ["predict", "--theta-deg", "30", "--h-over-d", "5", "--chi-per-cm2", "-1"],
        ["predict", "--theta-deg", "30", "--h-over-d", "5", "--chi-per-cm2", "30"],
        ["predict", "--theta-deg", "30", "--h-over-d", "nan"],
        ["predict", "--theta-deg", "30", "--h-over-d", "5", "--theta1-deg", "40"],
        ["predict", "--theta-deg", "30", "--h-over-d", "5", "--bogus", "1"],
        ["predict", "--theta-deg", "abc", "--h-over-d", "5"],
        ["design", "--theta-deg", "29.5", "--h-m", "0.005", "--target-ratio", "2"],
    ],
)
def test_bad_input_exits_2_without_traceback(args):
    res = run_cli(*args)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    last = res.stderr.strip().splitlines()[-1]
    assert "error" in last
    assert res.stdout == ""


def test_design_json(capsys):
    assert main(["design", "--theta-deg", "29.5", "--h-m", "0.005", "--target-ratio", "0.6667",
                 "--no-inertial", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert 0.15 < doc["chi_c_per_cm2"] < 0.3
    assert main(["design", "--theta-deg", "29.5", "--h-over-d", "10", "--chi-per-cm2", "0.51",
                 "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert 0 < doc["flux_ratio"] < 1
