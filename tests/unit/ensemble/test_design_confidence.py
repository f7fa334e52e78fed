"""Design with the fit's posterior: the density reaching a target with a confidence."""

import math

import numpy as np
import pytest
from scipy import stats

from pillarflow.ensemble.design import design_with_confidence
from pillarflow.ensemble.distributions import Posterior
from pillarflow.errors import ParameterError
from pillarflow.params import PAPER, apply_overrides
from pillarflow.steady import flux_ratio

THETA = math.radians(29.5)
H = 10 * 450e-6


def test_closed_form_with_an_uncertain_beta():
    # C_d = 0: chi_c = s / (beta h D) with s = A0 B0 (1 - r)/(B0 + r A0) (paper's Eq. 7),
    # decreasing in beta, so its c-quantile is s / (h D beta_(1-c)), beta_(1-c) the normal
    # quantile of the posterior
    mu, sd, r, c = 1.5, 0.1, 2 / 3, 0.95
    post = Posterior(("beta",), [mu], [[sd**2]])
    res = design_with_confidence(THETA, H, r, post, confidence=c, params=PAPER,
                                 inertial=False, n_draws=4000, seed=1)
    a0 = math.tan(THETA) - PAPER.friction.mu1
    b0 = PAPER.friction.mu2 - math.tan(THETA)
    s = a0 * b0 * (1 - r) / (b0 + r * a0)
    beta_q = mu + sd * stats.norm.ppf(1 - c)
    exact = s / (H * PAPER.drag.pillar_diameter_m * beta_q)
    assert res.chi_m2 == pytest.approx(exact, rel=0.015)
    assert res.chi_ci95_m2[0] <= exact * 1.005 and exact * 0.995 <= res.chi_ci95_m2[1]
    assert res.chi_point_m2 == pytest.approx(s / (H * PAPER.drag.pillar_diameter_m * mu),
                                             rel=1e-9)
    assert res.chi_m2 > res.chi_point_m2


def test_inertial_density_reaches_the_target_in_the_stated_share_of_draws():
    cov = np.array([[0.007**2, 0.76 * 0.007 * 0.05], [0.76 * 0.007 * 0.05, 0.05**2]])
    post = Posterior(("i0", "beta"), [0.35, 1.5], cov)
    r, c, n = 2 / 3, 0.9, 600
    res = design_with_confidence(THETA, H, r, post, confidence=c, n_draws=n, seed=4)
    # another route: the flux ratio of each draw at that density, from the steady model
    draws = post.draw(n, 4)
    ratios = np.array([float(flux_ratio(THETA, H, res.chi_m2,
                                        params=apply_overrides(PAPER, {"i0": d[0],
                                                                       "beta": d[1]})))
                       for d in draws])
    share = np.mean(ratios <= r * (1 + 1e-9))
    assert c <= share <= c + 2.0 / n


def test_bad_confidence_refused():
    post = Posterior(("beta",), [1.5], [[0.01]])
    for bad in (0.0, 1.0, 1.5, math.nan):
        with pytest.raises(ParameterError, match="confidence"):
            design_with_confidence(THETA, H, 0.5, post, confidence=bad)
