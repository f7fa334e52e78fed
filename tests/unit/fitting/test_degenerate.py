"""Degenerate data give a clear error or a warning in the result, never silent nonsense."""

import numpy as np
import pytest

from pillarflow import PAPER
from pillarflow.errors import ConvergenceError, DataFormatError, ParameterError
from pillarflow.fitting import (
    FlowData,
    StoppingData,
    fit_flow,
    fit_flow_sequence,
    fit_hstop,
    fit_hstop_alpha,
    fit_linear_law,
    fit_scaling,
    synthetic_flow,
    synthetic_stopping,
)


def test_too_few_points():
    d = StoppingData.from_columns({"chi_per_cm2": [0, 0, 0], "theta_deg": [24, 26, 28],
                                   "hstop_over_d": [10, 5, 3]})
    with pytest.raises(DataFormatError, match="3 stopping points for 3 free"):
        fit_hstop(d, n_boot=0)
    f = FlowData.from_columns({"chi_per_cm2": [0.5], "theta_deg": [29.5], "h_over_d": [8],
                               "Q_tilde": [5.0]})
    with pytest.raises(DataFormatError, match="need at least 3"):
        fit_flow(f, n_boot=0)


def test_one_density_only_for_alpha():
    d = synthetic_stopping(chi_per_cm2=(0.25,), seed=1)
    res = fit_hstop(d, n_boot=0)
    assert res.linear_law is None and res.global_alpha is None
    assert any("one pillar density" in w for w in res.warnings)
    assert res.to_dict()["alpha"] is None
    with pytest.raises(DataFormatError, match="two or more densities"):
        fit_hstop_alpha(d, n_boot=0)
    with pytest.raises(DataFormatError, match="two or more densities"):
        fit_linear_law([0.5, 0.5], [24.0, 24.5])


def test_all_points_arrested():
    # every slope below theta1 = 22.2°: no steady state for any I0
    f = FlowData.from_columns({"chi_per_cm2": np.zeros(5), "theta_deg": np.full(5, 21.0),
                               "h_over_d": np.arange(5.0, 10.0), "Q_tilde": np.ones(5)})
    with pytest.raises(ConvergenceError, match="all 5 points are predicted arrested"):
        fit_flow(f, free=("i0",), n_boot=0)


def test_parameter_at_bound_is_flagged():
    truth = PAPER.replace(beta=0.0, cd=0.0)
    data = synthetic_flow(truth, chi_per_cm2=(0.51,), seed=2, rel_noise=0.01)
    res = fit_flow(data, free=("beta",), params=PAPER.replace(cd=0.0), n_boot=0)
    # true beta = 0 sits on the lower bound: the fit reports it
    assert res["beta"].at_bound or res.value("beta") < 0.01
    if res["beta"].at_bound:
        assert any("at a bound" in w for w in res.warnings)


def test_nan_rejected():
    with pytest.raises(DataFormatError, match="finite"):
        FlowData.from_columns({"chi_per_cm2": [0, 0], "theta_deg": [29, np.nan],
                               "h_over_d": [8, 9], "Q_tilde": [5, 6]})


def test_arrested_points_excluded_with_warning():
    data = synthetic_flow(seed=4)
    cols = {k: np.r_[getattr(data, k), v] for k, v in
            (("chi_per_cm2", 1.0), ("theta_deg", 29.5), ("h_over_d", 16.0),
             ("Q_tilde", 1.0), ("Q_tilde_std", 0.04))}
    res = fit_flow_sequence(FlowData.from_columns(cols), n_boot=0)
    assert len(data) in res.excluded
    assert res.n_points == len(data)
    assert any("arrested" in w for w in res.warnings)


def test_bad_choices_list_valid_ones():
    data = synthetic_flow(seed=0)
    with pytest.raises(ParameterError, match="log, relative, absolute"):
        fit_flow(data, residuals="squared", n_boot=0)
    with pytest.raises(ParameterError, match="theta1_deg, theta2_deg, i0, beta, cd"):
        fit_flow(data, free=("gamma",), n_boot=0)
    with pytest.raises(ParameterError, match="n_boot"):
        fit_scaling(data, n_boot=5)
