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


# --- a posterior fit is used with the parameters it was fitted with (issue 22) -----------

NONINERTIAL = {"kind": "flow", "I0": 0.4, "I0_std": 0.01, "beta": 2.0, "beta_std": 0.02,
               "cd": 0.0, "theta1_deg": 21.0, "theta2_deg": 34.0,
               "free": ["I0", "beta"], "fixed": ["theta1_deg", "theta2_deg", "cd"],
               "param_names": ["I0", "beta"], "values": [0.4, 2.0],
               "covariance": [[1e-4, 0.0], [0.0, 4e-4]]}
POST_ARGS = ["design", "--theta-deg", "29.5", "--h-m", "1.0", "--pillar-diameter-m", "0.2",
             "--target-ratio", "0.667", "--draws", "200", "--json"]


def _fits(tmp_path, **fits):
    p = tmp_path / "fits.json"
    p.write_text(json.dumps(fits))
    return str(p)


def test_posterior_fit_uses_its_fixed_cd_not_the_default(tmp_path, capsys):
    path = _fits(tmp_path, flow_noninertial=NONINERTIAL)
    assert main([*POST_ARGS, "--posterior", path, "--posterior-fit", "flow_noninertial"]) == 0
    got = json.loads(capsys.readouterr().out)["chi_c_point_m2"]
    # independent route: the same point with the fit's parameters given as flags
    assert main(["design", "--theta-deg", "29.5", "--h-m", "1.0", "--pillar-diameter-m",
                 "0.2", "--target-ratio", "0.667", "--i0", "0.4", "--beta", "2.0", "--cd",
                 "0", "--theta1-deg", "21", "--theta2-deg", "34", "--json"]) == 0
    want = json.loads(capsys.readouterr().out)["chi_c_m2"]
    assert got == pytest.approx(want, rel=1e-12)
    # and not the default C_d = 3 mixed in (the bug: a forest ~40 % too sparse)
    assert main(["design", "--theta-deg", "29.5", "--h-m", "1.0", "--pillar-diameter-m",
                 "0.2", "--target-ratio", "0.667", "--i0", "0.4", "--beta", "2.0",
                 "--theta1-deg", "21", "--theta2-deg", "34", "--json"]) == 0
    mixed = json.loads(capsys.readouterr().out)["chi_c_m2"]
    assert abs(mixed - want) > 0.05 * want


def test_posterior_fixed_parameter_given_as_flag_is_refused(tmp_path, capsys):
    path = _fits(tmp_path, flow_noninertial=NONINERTIAL)
    assert main([*POST_ARGS, "--posterior", path, "--cd", "3"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--cd" in err[0] and "fixed" in err[0]


def test_failed_inertial_fit_is_not_silently_replaced(tmp_path, capsys):
    path = _fits(tmp_path, flow_noninertial=NONINERTIAL,
                 flow_inertial={"kind": "flow", "free": [], "param_names": []})
    assert main([*POST_ARGS, "--posterior", path]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "flow_inertial" in err[0] and "--posterior-fit" in err[0]


@pytest.mark.parametrize("fit", [
    {**NONINERTIAL, "correlation": [1, 2], "covariance": None},
    {**NONINERTIAL, "correlation": None, "covariance": None},
    {**NONINERTIAL, "values": ["0.4", 2.0]},
    {**NONINERTIAL, "param_names": [1, 2]},
    {**NONINERTIAL, "param_names": ["", "beta"]},
    {**NONINERTIAL, "covariance": [[float("nan"), 0], [0, 1]]},
    {**NONINERTIAL, "covariance": [[1e300, 0], [0, 1]]},
    {**NONINERTIAL, "joint": {"param_names": ["I0", 3], "covariance": [[1]]}},
    {**NONINERTIAL, "joint": {"param_names": ["I0", "beta"], "values": ["x"],
                              "covariance": [[1, 0], [0, 1]]}},
])
def test_malformed_posteriors_are_one_line(tmp_path, capsys, fit):
    p = tmp_path / "fits.json"
    p.write_text(json.dumps({"flow_noninertial": fit}).replace("NaN", "NaN"))
    assert main([*POST_ARGS, "--posterior", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("pillarflow design: error:"), err


def test_deeply_nested_posterior_is_one_line(tmp_path, capsys):
    p = tmp_path / "deep.json"
    p.write_text("[" * 100000 + "]" * 100000)
    assert main([*POST_ARGS, "--posterior", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nested" in err[0]


def test_posterior_fifo_is_refused(tmp_path, capsys):
    import os

    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    assert main([*POST_ARGS, "--posterior", str(fifo)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "FIFO" in err[0]


def test_too_many_draws_refused_up_front(tmp_path, capsys):
    path = _fits(tmp_path, flow_noninertial=NONINERTIAL)
    args = [a if a != "200" else "10000000" for a in POST_ARGS]
    assert main([*args, "--posterior", path]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "draws" in err[0]
