"""Inputs shared by the fuzz suite: a valid scale record, stopping and flow tables."""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the harness module beside the tests


def _table(path: Path, data, cols) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for row in zip(*(getattr(data, c) for c in cols), strict=True):
            w.writerow([float(v) for v in row])
    return path


@pytest.fixture(scope="session")
def data_dir(tmp_path_factory) -> Path:
    """A directory with ``r0.csv`` (a scale record), ``stop.csv`` and ``flow.csv``."""
    from pillarflow.fitting import synthetic_flow, synthetic_stopping
    from pillarflow.lab import synthetic_record, write_scale_record

    d = tmp_path_factory.mktemp("fuzz_inputs")
    rec, _ = synthetic_record(seed=0, q_kg_s=0.2, plateau_s=15, tail_s=4)
    meta = {"theta_deg": 29.5, "chi_per_cm2": 0.51, "h_over_d": 10.0, "run_id": "r0"}
    write_scale_record(d / "r0.csv", rec.time_s, rec.mass_kg, meta)
    _table(d / "stop.csv", synthetic_stopping(seed=1),
           ["chi_per_cm2", "theta_deg", "hstop_over_d", "hstop_std_over_d"])
    _table(d / "flow.csv", synthetic_flow(seed=1),
           ["chi_per_cm2", "theta_deg", "h_over_d", "Q_tilde", "Q_tilde_std"])
    return d
