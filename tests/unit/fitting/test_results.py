"""Results are frozen, print a table, convert to JSON and feed predict."""

import dataclasses
import json

import numpy as np
import pytest

from pillarflow import predict
from pillarflow.fitting import fit_flow_sequence, fit_hstop


def test_flow_result_roundtrip(flow_data):
    res = fit_flow_sequence(flow_data, n_boot=40, seed=7)
    text = str(res)
    for name in ("I0", "beta", "cd", "reduced chi2", "95% CI"):
        assert name in text
    doc = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    for k in ("I0", "beta", "cd", "I0_std", "beta_ci95", "cd_ci95", "redchi2", "n_points",
              "corr_beta_cd"):
        assert k in doc
    assert doc["params"]["beta"] == pytest.approx(res.value("beta"))
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.kind = "other"
    p = predict(29.5, 8.0, 0.51, params=res.params)
    q_direct = predict(29.5, 8.0, 0.51, beta=res.value("beta"), cd=res.value("cd"),
                       i0=res.value("I0"))
    assert float(p.Q_tilde) == pytest.approx(float(q_direct.Q_tilde), rel=1e-12)
    # same seed, same intervals
    again = fit_flow_sequence(flow_data, n_boot=40, seed=7)
    assert again["beta"].ci95 == res["beta"].ci95


def test_hstop_result_dict(stopping_data):
    res = fit_hstop(stopping_data, n_boot=0)
    doc = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert {"theta2_deg", "lambda", "theta1", "alpha", "alpha_std", "tan_theta1_0"} <= set(doc)
    assert [t["chi_per_cm2"] for t in doc["theta1"]] == [0.0, 0.25, 0.51, 1.0]
    assert all(np.isfinite(t["theta1_std_deg"]) for t in doc["theta1"])
    assert "theta2_deg" in str(res)
    assert res.params.stopping.lambda_ == pytest.approx(doc["lambda"])
