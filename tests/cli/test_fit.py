"""``pillarflow fit``: JSON keys, exit status, plots and the no-overwrite rule."""

import csv
import json

import numpy as np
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


def test_fit_flow_json_carries_the_full_covariance(files, capsys):
    """Issue 11: names, values, std and the covariance in param_names order, so a
    posterior N(values, covariance) can be drawn (pillarflow ensemble --posterior)."""
    _, stop, flow = files
    doc = _json(capsys, ["fit", "flow", str(flow), "--json", "--n-boot", "0",
                         "--stopping", str(stop)])
    names = doc["param_names"]
    assert names == ["I0", "beta", "cd"]
    cov = np.array(doc["covariance"], dtype=float)
    assert cov.shape == (3, 3) and np.allclose(cov, cov.T)
    assert np.all(np.linalg.eigvalsh(cov) > 0)
    for i, n in enumerate(names):
        assert doc["values"][i] == doc[n]
        assert np.sqrt(cov[i, i]) == pytest.approx(doc[f"{n}_std"], rel=1e-12)
        assert doc["std"][i] == doc[f"{n}_std"]
    # the theta1/theta2 uncertainty of the stopping fit is in it (and said to be)
    assert doc["angles"]["source"] == "stopping fit"
    assert doc["angles"]["theta2_std_deg"] > 0
    assert doc["joint"]["param_names"] == ["theta1_deg", "theta2_deg", *names]
    assert not any("held fixed without an uncertainty" in w for w in doc["warnings"])
    hstop = _json(capsys, ["fit", "hstop", str(stop), "--json", "--n-boot", "0"])
    p = len(hstop["param_names"])
    assert p == 6 and np.array(hstop["covariance"]).shape == (p, p)
    for sub in ("per_density", "linear_law", "global_alpha"):
        d = hstop[sub]
        assert np.array(d["covariance"]).shape == (len(d["param_names"]),) * 2


def test_cli_and_api_give_the_same_estimate_and_error(files, capsys):
    """One treatment: the CLI's --stopping route is the API's angles=fit_hstop(...)."""
    from pillarflow import fitting as pf
    _, stop, flow = files
    doc = _json(capsys, ["fit", "flow", str(flow), "--json", "--n-boot", "20", "--seed", "3",
                         "--stopping", str(stop)])
    sf = pf.fit_hstop(pf.read_stopping_csv(stop), n_boot=20, seed=3)
    res = pf.fit_flow_sequence(pf.read_flow_csv(flow), params=sf.params, angles=sf,
                               n_boot=20, seed=3)
    for n in ("I0", "beta", "cd"):
        assert doc[n] == res.value(n)
        assert doc[f"{n}_std"] == res[n].std
        assert doc[f"{n}_ci95"] == list(res[n].ci95)


@pytest.mark.parametrize("power, state", [(1, "rescaled"), (2, "refused")])
def test_fit_flow_warns_and_refuses_inconsistent_weights(tmp_path, capsys, power, state):
    """Issue 11: Q_tilde_std far below the scatter gave redchi2 = 5.6e7 and beta ± 3e-5 with
    warnings = []. Issue 20: σ ∝ Q̃ (the shape of the true 4 % noise) but 10⁵ times too small
    is kept as relative weights with the covariance scaled by the reduced χ² ("rescaled");
    σ ∝ Q̃² (wrong relative sizes, caught by the Breusch-Pagan test on the weighted
    residuals) is refused. Both say so in warnings, and σ matches the bootstrap spread."""
    data = synthetic_flow(seed=2)
    path = tmp_path / "flow.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["chi_per_cm2", "theta_deg", "h_over_d", "Q_tilde", "Q_tilde_std"])
        for row in zip(data.chi_per_cm2, data.theta_deg, data.h_over_d, data.Q_tilde,
                       strict=True):
            w.writerow([*row, 1e-5 * row[3] ** power])
    doc = _json(capsys, ["fit", "flow", str(path), "--json", "--n-boot", "100",
                         "--theta1-std-deg", "0.1", "--theta2-std-deg", "0.5"])
    assert doc["weights"] == state
    assert doc["weighted"] is (state == "rescaled")
    assert any(("refused" if state == "refused" else "off in scale") in w
               for w in doc["warnings"])
    # per stage: the χ = 0 stage (I0, 18 points) may keep its weights rescaled
    assert ("hc3" in doc["covariance_method"]) is (state == "refused")
    assert doc["diagnostics"]["weights_scale_p"] < 1e-3
    # refused: the unweighted fit's reduced chi2; rescaled: the weighted one (the scale)
    red = doc["stages"]["drag"]["redchi2"]
    assert red < 10 if state == "refused" else red > 1e6
    lo, hi = doc["beta_ci95"]
    assert lo < doc["beta"] < hi
    # the interval and ±1.96 σ agree (same error sources) to within 35 %
    assert (hi - lo) / (2 * 1.96 * doc["beta_std"]) == pytest.approx(1.0, abs=0.35)
    sc = _json(capsys, ["fit", "scaling", str(path), "--json", "--n-boot", "100"])
    assert sc["weights"] in ("refused", "rescaled")
    assert any("refused" in w or "off in scale" in w for w in sc["warnings"])


def test_fit_flow_stopping_conflicts_with_angle_flags(files, capsys):
    _, stop, flow = files
    assert main(["fit", "flow", str(flow), "--stopping", str(stop), "--theta2-deg",
                 "36"]) == 2
    err = capsys.readouterr().err
    assert "--stopping" in err and "--theta2-deg" in err and "Traceback" not in err


def test_fit_scaling_survives_a_density_with_one_point(tmp_path, capsys):
    """A density with a single usable point gets no slope, and the command still runs."""
    data = synthetic_flow(seed=3)
    path = tmp_path / "flow.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["chi_per_cm2", "theta_deg", "h_over_d", "Q_tilde"])
        for row in zip(data.chi_per_cm2, data.theta_deg, data.h_over_d, data.Q_tilde,
                       strict=True):
            w.writerow(row)
        w.writerow([0.75, 31.0, 10.0, 5.0])
    doc = _json(capsys, ["fit", "scaling", str(path), "--json", "--n-boot", "0"])
    lone = [d for d in doc["per_density"] if d["chi_per_cm2"] == 0.75]
    assert lone and lone[0]["b"] is None
    assert any("0.75" in w for w in doc["warnings"])


def test_fit_json_and_text_carry_the_residual_diagnosis(tmp_path, capsys):
    """Issue 20: every fit says which covariance it used and what the residuals showed;
    a 2-density table gives the linear law no σ (JSON null), with a warning, and never
    claims its weights were used."""
    data = synthetic_stopping(chi_per_cm2=(0.0, 1.0), n_per_density=6, noise_over_d=0.0,
                              rel_noise=0.03, with_std=False, seed=5)
    stop = _write(tmp_path / "tiny.csv", data, ["chi_per_cm2", "theta_deg", "hstop_over_d"])
    doc = _json(capsys, ["fit", "hstop", str(stop), "--json", "--n-boot", "20"])
    keys = {"breusch_pagan_p", "reduced_chi2", "weights_scale_p", "max_cooks_distance",
            "max_leverage", "loo_max_shift_sigma"}
    for sub in ("per_density", "linear_law", "global_alpha"):
        assert keys <= set(doc[sub]["diagnostics"]), sub
    assert doc["covariance_method"] == "hc3"
    law = doc["linear_law"]
    assert law["std"] == [None, None] and law["alpha_std"] is None
    assert law["weights"] != "used" and law["covariance_method"] == "none"
    assert any("0 degrees of freedom" in w for w in doc["warnings"])
    assert main(["fit", "hstop", str(stop), "--n-boot", "0"]) == 0
    text = capsys.readouterr().out
    assert "errors: hc3 covariance; Breusch-Pagan p = " in text
    assert "max Cook's D = " in text


def test_fit_flow_and_scaling_json_carry_the_residual_diagnosis(files, capsys):
    _, _, flow = files
    doc = _json(capsys, ["fit", "flow", str(flow), "--json", "--n-boot", "0"])
    assert doc["covariance_method"] in ("weighted", "rescaled", "hc3", "weighted+hc3",
                                        "hc3+weighted")
    d = doc["diagnostics"]
    assert {"i0", "drag"} == set(d["stages"])
    assert set(d["loo_max_shift_sigma"]) == {"I0", "beta", "cd"}
    assert 0 <= d["breusch_pagan_p"] <= 1 and d["max_cooks_distance"] >= 0
    sc = _json(capsys, ["fit", "scaling", str(flow), "--json", "--n-boot", "0"])
    assert "breusch_pagan_p" in sc["diagnostics"]
    assert all("covariance_method" in p for p in sc["per_density"] if p["b"] is not None)


@pytest.mark.parametrize("kind", ["hstop", "flow", "scaling"])
def test_a_bootstrap_that_would_run_for_hours_is_refused_up_front(files, capsys, kind):
    """Issue #22: ``fit flow --n-boot 100000`` ran ~2.2 h (0.08 s a refit) with no progress;
    above the stated bound it is refused in one line naming the range, before any fit."""
    _, stop, flow = files
    table = stop if kind == "hstop" else flow
    assert main(["fit", kind, str(table), "--n-boot", "100000"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "n_boot = 100000" in err[0] and "20000" in err[0], err
