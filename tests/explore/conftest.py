"""Fixtures of the explorer's browser tests (helpers in explore_helpers.py)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest
from explore_helpers import PILLARFLOW, SKIP, Served, make_driver


@pytest.fixture(scope="session")
def terrain_runs(tmp_path_factory) -> list[Path]:
    """Two small demo terrain runs (20 m cells, 80 x 20): with and without the forest."""
    if SKIP:
        pytest.skip(SKIP)
    base = tmp_path_factory.mktemp("terrain")
    outs = []
    for name, extra in (("forest", []), ("clear", ["--forest-nd-per-m", "0"])):
        out = base / name
        cmd = [*PILLARFLOW, "simulate", "terrain", "--demo",
               "--demo-cell-size-m", "20", "--snapshot-every-s", "5", "--no-maps",
               "--out", str(out), *extra]
        env = {**os.environ, "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS", "1")}
        res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
        assert res.returncode == 0, res.stderr[-2000:]
        outs.append(out)
    return outs


@pytest.fixture(scope="session")
def lab_run(tmp_path_factory) -> Path:
    """A short virtual lab run (1D, 50 cells, 12 s)."""
    if SKIP:
        pytest.skip(SKIP)
    out = tmp_path_factory.mktemp("lab") / "lab.nc"
    cmd = [*PILLARFLOW, "simulate", "lab", "--theta-deg", "29.5",
           "--chi-per-cm2", "0.51", "--nx", "50", "--reservoir-kg", "5", "--t-end-s", "12",
           "--noise-kg", "0.002", "--seed", "1", "--out", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    return out


@pytest.fixture(scope="session")
def reproduce_dir(tmp_path_factory) -> Path:
    """A reproduce-like folder: a small flow table and a fit posterior (fits.json).

    The table's points are written by hand (they are only drawn); the posterior is a
    normal of I0, β, C_d around the paper's values with standard errors 0.02, 0.1, 0.3.
    """
    d = tmp_path_factory.mktemp("reproduce")
    rows = ["chi_per_cm2,theta_deg,h_over_d,Q_tilde",
            "0.51,29.5,6.0,4.8", "0.51,29.5,8.0,7.1", "0.51,29.5,10.0,9.1",
            "0.51,29.5,12.0,11.0", "0.0,29.5,10.0,14.0", "0.25,30.0,9.0,10.0"]
    (d / "flow.csv").write_text("\n".join(rows) + "\n")
    fit = {"kind": "flow", "param_names": ["I0", "beta", "cd"], "values": [0.35, 1.5, 3.0],
           "covariance": [[0.02**2, 0, 0], [0, 0.1**2, 0], [0, 0, 0.3**2]]}
    (d / "fits.json").write_text(json.dumps({"flow_inertial": fit}))
    return d


@pytest.fixture(scope="session")
def ensemble_dir(terrain_runs, tmp_path_factory) -> Path:
    """A small terrain ensemble with Sobol' indices (4 base members: 16 runs, 40 m cells)."""
    base = tmp_path_factory.mktemp("ens")
    demo = base / "demo40"
    env = {**os.environ, "NUMBA_NUM_THREADS": os.environ.get("NUMBA_NUM_THREADS", "1")}
    res = subprocess.run([*PILLARFLOW, "simulate", "terrain", "--demo",
                          "--demo-cell-size-m", "40", "--no-maps", "--out", str(demo)],
                         capture_output=True, text=True, env=env, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    out = base / "ens"
    res = subprocess.run([*PILLARFLOW, "ensemble", "--scenario",
                          "terrain", "--case", str(demo / "case.toml"), "--vary",
                          "mu=0.14:0.20", "--vary", "forest_scale=0.5:1.5", "--members", "4",
                          "--sensitivity", "--seed", "1", "--workers", "1", "--out", str(out)],
                         capture_output=True, text=True, env=env, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    return out


@pytest.fixture(scope="session")
def served(terrain_runs, lab_run, reproduce_dir, ensemble_dir, tmp_path_factory):
    s = Served([*terrain_runs, lab_run, reproduce_dir, ensemble_dir],
               tmp_path_factory.mktemp("export"))
    yield s
    s.stop()


@pytest.fixture(scope="session")
def driver():
    if SKIP:
        pytest.skip(SKIP)
    d = make_driver()
    yield d
    d.quit()


