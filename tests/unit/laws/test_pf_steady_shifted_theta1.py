"""Pouliquen–Forterre steady states where the forest shift makes tan θ1(χ) ≥ tan θ2.

With ``alpha_theta1`` > 0, tan θ1(χ) = tan θ1 + α χ D d exceeds tan θ2 in a dense enough
forest; μ(h, Fr) then *decreases* with Fr (from μ_stop(h) towards tan θ2). The balance is
written here from the paper's Eq. 6 (arXiv:2303.01617: ρ g h sin θ − τ_b − χ(β ρ g h² D cos θ
+ C_d ρ h D U²) = 0) with τ_b = μ(h, Fr) ρ g h cos θ of Pouliquen & Forterre (2002,
Eqs. 2.5–2.7, μ_start = μ_stop), and solved by brentq from rest upwards.
"""

import math

import pytest
from scipy.optimize import brentq

from pillarflow import predict

G = 9.81
LAW = {"theta1_deg": 20.0, "theta2_deg": 25.0, "lambda": 1.5, "grain_diameter_m": 1e-3,
       "beta_pf": 0.136, "alpha_theta1": 10.0}
BIG_D, BETA = 0.01, 1.5
CHI_M2 = 2000.0  # α χ D d = 0.2: tan θ1(χ) = 0.564 > tan θ2 = 0.466


def _balance_over_rho(theta, h, u, cd):
    t1 = math.tan(math.radians(LAW["theta1_deg"])) + (
        LAW["alpha_theta1"] * CHI_M2 * BIG_D * LAW["grain_diameter_m"])
    t2 = math.tan(math.radians(LAW["theta2_deg"]))
    ell = LAW["lambda"] * LAW["grain_diameter_m"]
    fr = u / math.sqrt(G * h * math.cos(theta))
    h_eff = h if fr <= LAW["beta_pf"] else LAW["beta_pf"] * h / fr
    mu = t1 + (t2 - t1) / (1.0 + h_eff / ell)
    return (G * h * math.sin(theta) - mu * G * h * math.cos(theta)
            - CHI_M2 * (BETA * G * h * h * BIG_D * math.cos(theta) + cd * h * BIG_D * u * u))


def _predict(theta_deg, h, cd):
    return predict(theta_deg, h_m=h, chi_per_cm2=CHI_M2 * 1e-4, friction="pouliquen_forterre",
                   friction_params=LAW, beta=BETA, cd=cd, pillar_diameter_m=BIG_D)


@pytest.mark.parametrize("theta_deg", [31.0, 35.0])  # tan θ − βχhD below / above tan θ1(χ)
def test_flowing_with_inertial_drag_is_the_root_reached_from_rest(theta_deg):
    th, h, cd = math.radians(theta_deg), 2e-3, 3.0
    assert _balance_over_rho(th, h, 1e-12, cd) > 0  # a layer at rest starts
    hi = 1.0
    while _balance_over_rho(th, h, hi, cd) > 0:
        hi *= 2.0
    ref = brentq(lambda u: _balance_over_rho(th, h, u, cd), 0.0, hi, xtol=1e-300,
                 rtol=1e-15)
    p = _predict(theta_deg, h, cd)
    assert str(p.state) == "steady"
    assert float(p.U_m_s) == pytest.approx(ref, rel=1e-12)


def test_without_inertial_drag_the_layer_accelerates():
    th, h = math.radians(31.0), 2e-3
    assert _balance_over_rho(th, h, 1e-12, 0.0) > 0
    assert _balance_over_rho(th, h, 1e6, 0.0) > 0  # μ falls towards tan θ2 < tan θ − βχhD
    p = _predict(31.0, h, 0.0)
    assert str(p.state) == "accelerating" and float(p.U_m_s) == math.inf


def test_held_where_the_driving_is_below_mu_stop():
    th, h = math.radians(28.0), 2e-3
    assert _balance_over_rho(th, h, 1e-12, 3.0) < 0
    p = _predict(28.0, h, 3.0)
    assert str(p.state) == "arrested" and float(p.U_m_s) == 0.0


def test_positive_a_with_a_falling_mu_is_not_cut_at_the_mu_i_bound():
    # tan θ − βχhD just above tan θ1(χ) > tan θ2: the root lies far above √(A/K), the
    # μ(I) cubic's bound (valid only for tan θ2 > tan θ1)
    th, h, cd = math.radians(32.2), 1e-3, 0.5
    assert _balance_over_rho(th, h, 1e-12, cd) > 0
    hi = 1.0
    while _balance_over_rho(th, h, hi, cd) > 0:
        hi *= 2.0
    ref = brentq(lambda u: _balance_over_rho(th, h, u, cd), 0.0, hi, xtol=1e-300,
                 rtol=1e-15)
    p = _predict(32.2, h, cd)
    assert str(p.state) == "steady"
    assert float(p.U_m_s) == pytest.approx(ref, rel=1e-12)
