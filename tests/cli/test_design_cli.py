"""``pillarflow design`` gives χ_c in m⁻², cm⁻² and stems per hectare (text and JSON)."""

from __future__ import annotations

import json

import pytest

from pillarflow.cli import main

ARGS = ["design", "--theta-deg", "29.5", "--h-m", "1.0", "--pillar-diameter-m", "0.2",
        "--target-ratio", "0.667", "--no-inertial"]


def test_stems_per_hectare_json(capsys):
    assert main([*ARGS, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    # independent route: a square lattice of spacing Δ holds 10⁴/Δ² stems on a hectare
    assert doc["chi_c_stems_per_ha"] == pytest.approx(1e4 / doc["spacing_m"] ** 2, rel=1e-9)
    assert doc["chi_c_stems_per_ha"] == pytest.approx(doc["chi_c_per_cm2"] * 1e8, rel=1e-12)
    # the paper's forest (Sec. IV: h ~ 1 m, D ~ 0.2 m): about 0.1 m⁻², a tree every 3 m
    assert 800 < doc["chi_c_stems_per_ha"] < 1400


def test_stems_per_hectare_text(capsys):
    assert main(ARGS) == 0
    out = capsys.readouterr().out
    assert "m^-2" in out and "cm^-2" in out and "stems per hectare" in out
