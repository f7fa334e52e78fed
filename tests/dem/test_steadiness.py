"""The driver's steadiness tests on synthetic chunk records (no LAMMPS needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pillarflow.dem.geometry import bare_layout
from pillarflow.dem.inputs import DemConfig
from pillarflow.dem.runner import DemResult, DemRun, RunControl, steady_label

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


class _FakeLammps:
    """Stands in for LAMMPS: only the step counter the driver loop reads."""

    def __init__(self):
        self.step = 0

    def extract_global(self, name):
        assert name == "ntimestep"
        return self.step


def _loop_run(tmp_path, *, max_steps, sample_chunks=20):
    """Drive ``DemRun.run`` over a flat (steady) synthetic record without LAMMPS."""
    cfg = DemConfig(theta_deg=THETA_DEG, layout=bare_layout(6.0), h_target=4.0)
    ctl = RunControl(chunk_steps=1000, window_chunks=50, min_chunks=50, settle_steps=0,
                     sample_chunks=sample_chunks, max_steps=max_steps, checkpoint_every=0,
                     progress_every=0)
    run = DemRun(cfg, ctl, tmp_path, progress=None)
    run.lmp = _FakeLammps()
    run.history.tilted = True
    mass = run.system.free_mass

    def chunk():
        run.lmp.step += ctl.chunk_steps
        run.history.step.append(run.lmp.step)
        run.history.avg.append([mass * 2.0, 0.5 * mass * 4.0])

    run.run_chunk = chunk
    run.result = lambda **kw: DemResult({})
    tmp_path.mkdir(parents=True, exist_ok=True)
    run.run()
    return run


def test_a_run_at_its_step_limit_is_not_steady(tmp_path):
    # steady from chunk 50, 20 sample chunks planned: 60 000 steps end inside the sample
    run = _loop_run(tmp_path / "cut", max_steps=60_000)
    assert run.history.steady_at is not None  # a sample had started ...
    assert run.stop_reason == "max_steps"
    assert steady_label(run.stop_reason) is False  # ... but the result is not steady


def test_a_completed_sample_is_steady(tmp_path):
    run = _loop_run(tmp_path / "full", max_steps=200_000)
    assert run.stop_reason == "steady"
    assert steady_label(run.stop_reason) is True


def test_block_stderr_exact_case_and_white_noise():
    import math

    import numpy as np

    from pillarflow.dem.analysis import block_stderr

    # two blocks with means 0 and 1: std (ddof 1) = 1/sqrt(2), over sqrt(2) blocks = 0.5
    assert block_stderr([0.0] * 5 + [1.0] * 5, n_blocks=2) == 0.5
    assert block_stderr(np.ones(100)) == 0.0
    assert math.isnan(block_stderr(np.ones(15), n_blocks=10))  # < 2 points per block
    # independent noise: the block estimate is sigma/sqrt(N) to its own ~25 % scatter
    y = np.random.default_rng(4).normal(0.0, 2.0, 40_000)
    assert 0.6 < block_stderr(y) / (2.0 / math.sqrt(y.size)) < 1.5
