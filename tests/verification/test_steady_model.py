"""Verification of the exact steady model against independent routes.

Each reference below is written here from the paper's equations
(arXiv:2303.01617: Eq. 3 μ(I), I_b of Sec. III, Eq. 4/7 closed forms, Eq. 6 balance),
not taken from pillarflow.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import pillarflow as pf

D_GRAIN = 450e-6
D_PILLAR = 2e-3
PHI = 0.60
G = 9.81
MU1 = math.tan(math.radians(22.2))
MU2 = math.tan(math.radians(36.6))
I0 = 0.35


def paper_eq7_q_tilde(theta_deg, h_over_d, chi_per_cm2, beta=1.5, i0=I0):
    """The paper's Eq. 7 (Eq. 5 when chi = 0), typed from the paper."""
    th = np.radians(theta_deg)
    s = beta * chi_per_cm2 * 1e4 * h_over_d * D_GRAIN * D_PILLAR
    return (2 * i0 / 5 * (np.tan(th) - MU1 - s) / (MU2 + s - np.tan(th))
            * np.sqrt(PHI * np.cos(th)) * h_over_d**2.5)


def scalar_balance(u, theta_deg, h_over_d, chi_per_cm2, beta, cd, i0=I0):
    """Residual of Eq. 6 from scratch (no pillarflow)."""
    th = math.radians(theta_deg)
    h = h_over_d * D_GRAIN
    chi = chi_per_cm2 * 1e4
    i_b = 5 * u * D_GRAIN / (2 * math.sqrt(PHI * G * h**3 * math.cos(th)))
    mu_b = MU1 + (MU2 - MU1) / (1 + i0 / i_b) if i_b > 0 else MU1
    return (math.tan(th) - mu_b - beta * chi * h * D_PILLAR
            - cd * chi * D_PILLAR * u**2 / (G * math.cos(th)))


def test_bare_incline_matches_paper_eq5():
    theta = np.linspace(22.5, 36.5, 29)[:, None]
    hd = np.linspace(2, 30, 15)[None, :]
    got = pf.predict(theta, hd, 0.0)  # cd irrelevant without pillars
    want = paper_eq7_q_tilde(theta, hd, 0.0)
    np.testing.assert_allclose(got.Q_tilde, want, rtol=1e-12)
    assert np.all(got.state == "steady")


def test_noninertial_matches_paper_eq7_with_pillars():
    theta = np.linspace(24, 34, 21)[:, None]
    hd = np.linspace(3, 12, 10)[None, :]
    for chi in (0.25, 0.51, 1.0):
        got = pf.predict(theta, hd, chi, cd=0.0)
        want = paper_eq7_q_tilde(theta, hd, chi)
        ok = np.isfinite(want) & (want > 0)
        np.testing.assert_allclose(np.asarray(got.Q_tilde)[ok], want[ok], rtol=1e-12)
        assert np.all(np.asarray(got.state)[~ok] != "steady")


def test_cubic_tends_to_closed_form_as_cd_vanishes():
    theta, hd, chi = 29.5, 8.0, 0.51
    ref = paper_eq7_q_tilde(theta, hd, chi)
    errs = [abs(float(pf.predict(theta, hd, chi, cd=cd).Q_tilde) / ref - 1)
            for cd in (1e-2, 1e-4, 1e-6, 1e-8)]
    # first-order convergence in C_d: each factor 100 in C_d gives ~100 in the error
    assert errs[-1] < 1e-7
    for a, b in zip(errs, errs[1:], strict=False):
        assert 50 < a / b < 200


@pytest.fixture(scope="module")
def random_points():
    rng = np.random.default_rng(12345)
    n = 400
    theta = rng.uniform(20, 45, n)
    hd = 10 ** rng.uniform(-0.5, 2.0, n)
    chi = np.where(rng.random(n) < 0.2, 0.0, 10 ** rng.uniform(-2, 0.8, n))
    beta = rng.uniform(0, 3, n)
    cd = np.where(rng.random(n) < 0.2, 0.0, 10 ** rng.uniform(-2, 1.5, n))
    return theta, hd, chi, beta, cd


def test_residual_of_every_steady_state_below_1e12(random_points):
    theta, hd, chi, beta, cd = random_points
    n_steady = 0
    for t, h, c, b, k in zip(theta, hd, chi, beta, cd, strict=True):
        p = pf.predict(t, h, c, beta=b, cd=k)
        if p.state == "steady":
            n_steady += 1
            r = scalar_balance(float(p.U_m_s), t, h, c, b, k)
            assert abs(r) < 1e-12 * math.tan(math.radians(t))
    assert n_steady > 200


def test_agrees_with_bracketed_root_finder(random_points):
    theta, hd, chi, beta, cd = random_points
    compared = 0
    for t, h, c, b, k in zip(theta, hd, chi, beta, cd, strict=True):
        p = pf.predict(t, h, c, beta=b, cd=k)
        a_term = math.tan(math.radians(t)) - MU1 - b * c * 1e4 * h * D_GRAIN * D_PILLAR
        if a_term <= 0:
            assert p.state == "arrested"
            assert float(p.U_m_s) == 0.0
            continue
        if k == 0 or c == 0:
            if a_term >= MU2 - MU1:
                assert p.state == "accelerating"
                continue
        hi = 1.0
        while scalar_balance(hi, t, h, c, b, k) > 0:
            hi *= 2
        u_ref = brentq(scalar_balance, 1e-300, hi, args=(t, h, c, b, k), xtol=1e-300,
                       rtol=1e-15, maxiter=500)
        assert p.state == "steady"
        assert float(p.U_m_s) == pytest.approx(u_ref, rel=1e-11)
        compared += 1
    assert compared > 200


def test_steady_exists_above_theta2_with_inertial_drag():
    # DESIGN §2: with C_d > 0 the inertial drag bounds the velocity even above θ2.
    p = pf.predict(40.0, 10.0, 0.25)
    assert p.state == "steady" and np.isfinite(p.U_m_s)
    assert pf.predict(40.0, 10.0, 0.25, cd=0).state == "accelerating"
    assert pf.predict(40.0, 10.0, 0.0).state == "accelerating"


def test_monotonicity():
    hd = np.linspace(3, 20, 30)
    q = lambda **kw: np.asarray(pf.predict(29.5, hd, **kw).Q_tilde)  # noqa: E731
    # falls as chi grows
    chis = [0.0, 0.1, 0.25, 0.51, 1.0]
    qs = [q(chi_per_cm2=c) for c in chis]
    for a, b in zip(qs, qs[1:], strict=False):
        assert np.all(b <= a) and np.any(b < a)
    # falls as beta and C_d grow
    for key, vals in (("beta", [0.5, 1.0, 1.5, 3.0]), ("cd", [0.0, 1.0, 3.0, 10.0])):
        qs = [q(chi_per_cm2=0.51, **{key: v}) for v in vals]
        for a, b in zip(qs, qs[1:], strict=False):
            assert np.all(b <= a) and np.any(b < a)
    # rises with theta
    th = np.linspace(22.3, 45, 200)
    qt = np.asarray(pf.predict(th, 10.0, 0.51).Q_tilde)
    assert np.all(np.diff(qt) >= 0) and qt[-1] > qt[0]


def test_arrest_thickness_of_densest_forest():
    # Paper Sec. III.end: at 29.5° the averaged model stops layers of h/d ≳ 12.5 in the
    # chi = 1.00 cm^-2 forest (read off its Fig. 6a). From tan θ − tan θ1 = βχhD we get
    # 11.7 d with θ1 = 22.2° (the figure's 12.5 uses its fitted curves); accept 11–13.
    h = pf.arrest_thickness(math.radians(29.5), 1.0e4) / D_GRAIN
    assert 11.0 < float(h) < 13.0
    assert pf.predict(29.5, float(h) * 0.999, 1.0).state == "steady"
    assert pf.predict(29.5, float(h) * 1.001, 1.0).state == "arrested"


def test_froude_and_inertial_number_definitions():
    p = pf.predict(30.0, 12.0, 0.25)
    h = 12 * D_GRAIN
    th = math.radians(30)
    assert float(p.Fr) == pytest.approx(float(p.U_m_s) / math.sqrt(G * h * math.cos(th)),
                                        rel=1e-14)
    assert float(p.I_b) == pytest.approx(
        5 * float(p.U_m_s) * D_GRAIN / (2 * math.sqrt(PHI * G * h**3 * math.cos(th))), rel=1e-14)
    # Q = rho W h U with rho = phi rho_g = 1512 kg/m^3 (paper: 1510) and W = 0.37 m
    assert float(p.Q_kg_s) == pytest.approx(1512 * 0.37 * h * float(p.U_m_s), rel=1e-12)
    assert float(p.Q_tilde) == pytest.approx(float(p.U_m_s) * h / (G**0.5 * D_GRAIN**1.5),
                                             rel=1e-12)


def test_solution_residual_method_and_broadcasting():
    sol = pf.solve_steady(np.radians([25.0, 30.0, 35.0])[:, None],
                          np.array([2e-3, 5e-3, 8e-3])[None, :], 5100.0)
    assert sol.U_m_s.shape == (3, 3)
    r = sol.residual()
    steady = sol.state == "steady"
    assert np.all(np.abs(r[steady]) < 1e-12)


def test_extreme_sizes_never_give_nan():
    p = pf.predict(30.0, [1e-12, 1e300], 1.0, beta=0.0)
    assert not np.any(np.isnan(p.U_m_s))
    assert p.state[1] == "accelerating"


def test_closed_form_reference_states():
    th = np.radians([20.0, 30.0, 40.0])
    q = pf.closed_form_q_tilde(th, 10 * D_GRAIN, 0.0)
    assert q[0] == 0.0 and np.isfinite(q[1]) and np.isinf(q[2])
