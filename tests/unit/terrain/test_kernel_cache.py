"""The terrain kernels are cached on disk across processes.

A second process that runs a case of the same friction law loads the compiled kernels
from numba's disk cache instead of compiling them again: its dispatchers report cache
hits and no misses (numba's own counters, ``Dispatcher.stats``), so the check does not
depend on how loaded the machine is. The law pieces get a stable identity from the
friction-law registry (``pillarflow.laws._kernels.law_kernel``); without it the kernels,
specialised on the pieces, would never be found again by another process.
"""

import json
import os
import subprocess
import sys

import pytest

# a tiny case, run in a fresh interpreter; prints what numba's counters say
_CHILD = r"""
import json, math
import numpy as np
from pillarflow import _numba_cache
from pillarflow.terrain import kernel_numba as kn
from pillarflow.terrain.presets import preset
from pillarflow.terrain.solver import run_terrain

ny, nx, dx = 10, 16, 5.0
y, x = np.mgrid[0:ny, 0:nx] * dx
z = -x * math.tan(math.radians(32.0))
rel = np.zeros((ny, nx))
rel[4:6, 2:4] = 1.0
r = run_terrain(z, dx, rel, friction=preset("snow").friction(), t_end_s=2.0,
                snapshot_every_s=None)
out = {"compile_s": r.compile_s, "fallback": _numba_cache._STATE["tmp"] is not None}
for name in ("advance", "initial_rate", "wet_bounds"):
    st = getattr(kn, name).stats
    out[name] = [sum(st.cache_hits.values()), sum(st.cache_misses.values())]
print(json.dumps(out))
"""


def _child() -> dict:
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    res = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True,
                         env=env, timeout=900)
    assert res.returncode == 0, (
        f"child exited with {res.returncode} (a negative code is a signal: a damaged or "
        f"stale numba cache; see docs/terrain.md, 'Compile cost'):\n{res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_second_process_loads_the_kernels_from_the_disk_cache():
    first = _child()  # loads the kernels, or compiles and caches them (a cold cache)
    if first["fallback"]:
        pytest.skip("numba cannot write a cache beside pillarflow or under HOME: each "
                    "process caches in its own temporary directory by design")
    second = _child()
    for name in ("advance", "initial_rate", "wet_bounds"):
        hits, misses = second[name]
        assert misses == 0 and hits >= 1, (name, first[name], second[name])
    if first["advance"][1] > 0:  # the first process compiled: loading must be far cheaper
        assert second["compile_s"] < 0.2 * first["compile_s"], (first, second)
