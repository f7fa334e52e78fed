"""Steady uniform states of every registered law against independent routes."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from pillarflow import PAPER, predict, solve_steady
from pillarflow.laws import law_names, make_law
from pillarflow.steady import STATE_NAMES

G = PAPER.setup.g_m_s2
D = PAPER.drag.pillar_diameter_m
BETA, CD = PAPER.drag.beta, PAPER.drag.cd


def _balance(law, theta, h, chi):
    """tan θ − μ(h, U) − βχhD − C_d χ D U²/(g cos θ), with the law's physics function."""
    def f(u):
        mu = float(law.mu(np.array(h), np.array(u), theta_rad=theta, g_m_s2=G,
                          chi_d=np.array(chi * D)))
        return (math.tan(theta) - mu - BETA * chi * h * D
                - CD * chi * D * u * u / (G * math.cos(theta)))
    return f


def _brentq_state(f):
    if f(0.0) <= 0:
        return 0.0, "arrested"
    hi = 1e-3
    while f(hi) > 0:
        hi *= 2.0
        if hi > 1e9:
            return math.inf, "accelerating"
    return brentq(f, 0.0, hi, xtol=1e-300, rtol=1e-15, maxiter=500), "steady"


POINTS = [(th, h, chi) for th in (24.0, 27.0, 31.0, 35.0) for h in (1.5e-3, 4.5e-3, 2e-2)
          for chi in (0.0, 2000.0, 8000.0)]


@pytest.mark.parametrize("name", law_names())
def test_steady_speed_is_the_root_of_the_balance(name):
    law = make_law(name)
    th = np.radians([p[0] for p in POINTS])
    h = np.array([p[1] for p in POINTS])
    chi = np.array([p[2] for p in POINTS])
    sol = solve_steady(th, h, chi, law=law)
    for i in range(len(POINTS)):
        ref, state = _brentq_state(_balance(law, th[i], h[i], chi[i]))
        assert str(sol.state[i]) == state, (name, POINTS[i])
        if state == "steady":
            assert sol.U_m_s[i] == pytest.approx(ref, rel=1e-10), (name, POINTS[i])
        else:
            assert sol.U_m_s[i] == ref
    steady = sol.state_code == 0
    assert np.all(np.abs(sol.residual()[steady]) < 1e-12)


def test_mu_i_law_route_equals_the_exact_cubic():
    th, h, chi = np.radians(29.5), np.linspace(2e-3, 8e-3, 7), 5100.0
    a = solve_steady(th, h, chi)
    b = solve_steady(th, h, chi, law=make_law("mu_i"))
    assert np.array_equal(a.U_m_s, b.U_m_s)
    assert np.array_equal(a.state_code, b.state_code)


def test_voellmy_closed_form_without_forest():
    # the classical Voellmy speed U = sqrt(xi h cos(theta) (tan(theta) - mu)), written here
    p = predict(30.0, h_m=1.0, friction="voellmy", friction_params={"mu": 0.2,
                                                                     "xi_m_s2": 1000.0})
    th = math.radians(30.0)
    assert float(p.U_m_s) == pytest.approx(
        math.sqrt(1000.0 * 1.0 * math.cos(th) * (math.tan(th) - 0.2)), rel=1e-14)
    assert str(p.state) == "steady"


def test_voellmy_with_forest_against_brentq_on_an_independent_balance():
    mu, xi = 0.2, 1000.0
    for th_deg, h, chi in ((30.0, 1.0, 0.05), (35.0, 0.3, 0.2), (25.0, 2.0, 0.01)):
        th = math.radians(th_deg)
        big_d = 0.3  # trees of 30 cm, chi in m^-2

        def f(u, th=th, h=h, chi=chi, big_d=big_d):
            return (math.sin(th) - mu * math.cos(th) - u * u / (xi * h)
                    - BETA * chi * h * big_d * math.cos(th) - CD * chi * big_d * u * u / G)

        ref = brentq(f, 0.0, 1e3, xtol=1e-14, rtol=1e-15)
        p = predict(th_deg, h_m=h, chi_per_cm2=chi / 1e4, friction="voellmy",
                    friction_params={"mu": mu, "xi_m_s2": xi}, pillar_diameter_m=big_d)
        assert float(p.U_m_s) == pytest.approx(ref, rel=1e-12)


def test_pouliquen_flow_rule_at_zero_forest():
    # PF02: Fr = beta_pf h / h_stop(theta) on a bare bed (their Eq. 2.4)
    law = make_law("pouliquen_forterre")
    lam, d = PAPER.stopping.lambda_, PAPER.grains.diameter_m
    t1, t2 = PAPER.friction.mu1, PAPER.friction.mu2
    for th_deg in (25.0, 28.0, 31.0):
        th = math.radians(th_deg)
        hstop = lam * d * (t2 - math.tan(th)) / (math.tan(th) - t1)
        for h in (2.0 * hstop, 5.0 * hstop):
            sol = solve_steady(th, h, 0.0, law=law)
            fr = 0.136 * h / hstop
            assert float(sol.Fr) == pytest.approx(fr, rel=1e-12)
            assert float(sol.U_m_s) == pytest.approx(fr * math.sqrt(G * h * math.cos(th)),
                                                     rel=1e-12)
        assert str(solve_steady(th, 0.9 * hstop, 0.0, law=law).state) == "arrested"


def test_pouliquen_forterre_slow_branch_with_forest():
    # with inertial drag the root can lie below Fr = beta_pf, where mu = mu_stop(h):
    # then C_d chi D h Fr^2 = tan(theta) - beta chi h D - mu_stop(h), written here
    law = make_law("pouliquen_forterre")
    lam, d = PAPER.stopping.lambda_, PAPER.grains.diameter_m
    t1, t2 = PAPER.friction.mu1, PAPER.friction.mu2
    th, h, chi = math.radians(30.0), 8e-3, 5800.0
    mus = (h * t1 + lam * d * t2) / (h + lam * d)
    excess = math.tan(th) - BETA * chi * h * D - mus
    fr = math.sqrt(excess / (CD * chi * D * h))
    assert 0 < fr < 0.136
    assert float(solve_steady(th, h, chi, law=law).Fr) == pytest.approx(fr, rel=1e-13)


def test_coulomb_is_steady_only_through_the_forest_drag():
    law = make_law("coulomb", delta_deg=25.0)
    th = math.radians(30.0)
    bare = solve_steady(th, 5e-3, 0.0, law=law)
    assert str(bare.state) == "accelerating" and float(bare.U_m_s) == math.inf
    below = solve_steady(math.radians(20.0), 5e-3, 0.0, law=law)
    assert str(below.state) == "arrested" and float(below.U_m_s) == 0.0
    chi, h = 3000.0, 5e-3
    u = math.sqrt(G * math.cos(th) * (math.tan(th) - math.tan(math.radians(25.0))
                                      - BETA * chi * h * D) / (CD * chi * D))
    assert float(solve_steady(th, h, chi, law=law).U_m_s) == pytest.approx(u, rel=1e-14)


def test_state_names_are_the_kernel_codes():
    assert list(STATE_NAMES) == ["steady", "arrested", "accelerating"]
