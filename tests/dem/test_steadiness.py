"""The driver's steadiness tests on synthetic chunk records (no LAMMPS needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pillarflow.dem.geometry import bare_layout
from pillarflow.dem.inputs import DemConfig
from pillarflow.dem.runner import DemRun, RunControl

THETA_DEG = 27.0


def _run_with_history(tmp_path, u_of_t, noise=0.0, n=300, seed=0):
    cfg = DemConfig(theta_deg=THETA_DEG, layout=bare_layout(6.0), h_target=4.0)
    ctl = RunControl(chunk_steps=1000, window_chunks=200, min_chunks=100, settle_steps=0)
    run = DemRun(cfg, ctl, tmp_path, progress=None)
    mass = run.system.free_mass
    rng = np.random.default_rng(seed)
    steps = 1000 * np.arange(1, n + 1)
    t = steps * cfg.dt
    u = u_of_t(t) + noise * rng.standard_normal(n)
    run.history.step = steps.tolist()
    run.history.avg = [[mass * ui, 0.5 * mass * ui * ui] for ui in u]
    return run


def test_flat_noisy_flow_is_steady(tmp_path):
    run = _run_with_history(tmp_path, lambda t: np.full_like(t, 2.0), noise=0.02)
    assert run.check_steady()


@pytest.mark.parametrize("accel_over_g_cos", [0.01, -0.01])
def test_slowly_drifting_flow_is_not_steady(tmp_path, accel_over_g_cos):
    # a = 0.01 g cos θ over 20 √(d/g): 0.18 √(gd) of drift on U = 10, i.e. 1.8 % (inside the
    # 3 % drift tolerance), in noise of 0.05 √(gd) per chunk; but it is twice the tolerated
    # acceleration (0.005 g cos θ): a fast flow still speeding up is not steady
    a = accel_over_g_cos * math.cos(math.radians(THETA_DEG))
    run = _run_with_history(tmp_path, lambda t: 10.0 + a * (t - t[0]), noise=0.05)
    assert not run.check_steady()


def test_arrested_layer_is_steady(tmp_path):
    run = _run_with_history(tmp_path, lambda t: np.full_like(t, 1e-5))
    assert run.check_steady()
