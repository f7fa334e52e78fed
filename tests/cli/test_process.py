"""``pillarflow process``: JSON contract, repeats, flags, errors."""

from __future__ import annotations

import json

import pytest

from pillarflow.cli import main
from pillarflow.lab import synthetic_record, write_scale_record


@pytest.fixture()
def records(tmp_path):
    paths = []
    for i, q in enumerate((0.20, 0.21, 0.19)):
        rec, _ = synthetic_record(seed=i, q_kg_s=q, plateau_s=15, tail_s=4)
        meta = {"theta_deg": 29.5, "chi_per_cm2": 0.51, "h_over_d": 10.0, "run_id": f"r{i}"}
        paths.append(write_scale_record(tmp_path / f"r{i}.csv", rec.time_s, rec.mass_kg, meta))
    return paths


def _json(capsys, argv):
    assert main(argv) == 0
    out = capsys.readouterr().out
    return json.loads(out)


def test_single_file_json(capsys, records):
    doc = _json(capsys, ["process", str(records[0]), "--json"])
    for key in ("Q_kg_s", "Q_std_kg_s", "t_start_s", "t_end_s", "Q_tilde", "Q_tilde_std"):
        assert isinstance(doc[key], float)
    assert doc["steady"] is True
    assert doc["Q_kg_s"] == pytest.approx(0.20, rel=5e-3)
    assert doc["runs"][0]["run_id"] == "r0"
    assert doc["theta_deg"] == 29.5


def test_repeats_averaged(capsys, records):
    doc = _json(capsys, ["process", *map(str, records), "--json"])
    assert len(doc["runs"]) == 3 and "Q_kg_s" not in doc
    (group,) = doc["groups"]
    assert group["n_repeats"] == 3
    assert group["Q_kg_s"] == pytest.approx(sum(r["Q_kg_s"] for r in doc["runs"]) / 3)


def test_flags_override_metadata_plot_and_table(capsys, records, tmp_path):
    plot, table = tmp_path / "f.png", tmp_path / "t.csv"
    doc = _json(capsys, ["process", str(records[0]), "--theta-deg", "31", "--chi-per-cm2",
                         "0", "--h-over-d", "12", "--plot", str(plot), "--out", str(table),
                         "--json"])
    assert doc["theta_deg"] == 31 and doc["chi_per_cm2"] == 0 and doc["h_over_d"] == 12
    assert plot.stat().st_size > 1000
    assert table.read_text().startswith("chi_per_cm2,theta_deg,h_over_d,Q_tilde,Q_tilde_std")
    err = capsys.readouterr().err
    assert main(["process", str(records[0]), "--out", str(table)]) == 2
    assert "exists" in capsys.readouterr().err
    del err


def test_text_output(capsys, records):
    assert main(["process", *map(str, records)]) == 0
    out = capsys.readouterr().out
    assert "r0" in out and "n_repeats" in out


def test_bad_file_exit_2(capsys, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,mass\n0,1\n")
    assert main(["process", str(bad), "--json"]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert "bad.csv" in cap.err and "time_s" in cap.err


def test_h_mm_with_h_over_d_is_an_error(capsys, records):
    assert main(["process", str(records[0]), "--h-mm", "4", "--h-over-d", "9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--h-mm" in err[0] and "--h-over-d" in err[0], err


def test_warnings_one_channel_one_format(tmp_path):
    import subprocess
    import sys

    import numpy as np

    rec, _ = synthetic_record(seed=3, q_kg_s=0.2, plateau_s=15, tail_s=4)
    m = rec.mass_kg.copy()
    m[len(m) // 2] += 0.5  # a spike: a DataRepairWarning from the lab pipeline
    meta = {"theta_deg": 29.5, "chi_per_cm2": 0.51, "h_mm": 4.5, "run_id": "spiky"}
    a = write_scale_record(tmp_path / "a.csv", rec.time_s, m, meta)
    t = np.arange(0.0, 20.0, 0.02)  # no flow at all: a NoPlateauWarning, grouped away
    b = write_scale_record(tmp_path / "b.csv", t, 1e-4 * np.sin(t), {**meta, "run_id": "b"})
    res = subprocess.run([sys.executable, "-m", "pillarflow.cli", "process", str(a), str(b),
                          "--out", str(tmp_path / "t.csv")], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    lines = [x for x in res.stderr.splitlines() if x.strip()]
    assert len(lines) >= 2
    for line in lines:
        assert line.startswith("pillarflow process: warning: "), line
        assert ".py:" not in line, line
    assert len(lines) == len(set(lines))


def test_a_flat_record_is_not_a_data_point(capsys, tmp_path):
    """Issue 21: a dead scale channel (constant mass) came out as a steady zero flux with
    zero error and was written into the tidy table."""
    import numpy as np

    from pillarflow.fitting import read_flow_csv

    t = np.arange(0.0, 30.0, 0.02)
    meta = {"theta_deg": 25.0, "chi_per_cm2": 0.51, "gate_mm": 5.5, "h_over_d": 10.0}
    flat = write_scale_record(tmp_path / "flat.csv", t, np.full(t.size, 0.35), meta)
    out = tmp_path / "flat_tidy.csv"
    doc = _json(capsys, ["process", str(flat), "--out", str(out), "--json"])
    assert doc["steady"] is False and doc["reason"].startswith("no flow")
    assert doc["Q_kg_s"] is None and doc["Q_std_kg_s"] is None  # not a measured zero
    assert doc["groups"][0]["n_repeats"] == 0
    # the tidy table holds its header and no row: no data point for the fits
    assert out.read_text().strip().splitlines()[0].startswith("chi_per_cm2,theta_deg")
    assert len(out.read_text().strip().splitlines()) == 1
    # a real record next to it is the only row the fits read
    rec, _ = synthetic_record(seed=0, q_kg_s=0.2, plateau_s=15, tail_s=4)
    good = write_scale_record(tmp_path / "good.csv", rec.time_s, rec.mass_kg,
                              {**meta, "theta_deg": 29.5})
    both = tmp_path / "both_tidy.csv"
    _json(capsys, ["process", str(flat), str(good), "--out", str(both), "--json"])
    assert len(read_flow_csv(both)) == 1
