"""The examples in examples/ run and print what they promise."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("name", ["steady_forest.py", "forest_design.py",
                                  "virtual_lab_run.py"])
def test_example_runs(name, tmp_path):
    args = [sys.executable, str(EXAMPLES / name)]
    if name != "forest_design.py":
        args.append(str(tmp_path / ("out.png" if name == "steady_forest.py" else "")))
    res = subprocess.run(args, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip()


def test_sample_scale_records_process(tmp_path):
    """``pillarflow process examples/scale_records/*.csv`` (the README's example data)."""
    import json

    files = sorted(str(p) for p in (EXAMPLES / "scale_records").glob("*.csv"))
    assert len(files) >= 3
    res = subprocess.run([sys.executable, "-m", "pillarflow.cli", "process", *files,
                          "--json"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    runs = {r["run_id"]: r for r in doc["runs"]}
    a, b = runs["chi0.51_th29.5_H5.5_a"], runs["chi0.51_th29.5_H5.5_b"]
    assert a["steady"] and b["steady"] and runs["chi0.00_th29.5_H4.5"]["steady"]
    # the repeats are one flow read with two noise draws: the same <Q> within their errors
    assert abs(a["Q_kg_s"] - b["Q_kg_s"]) < 3 * (a["Q_std_kg_s"] ** 2 + b["Q_std_kg_s"] ** 2) ** .5
    slow = runs["chi0.51_th28.0_H5.5"]
    assert not slow["steady"] and slow["reason"].startswith("no plateau")
    (group,) = [g for g in doc["groups"] if g["n_repeats"] == 2]
    assert group["chi_per_cm2"] == 0.51
