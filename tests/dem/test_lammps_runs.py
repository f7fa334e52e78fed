"""Short LAMMPS runs: conservation, restart equivalence, momentum budget (seconds each)."""

import math

import numpy as np
import pytest

from pillarflow.dem.geometry import bare_layout
from pillarflow.dem.inputs import ContactModel, DemConfig
from pillarflow.dem.runner import DemRun, RunControl


@pytest.fixture(autouse=True)
def _lammps(needs_lammps):
    return needs_lammps


def _momentum(run):
    lmp = run.lmp
    n = lmp.extract_global("nlocal")
    v = np.array(lmp.numpy.extract_atom("v")[:n])
    m = np.array(lmp.numpy.extract_atom("rmass")[:n])
    return (m[:, None] * v).sum(axis=0), 0.5 * float((m * (v**2).sum(axis=1)).sum())


def test_free_grains_conserve_number_and_momentum_and_lose_energy(tmp_path):
    # no gravity, no base, no pillars: only grain–grain contacts (pairwise equal and
    # opposite, Newton's third law) and the z-lids act, so Px, Py are conserved to
    # round-off while the inelastic, frictional contacts can only dissipate energy.
    cfg = DemConfig(theta_deg=0.0, layout=bare_layout(6.0), h_target=4.0, rough_base=False,
                    gravity=0.0, initial_speed=1.0, phi_fill=0.55,
                    contact=ContactModel(restitution=0.7), seed=5)
    run = DemRun(cfg, RunControl(chunk_steps=100, settle_steps=0), tmp_path, progress=None)
    run.start()
    try:
        p0, e0 = _momentum(run)
        n0 = run.lmp.get_natoms()
        scale = np.sum(run.system.diameter**3) * 1.0  # Σ m |v|max
        energies = [e0]
        for _ in range(10):
            run.lmp.command("run 200 pre no post no")
            energies.append(_momentum(run)[1])
        p1, _ = _momentum(run)
        assert run.lmp.get_natoms() == n0
        np.testing.assert_allclose(p1[:2], p0[:2], atol=1e-11 * scale)
        assert energies[-1] < 0.9 * energies[0]  # collisions happened and dissipated
        assert all(b <= a * (1 + 1e-9) for a, b in zip(energies, energies[1:], strict=False))
    finally:
        run.close()


def _control(max_steps):
    return RunControl(chunk_steps=500, settle_steps=1000, window_chunks=5, min_chunks=5,
                      sample_chunks=100, max_steps=max_steps, checkpoint_every=1000,
                      progress_every=0)


@pytest.mark.parametrize(("pillars", "rolling"), [(True, 0.0), (False, 0.1)])
def test_resume_from_restart_matches_uninterrupted_run(tiny_config, tmp_path, pillars,
                                                        rolling):
    # bare cell with rolling resistance: the case where LAMMPS restarted with no ghost atoms
    # (contacts across the periodic sides lost) until the pair style was declared again
    doc = {**tiny_config.to_dict(), "theta_deg": 30.0}
    if not pillars:
        doc["pillars_xy"] = []
    doc["contact"] = {**doc["contact"], "rolling_friction": rolling}
    cfg = DemConfig.from_dict(doc)
    full = DemRun(cfg, _control(4000), tmp_path / "full", progress=None)
    full.start()
    full.run()
    x_full = full.positions()
    full.close()
    first = DemRun(cfg, _control(2000), tmp_path / "cut", progress=None)
    first.start()
    first.run()
    x_half = first.positions()
    first.close()
    second = DemRun(cfg, _control(4000), tmp_path / "cut", progress=None)
    second.resume()
    assert second.steps == 2000
    assert second.lmp.extract_global("nghost") > 0  # contacts across the periodic sides
    res = second.run()
    x_cut = second.positions()
    second.close()
    assert res["steps"] == 4000
    assert len(second.history.step) == 6  # the chunk record continues across the restart
    assert np.abs(x_full - x_half).max() > 1e-2  # the grains did move in between
    assert np.abs(x_full - x_cut).max() < 1e-8


def test_momentum_budget_closes_on_a_small_cell(tiny_config, tmp_path):
    # θ = 10° lies below the angle of repose of these grains: the settled layer stays put,
    # a steady state in which the weight's down-slope part M g sin θ must be carried by the
    # base and the pillar (time-averaged over the sampling window).
    ctl = RunControl(chunk_steps=500, settle_steps=50_000, window_chunks=10, min_chunks=10,
                     sample_chunks=10, max_steps=70_000, checkpoint_every=0,
                     progress_every=0)
    run = DemRun(tiny_config, ctl, tmp_path, progress=None)
    run.start()
    res = run.run()
    run.close()
    assert res["n_pillars"] == 1 and res["F_pillar_N"] > 0  # the pillar takes a share
    assert abs(res["momentum_balance_rel_error"]) < 0.03
    # with the measured momentum rate, Newton's law of the layer closes much tighter
    assert abs(res["momentum_balance_rel_error_with_inertia"]) < 1e-3
    drive = res["driving_stress_Pa"]
    assert res["basal_shear_stress_Pa"] + res["forest_stress_Pa"] == pytest.approx(
        drive, rel=0.03)
    assert math.isfinite(res["h_over_d"]) and 2.0 < res["h_over_d"] < 4.0
