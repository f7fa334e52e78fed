"""Unit tests of the physics functions against limits and inverses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from pillarflow import physics as ph


def test_mu_of_i_limits():
    assert float(ph.mu_of_i(0.0, mu1=0.4, mu2=0.7, i0=0.3)) == 0.4
    assert float(ph.mu_of_i(np.inf, mu1=0.4, mu2=0.7, i0=0.3)) == 0.7
    # at I = I0 the friction is midway
    assert float(ph.mu_of_i(0.3, mu1=0.4, mu2=0.7, i0=0.3)) == pytest.approx(0.55)


@given(st.floats(0.1, 0.6), st.floats(0.01, 0.5), st.floats(0.5, 3.0),
       st.floats(0.05, 0.99))
def test_hstop_and_theta_stop_are_inverse(t1, dt, lam, frac):
    t2 = t1 + dt
    theta = math.atan(t1 + frac * dt)
    h = ph.hstop(theta, tan_theta1=t1, tan_theta2=t2, lambda_=lam, grain_diameter_m=1e-3)
    back = ph.tan_theta_stop(h, tan_theta1=t1, tan_theta2=t2, lambda_=lam,
                             grain_diameter_m=1e-3)
    assert float(back) == pytest.approx(math.tan(theta), rel=1e-10)


def test_hstop_outside_flowing_range():
    kw = dict(tan_theta1=0.4, tan_theta2=0.7, lambda_=1.5, grain_diameter_m=1e-3)
    assert float(ph.hstop(math.atan(0.3), **kw)) == math.inf
    assert float(ph.hstop(math.atan(0.8), **kw)) == 0.0


def test_paper_theta1_of_chi_line():
    # Paper Fig. 2 inset: tan θ1 = 0.404 + 10.2 χDd; at χ = 1 cm^-2 → 0.4958 (θ1 ≈ 26.4°).
    t = ph.tan_theta1_of_chi(1e4, tan_theta1_0=0.404, alpha=10.2, pillar_diameter_m=2e-3,
                             grain_diameter_m=450e-6)
    assert float(t) == pytest.approx(0.404 + 10.2 * 1e4 * 2e-3 * 450e-6)
    assert math.degrees(math.atan(float(t))) == pytest.approx(26.2, abs=0.3)


def test_regime_ratio_equals_one_at_critical_froude():
    beta, cd, h, th, rho, d = 1.5, 3.0, 5e-3, math.radians(29.5), 1512.0, 2e-3
    fr_c = ph.critical_froude(beta=beta, cd=cd)
    assert fr_c == pytest.approx(math.sqrt(0.5))  # paper: ≈ 0.7
    u = fr_c * math.sqrt(9.81 * h * math.cos(th))
    f_h = ph.quasi_static_drag_per_pillar(h, theta_rad=th, beta=beta, rho_kg_m3=rho,
                                          pillar_diameter_m=d)
    f_i = ph.inertial_drag_per_pillar(h, u, cd=cd, rho_kg_m3=rho, pillar_diameter_m=d)
    assert float(f_i / f_h) == pytest.approx(1.0, rel=1e-12)
    fr = ph.froude_number(u, h, theta_rad=th)
    assert float(ph.drag_regime_ratio(fr, beta=beta, cd=cd)) == pytest.approx(1.0)


def test_lattice_geometry_of_the_paper():
    # Paper Sec. II.A: Δ = 20, 14, 10 mm give χ = 0.25, 0.51, 1.00 cm^-2 and solid
    # fractions ≈ 0.8, 1.6, 3.1 %; (Δ − D)/d > 17.
    spacing = np.array([20e-3, 14e-3, 10e-3])
    chi = ph.chi_from_spacing(spacing) / 1e4
    np.testing.assert_allclose(chi, [0.25, 0.51, 1.00], atol=0.005)
    frac = ph.solid_fraction(chi * 1e4, pillar_diameter_m=2e-3) * 100
    np.testing.assert_allclose(frac, [0.8, 1.6, 3.1], atol=0.05)
    gap = ph.gap_in_grains(spacing, pillar_diameter_m=2e-3, grain_diameter_m=450e-6)
    assert np.all(gap > 17)
    np.testing.assert_allclose(ph.spacing_from_chi(chi * 1e4), spacing, rtol=0.01)


def test_flow_rule_scaling():
    # Q̃ = b (h/d)^{3/2} h/h_stop  (paper Fig. 5)
    d, h, hs = 450e-6, 10 * 450e-6, 4 * 450e-6
    u = ph.flow_rule_velocity(h, hs, b=0.14)
    q_tilde = u * h / (9.81**0.5 * d**1.5)
    assert float(q_tilde) == pytest.approx(0.14 * 10**1.5 * 10 / 4)


def test_regime_ratio_without_quasi_static_drag():
    assert np.all(np.isinf(ph.drag_regime_ratio([0.5, 1.0], beta=0.0, cd=3.0)))
    assert np.all(ph.drag_regime_ratio([0.5, 1.0], beta=1.5, cd=0.0) == 0.0)
