"""benchmarks/avaframe_compare.py: its own metrics, the generated terrain, the skip path.

The comparison with AvaFrame itself needs AvaFrame (its own venv) and minutes; it is a
benchmark, not a test. Here: the footprint function against hand-counted cells, the
hockey-stick formula against generateTopo's geometry (slope, flat foreland, continuity), and
that without AvaFrame the script exits 0 with one message on stderr.
"""

from __future__ import annotations

import importlib.util
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[3] / "benchmarks" / "avaframe_compare.py"


@pytest.fixture(scope="module")
def cmp():
    spec = importlib.util.spec_from_file_location("avaframe_compare", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_footprint_counts_cells_above_one_kpa(cmp):
    from pillarflow.terrain.rasters import Grid

    grid = Grid(nrows=3, ncols=30, cell_size_m=5.0, x_west_m=-2.5, y_north_m=12.5)
    ppr = np.zeros(grid.shape)
    ppr[1, 10:21] = 50.0      # cell centres x = 50 ... 100 m
    ppr[0, 22] = 1.0          # exactly the limit: not counted (> 1 kPa)
    ppr[2, 24] = 1.01         # x = 120 m: the farthest cell above the limit
    speed = np.zeros(grid.shape)
    speed[1, 12] = 17.0
    m = cmp.footprint(ppr, speed, grid)
    assert m["runout_m"] == pytest.approx(120.0 - cmp.RELEASE_BOX_M[0])
    assert m["affected_area_m2"] == pytest.approx(12 * 25.0)
    assert m["max_speed_m_s"] == 17.0


def test_hockey_stick_formula_geometry(cmp):
    t = cmp.TOPO["HS"]
    x = np.linspace(0.0, t["xEnd"], 20001)
    z = cmp.generated_elevation("HS", x)
    tan_a = math.tan(math.radians(t["meanAlpha"]))
    assert z[0] == pytest.approx(t["z0"])
    # straight slope at the top, flat foreland at the bottom, no step in between
    assert np.gradient(z, x)[100] == pytest.approx(-tan_a, rel=1e-9)
    assert np.all(z[x > t["z0"] / tan_a + t["rCirc"]] == 0.0)
    assert np.max(np.abs(np.diff(z))) < 1.01 * tan_a * (x[1] - x[0])
    assert np.all(np.diff(z) <= 1e-12)


def test_skips_cleanly_without_avaframe(tmp_path):
    res = subprocess.run([sys.executable, str(SCRIPT), "--avaframe-python",
                          str(tmp_path / "no_python")], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0
    assert res.stdout == ""
    assert "skipped" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_importing_the_script_leaves_the_environment_alone():
    """The script once set NUMBA_NUM_THREADS=1 at import: in the test process numba then
    refused every later parallel kernel (28 failures of the suite when run without that
    variable set). Only its main() may set it."""
    import os

    before = dict(os.environ)
    spec = importlib.util.spec_from_file_location("avaframe_compare_fresh", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert dict(os.environ) == before
    assert callable(mod.use_one_core)
