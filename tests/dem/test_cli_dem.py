"""``pillarflow dem`` on the command line."""

import json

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
