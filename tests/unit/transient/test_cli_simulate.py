"""The ``pillarflow simulate lab`` command."""

import json

import pytest

from pillarflow.cli import main

ARGS = ["simulate", "lab", "--theta-deg", "29.5", "--chi-per-cm2", "0.25", "--gate-mm", "5.5",
        "--reservoir-kg", "1.0", "--nx", "40", "--t-end-s", "4"]


def test_json_keys_and_outputs(tmp_path, capsys):
    out = tmp_path / "run.nc"
    csv = tmp_path / "m.csv"
    assert main([*ARGS, "--json", "--out", str(out), "--scale-csv", str(csv)]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("Q_plateau_kg_s", "Q_tilde", "h_center_over_d", "Fr",
                "mass_balance_rel_error", "wall_s", "cell_updates_per_s"):
        assert key in doc
    assert doc["mass_balance_rel_error"] < 1e-10
    import xarray as xr

    with xr.open_dataset(out, engine="h5netcdf") as ds:
        assert float(ds["budget_error_kg"].max()) < 1e-10
    text = csv.read_text()
    assert "time_s,mass_kg" in text and "source = virtual lab" in text
    # refuses to overwrite without --force
    assert main([*ARGS, "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err


def test_bad_friction_exits_2(capsys):
    assert main([*ARGS, "--friction", "glue"]) == 2
    err = capsys.readouterr().err
    assert "mu_i" in err and "voellmy" in err


@pytest.mark.parametrize("law", ["coulomb", "voellmy"])
def test_other_laws_run(law, capsys):
    assert main([*ARGS, "--friction", law, "--json", "--dims", "2", "--nx", "20"]) == 0
    assert json.loads(capsys.readouterr().out)["mass_balance_rel_error"] < 1e-10
