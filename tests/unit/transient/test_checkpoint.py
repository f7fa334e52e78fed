"""A killed lab run resumes from its checkpoint and gives the same record bitwise."""

import numpy as np
import pytest

from pillarflow.transient.scenarios import lab
from pillarflow.transient.solver import Solver


def test_killed_run_resumes_bitwise(tmp_path, monkeypatch):
    cfg = lab.LabConfig(theta_deg=29.5, reservoir_kg=1.0, nx=40)
    ref = lab.run_lab(cfg, progress=None)
    ckpt = tmp_path / "run.ckpt.npz"
    original = Solver.step
    calls = [0]

    def dying_step(self, *args, **kwargs):
        calls[0] += 1
        if calls[0] == 800:
            raise KeyboardInterrupt
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Solver, "step", dying_step)
    with pytest.raises(KeyboardInterrupt):
        lab.run_lab(cfg, checkpoint_path=ckpt, checkpoint_every_s=0.0, progress=None)
    assert ckpt.exists()
    monkeypatch.setattr(Solver, "step", original)
    run = lab.run_lab(cfg, checkpoint_path=ckpt, resume=True, progress=None)
    assert np.array_equal(run.dataset["mass_kg"].values, ref.dataset["mass_kg"].values)
    assert run.summary["mass_balance_rel_error"] < 1e-10
    assert not ckpt.exists()  # removed after a completed run


def test_checkpoint_of_other_config_is_refused(tmp_path):
    from pillarflow import ParameterError

    ckpt = tmp_path / "c.npz"
    cfg = lab.LabConfig(theta_deg=29.5, reservoir_kg=0.2, nx=20)
    calls = [0]
    original = Solver.step

    def dying(self, *a, **k):
        calls[0] += 1
        if calls[0] == 50:
            raise KeyboardInterrupt
        return original(self, *a, **k)

    Solver.step = dying
    try:
        with pytest.raises(KeyboardInterrupt):
            lab.run_lab(cfg, checkpoint_path=ckpt, checkpoint_every_s=0.0, progress=None)
    finally:
        Solver.step = original
    other = lab.LabConfig(theta_deg=30.0, reservoir_kg=0.2, nx=20)
    with pytest.raises(ParameterError, match="another configuration"):
        lab.run_lab(other, checkpoint_path=ckpt, resume=True, progress=None)
