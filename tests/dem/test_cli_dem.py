"""``pillarflow dem`` on the command line."""

import json
import math
from pathlib import Path

import pytest

from pillarflow.cli import main

KEYS = ("Q_tilde", "U_m_s", "h_over_d", "Fr", "phi", "F_pillar_N",
        "momentum_balance_rel_error", "steady", "steps", "wall_s")


def test_dem_run_json(tmp_path, capsys, needs_lammps):
    out = tmp_path / "run"
    argv = ["dem", "run", "--theta-deg", "28", "--h-over-d", "2", "--chi-per-cm2", "0",
            "--bare-cell-d", "6", "--max-steps", "4000", "--out", str(out), "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)  # one JSON document, nothing else
    assert all(k in doc for k in KEYS)
    assert doc["steps"] == 4000 and doc["F_pillar_N"] is None
    assert (out / "result.json").exists() and (out / "in.lmp").exists()
    # the run directory is not overwritten without --resume/--force
    assert main(argv) == 2
    assert "--resume" in capsys.readouterr().err


def test_dem_bad_arrangement(capsys):
    argv = ["dem", "run", "--theta-deg", "28", "--h-over-d", "2", "--chi-per-cm2", "1",
            "--arrangement", "hex", "--out", "unused"]
    assert main(argv) == 2
    assert "lattice, random" in capsys.readouterr().err


def test_missing_lammps_gives_install_hint(monkeypatch):
    import importlib.util

    from pillarflow.dem import _lammps_loader
    from pillarflow.errors import PillarflowError

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "lammps" else real(name, *a))
    with pytest.raises(PillarflowError, match=r"pip install pillarflow\[dem\]"):
        _lammps_loader.lammps_module()


def test_calibrate_plan(capsys):
    assert main(["dem", "calibrate", "--plan", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["estimated_total_wall_s"] > 0 and len(doc["runs"]) >= 4


def _synthetic_result(theta_deg, fr, n_pillars):
    """A result document as ``dem run`` writes it, with the paper's drag law built in."""
    z = [0.25 + 0.5 * k for k in range(24)]
    return {"theta_deg": theta_deg, "chi_per_cm2": 1.0 if n_pillars else 0.0,
            "n_pillars": n_pillars, "steady": True, "h_over_d": 10.0, "phi": 0.58,
            "U_reduced": fr * math.sqrt(10.0 * math.cos(math.radians(theta_deg))),
            "U_m_s": 0.1, "Fr": fr, "F_pillar_normalised": 1.5 + 3.0 * fr**2 if n_pillars
            else None, "u_surface_over_U": 1.66, "momentum_balance_rel_error": 0.01,
            "basal_shear_stress_Pa": 1.0, "driving_stress_Pa": 1.0,
            "profile_z_over_d": z, "profile_phi": [0.58] * 24,
            "profile_vx_over_sqrt_gd": [min(zz, 10.0) / 10.0 for zz in z]}


def test_calibrate_fits_runs_and_writes_figures_once(tmp_path, capsys):
    dirs = []
    for k, (th, fr) in enumerate([(30.0, 0.2), (33.0, 0.4), (36.0, 0.6)]):
        d = tmp_path / f"run{k}"
        d.mkdir()
        (d / "result.json").write_text(json.dumps(_synthetic_result(th, fr, 1)))
        dirs.append(str(d))
    figs = tmp_path / "figs"
    argv = ["dem", "calibrate", "--runs", *dirs, "--figure-dir", str(figs), "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["drag"]["beta"] == pytest.approx(1.5, abs=1e-6)
    assert doc["drag"]["cd"] == pytest.approx(3.0, abs=1e-6)
    assert doc["mu_of_I"] is None  # no bare runs
    assert sorted(Path(p).name for p in doc["figures"]) == ["drag.png", "profiles.png"]
    assert all(Path(p).stat().st_size > 1000 for p in doc["figures"])
    assert main(argv) == 2  # the figures exist: not overwritten without --force
    assert "exists" in capsys.readouterr().err


def test_calibrate_leaves_unsteady_runs_out_unless_asked(tmp_path, capsys):
    dirs = []
    for k, (th, fr, steady) in enumerate([(30.0, 0.2, True), (33.0, 0.4, False),
                                          (36.0, 0.6, False)]):
        d = tmp_path / f"run{k}"
        d.mkdir()
        (d / "result.json").write_text(json.dumps({**_synthetic_result(th, fr, 1),
                                                   "steady": steady}))
        dirs.append(str(d))
    assert main(["dem", "calibrate", "--runs", *dirs, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["drag"] is None  # one steady run only
    assert main(["dem", "calibrate", "--runs", *dirs, "--include-unsteady", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["drag"]["n_runs"] == 3 and doc["include_unsteady"] is True


def test_calibrate_table_takes_null_values(tmp_path, capsys):
    # a bare run has no pillar force: null in JSON written by other tools
    path = tmp_path / "bare.json"
    path.write_text(json.dumps(_synthetic_result(27.0, 0.5, 0)))
    assert main(["dem", "calibrate", "--runs", str(path)]) == 0
    out = capsys.readouterr().out
    assert "bare.json" in out and "nan" in out and "bare θ = 27°" in out
