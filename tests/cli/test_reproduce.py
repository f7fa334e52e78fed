"""`pillarflow reproduce --quick`: the paper's study end to end on the virtual lab.

The virtual lab's truth is the paper's published parameter set, so every recovered
parameter must lie within its stated uncertainty of that truth, and every figure and table
of the report must be written.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from pillarflow.cli import main

FIGURES = ("fig2_hstop", "fig3a_scale_records", "fig4_slope_series", "fig5_scaling",
           "fig6_flow_rates", "fig7_froude")
TABLES = ("stopping", "flow", "runs", "parameters")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory) -> tuple[dict, Path]:
    out = tmp_path_factory.mktemp("reproduce") / "out"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["reproduce", "--quick", "--out", str(out), "--json"]) == 0
    return json.loads(buf.getvalue()), out


def test_every_parameter_recovered_within_its_uncertainty(quick_run):
    doc, _ = quick_run
    names = [r["name"] for r in doc["parameter_table"]]
    for wanted in ("theta2_deg", "lambda", "alpha", "I0 (inertial fit)", "beta (inertial fit)",
                   "cd (inertial fit)"):
        assert wanted in names
    assert sum(n.startswith("theta1_deg") for n in names) == 4
    checked = 0
    for row in doc["parameter_table"]:
        if row["truth"] is None:
            continue
        assert row["recovered"] is not None and row["std"] is not None, row
        assert row["std"] > 0
        z = (row["recovered"] - row["truth"]) / row["std"]
        assert abs(z) <= 2.0, (row["name"], row["recovered"], row["std"], row["truth"])
        checked += 1
    assert checked >= 11


def test_every_figure_and_table_written(quick_run):
    doc, out = quick_run
    for name in FIGURES:
        path = out / "figures" / f"{name}.png"
        assert path.exists() and path.stat().st_size > 10_000, name
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for name in TABLES:
        path = out / f"{name}.csv"
        assert path.exists() and len(path.read_text().splitlines()) > 2, name
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(FIGURES)
    assert "virtual" in html.lower()
    assert Path(doc["paths"]["report"]) == out / "report.html"


def test_flow_table_is_what_the_fits_read(quick_run):
    _, out = quick_run
    header = (out / "flow.csv").read_text().splitlines()[0].split(",")
    for col in ("chi_per_cm2", "theta_deg", "h_over_d", "Q_tilde", "Q_tilde_std", "n_repeats"):
        assert col in header


def test_refuses_foreign_non_empty_directory(tmp_path, capsys):
    (tmp_path / "mine.txt").write_text("user data")
    assert main(["reproduce", "--quick", "--out", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (tmp_path / "mine.txt").read_text() == "user data"


def test_second_call_resumes_from_cache(quick_run, capsys):
    _, out = quick_run
    assert main(["reproduce", "--quick", "--out", str(out), "--json", "--n-boot", "20"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["resumed"] is True and doc["n_simulated"] == 0
    assert math.isfinite(doc["wall_s"])


def test_report_fits_are_the_cli_fits_on_the_same_tables(quick_run, capsys):
    """One treatment of uncertainty (issue 11): `fit flow|scaling|hstop` on the flow.csv and
    stopping.csv that reproduce wrote, with its --n-boot and --seed, print the numbers of
    its fits.json to the last digit (values, σ, intervals, covariance, weights state)."""
    _, out = quick_run
    fits = json.loads((out / "fits.json").read_text())
    n_boot, seed = fits["flow_inertial"]["n_boot"], fits["flow_inertial"]["seed"]
    flow, stop = str(out / "flow.csv"), str(out / "stopping.csv")
    common = ["--n-boot", str(n_boot), "--seed", str(seed), "--json"]
    for key, argv in (("flow_inertial", ["fit", "flow", flow, "--stopping", stop]),
                      ("flow_noninertial", ["fit", "flow", flow, "--stopping", stop,
                                            "--no-inertial"]),
                      ("scaling", ["fit", "scaling", flow, "--stopping", stop]),
                      ("hstop", ["fit", "hstop", stop])):
        capsys.readouterr()
        assert main(argv + common) == 0
        cli = json.loads(capsys.readouterr().out)
        ref = fits[key]
        for k in ("param_names", "values", "std", "ci95", "covariance", "weights"):
            assert cli[k] == ref[k], (key, k, cli[k], ref[k])
