"""A killed lab run resumes from its checkpoint and gives the same record bitwise."""

import numpy as np
import pytest

from pillarflow.transient.controller import Controller
from pillarflow.transient.scenarios import lab


def _dying_after(n_calls):
    """A Controller._call that raises KeyboardInterrupt at its n-th call (a kill)."""
    original = Controller._call
    calls = [0]

    def dying(*args, **kwargs):
        calls[0] += 1
        if calls[0] == n_calls:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    return staticmethod(dying), calls


def test_killed_run_resumes_bitwise(tmp_path, monkeypatch):
    cfg = lab.LabConfig(theta_deg=29.5, reservoir_kg=1.0, nx=40)
    ref = lab.run_lab(cfg, progress=None)
    ckpt = tmp_path / "run.ckpt.npz"
    original = Controller.__dict__["_call"]
    dying, calls = _dying_after(6)
    # short compiled calls, so that the kill comes in the middle of the run
    monkeypatch.setattr(Controller, "CALL_S", 1e-4)
    monkeypatch.setattr(Controller, "_call", dying)
    with pytest.raises(KeyboardInterrupt):
        lab.run_lab(cfg, checkpoint_path=ckpt, checkpoint_every_s=0.0, progress=None)
    assert ckpt.exists()
    monkeypatch.setattr(Controller, "_call", original)
    run = lab.run_lab(cfg, checkpoint_path=ckpt, resume=True, progress=None)
    assert np.array_equal(run.dataset["mass_kg"].values, ref.dataset["mass_kg"].values)
    assert run.summary["mass_balance_rel_error"] < 1e-10
    assert not ckpt.exists()  # removed after a completed run


def test_checkpoint_of_other_config_is_refused(tmp_path, monkeypatch):
    from pillarflow import ParameterError

    ckpt = tmp_path / "c.npz"
    cfg = lab.LabConfig(theta_deg=29.5, reservoir_kg=0.2, nx=20)
    dying, _ = _dying_after(3)
    monkeypatch.setattr(Controller, "CALL_S", 1e-4)
    monkeypatch.setattr(Controller, "_call", dying)
    with pytest.raises(KeyboardInterrupt):
        lab.run_lab(cfg, checkpoint_path=ckpt, checkpoint_every_s=0.0, progress=None)
    monkeypatch.undo()
    other = lab.LabConfig(theta_deg=30.0, reservoir_kg=0.2, nx=20)
    with pytest.raises(ParameterError, match="another configuration"):
        lab.run_lab(other, checkpoint_path=ckpt, resume=True, progress=None)
