"""``pillarflow fit``: JSON keys, exit status, plots and the no-overwrite rule."""

import csv
import json

import pytest

from pillarflow.cli import main
from pillarflow.fitting import synthetic_flow, synthetic_stopping


def _write(path, data, cols):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*cols, "n_repeats"])
        for row in zip(*(getattr(data, c) for c in cols), strict=True):
            w.writerow([*row, 3])
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("fit")
    stop = _write(d / "stop.csv", synthetic_stopping(seed=1),
                  ["chi_per_cm2", "theta_deg", "hstop_over_d", "hstop_std_over_d"])
    flow = _write(d / "flow.csv", synthetic_flow(seed=1),
                  ["chi_per_cm2", "theta_deg", "h_over_d", "Q_tilde", "Q_tilde_std"])
    return d, stop, flow


def _json(capsys, argv):
    assert main(argv) == 0
    out = capsys.readouterr().out
    return json.loads(out)


def test_fit_hstop_json(files, capsys):
    _, stop, _ = files
    doc = _json(capsys, ["fit", "hstop", str(stop), "--json", "--n-boot", "30"])
    for k in ("theta2_deg", "lambda", "theta1", "alpha", "alpha_std", "tan_theta1_0",
              "theta2_std_deg", "lambda_std"):
        assert k in doc
    assert {"chi_per_cm2", "theta1_deg", "theta1_std_deg"} <= set(doc["theta1"][0])
    assert 8 < doc["alpha"] < 12


def test_fit_flow_json(files, capsys):
    _, _, flow = files
    doc = _json(capsys, ["fit", "flow", str(flow), "--json", "--n-boot", "30"])
    for k in ("I0", "beta", "cd", "I0_std", "beta_std", "cd_std", "I0_ci95", "beta_ci95",
              "cd_ci95", "redchi2", "n_points", "corr_beta_cd"):
        assert k in doc, k
    assert len(doc["beta_ci95"]) == 2 and doc["beta_ci95"][0] <= doc["beta_ci95"][1]
    doc = _json(capsys, ["fit", "flow", str(flow), "--json", "--no-inertial", "--n-boot",
                         "0", "--i0", "0.35", "--theta1-deg", "22.2", "--theta2-deg", "36.6"])
    assert doc["cd"] == 0.0 and "cd_std" not in doc and "I0_std" not in doc
    assert doc["I0"] == 0.35 and "beta_std" in doc


def test_fit_scaling_json(files, capsys):
    _, _, flow = files
    doc = _json(capsys, ["fit", "scaling", str(flow), "--json", "--n-boot", "50"])
    assert {"b", "b_std", "b_ci95", "per_density"} <= set(doc)
    assert len(doc["per_density"]) == 4


def test_plot_and_no_overwrite(files, capsys):
    d, stop, flow = files
    png = d / "h.png"
    assert main(["fit", "hstop", str(stop), "--n-boot", "0", "--plot", str(png)]) == 0
    assert png.stat().st_size > 1000
    assert main(["fit", "hstop", str(stop), "--n-boot", "0", "--plot", str(png)]) == 2
    assert "--force" in capsys.readouterr().err
    png2 = d / "f.png"
    assert main(["fit", "flow", str(flow), "--n-boot", "0", "--plot", str(png2)]) == 0
    assert png2.stat().st_size > 1000


def test_bad_file_exit_2(files, capsys):
    d, _, _ = files
    bad = d / "bad.csv"
    bad.write_text("chi_per_cm2,theta_deg,hstop\n0,25,3\n")
    assert main(["fit", "hstop", str(bad), "--json"]) == 2
    err = capsys.readouterr()
    assert err.out == "" and "hstop_over_d" in err.err
