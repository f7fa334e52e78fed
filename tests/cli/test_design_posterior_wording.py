"""``design --posterior --confidence``: every number says what it is (issue 21).

A user read "chi_c = 1370 ... with 95% confidence (95% interval 1367-1374 from 1000 draws;
best-fit 1326)" as a confidence interval of chi_c that excludes its own best fit; the
interval was the Monte-Carlo error of the 95th percentile.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from pillarflow.cli import main


def _fits(tmp_path: Path) -> Path:
    p = tmp_path / "fits.json"
    p.write_text(json.dumps({"flow_inertial": {
        "kind": "flow", "I0": 0.35, "I0_std": 0.007, "beta": 1.5, "beta_std": 0.05,
        "cd": 2.8, "cd_std": 0.3, "free": ["I0", "beta", "cd"],
        "correlation": {"names": ["I0", "beta", "cd"],
                        "matrix": [[1, 0.76, 0.58], [0.76, 1, 0.04], [0.58, 0.04, 1]]}}}))
    return p


def test_four_numbers_four_names(tmp_path, capsys):
    from pillarflow.ensemble.design import critical_density_samples
    from pillarflow.ensemble.posterior import load_posterior

    fits = _fits(tmp_path)
    base = ["design", "--theta-deg", "29.5", "--h-over-d", "10", "--target-ratio", "0.667",
            "--posterior", str(fits), "--draws", "400", "--seed", "3", "--confidence", "0.95"]
    assert main([*base, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    q = doc["chi_c_quantile_per_m2"]
    mc = doc["chi_c_quantile_mc_interval_per_m2"]
    best = doc["chi_c_best_fit_per_m2"]
    central = doc["chi_c_central_interval_per_m2"]
    assert q == doc["chi_c_m2"] and doc["chi_c_quantile_per_cm2"] == pytest.approx(q * 1e-4)
    assert doc["chi_c_best_fit_per_cm2"] == pytest.approx(best * 1e-4)
    # the same draws, by another route: numpy's inverted-CDF quantiles of the samples
    post = load_posterior(fits, None)
    chi, _ = critical_density_samples(math.radians(29.5), 10 * 450e-6, 0.667, post,
                                      n_draws=400, seed=3)
    assert q == pytest.approx(np.quantile(chi, 0.95, method="inverted_cdf"), rel=1e-12)
    assert central == pytest.approx(np.quantile(chi, [0.025, 0.975], method="inverted_cdf"),
                                    rel=1e-12)
    # what each one is: the MC interval holds the quantile and is much narrower than the
    # spread of chi_c; the central interval of chi_c holds its best fit and the 95 % quantile
    assert mc[0] <= q <= mc[1]
    assert central[0] < best < central[1] and central[0] < q <= central[1]
    assert mc[1] - mc[0] < 0.5 * (central[1] - central[0])
    assert doc["chi_c_quantile_mc_interval_level"] == 0.95
    assert doc["chi_c_central_interval_level"] == 0.95
    # the text: one line per number, each naming what it is
    assert main(base) == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    assert lines[0].startswith("chi_c = ") and "with 95% confidence" in lines[0]
    assert "95% quantile of chi_c over 400 posterior draws" in lines[1]
    assert "Monte-Carlo interval" in lines[2] and f"{mc[0]:.4g}-{mc[1]:.4g}" in lines[2]
    assert "best-fit" in lines[3] and f"{best:.4g}" in lines[3]
    assert "central 95% interval of chi_c" in lines[4]
    assert f"{central[0]:.4g}-{central[1]:.4g}" in lines[4]
    assert "95% interval" not in lines[0]
