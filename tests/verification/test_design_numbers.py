"""The paper's discussion numbers (arXiv:2303.01617, Sec. IV) and design functions."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pillarflow as pf
from pillarflow.design import critical_density, flux_ratio_point
from pillarflow.params import PAPER

MU1, MU2 = PAPER.friction.mu1, PAPER.friction.mu2
# Sec. IV takes θ midway, where tan θ − tan θ1 = tan θ2 − tan θ (≈ 0.17 there).
THETA_MID = math.atan((MU1 + MU2) / 2)


def test_two_thirds_flux_at_forest_term_of_one_fifth():
    # Sec. IV: βχhD = (tan θ − tan θ1)/5 reduces the flux to 2/3 (C_d = 0, Eq. 7).
    a0 = math.tan(THETA_MID) - MU1
    h = 5e-3
    chi = a0 / 5 / (1.5 * h * 2e-3)
    ratio = flux_ratio_point(THETA_MID, h, chi, params=PAPER.replace(cd=0.0))
    assert ratio == pytest.approx(2 / 3, rel=1e-12)


def test_critical_density_lab_point_two_per_cm2():
    # Sec. IV: D = 2 mm, h ≈ 5 mm -> chi_c = 0.2 cm^-2 (≈ 0.02/(hD) = 0.2 cm^-2).
    res = critical_density(THETA_MID, 5e-3, 2 / 3, params=PAPER, inertial=False)
    assert res.chi_per_cm2 == pytest.approx(0.2, rel=0.15)
    assert res.chi_m2 * 5e-3 * 2e-3 == pytest.approx(0.02, rel=0.15)
    assert res.forest_term == pytest.approx((math.tan(THETA_MID) - MU1) / 5, rel=1e-12)


def test_trees_point_one_per_m2_one_every_three_metres():
    # Sec. IV: h ~ 1 m, D ~ 0.2 m -> chi_c ≈ 0.1 m^-2, i.e. one tree every ≈ 3 m.
    res = critical_density(THETA_MID, 1.0, 2 / 3, params=PAPER.replace(pillar_diameter_m=0.2),
                           inertial=False)
    assert res.chi_m2 == pytest.approx(0.1, rel=0.15)
    assert res.spacing_m == pytest.approx(3.0, rel=0.1)


def test_inertial_critical_density_hits_target_ratio():
    for target in (0.9, 2 / 3, 0.3):
        res = critical_density(math.radians(29.5), 10 * 450e-6, target)
        ratio = flux_ratio_point(math.radians(29.5), 10 * 450e-6, res.chi_m2)
        assert ratio == pytest.approx(target, rel=1e-9)
    # inertia makes a sparser forest sufficient than the C_d = 0 estimate
    r_in = critical_density(math.radians(29.5), 10 * 450e-6, 2 / 3)
    r_no = critical_density(math.radians(29.5), 10 * 450e-6, 2 / 3, inertial=False)
    assert r_in.chi_m2 < r_no.chi_m2


def test_noninertial_ratio_is_scale_free():
    # With C_d = 0 the ratio depends on θ and βχhD only (Eq. 7), not on d or the size.
    p1 = PAPER.replace(cd=0.0)
    p2 = PAPER.replace(cd=0.0, grain_diameter_m=5e-3, pillar_diameter_m=0.2)
    s = 0.03
    r1 = flux_ratio_point(THETA_MID, 5e-3, s / (1.5 * 5e-3 * 2e-3), params=p1)
    r2 = flux_ratio_point(THETA_MID, 1.0, s / (1.5 * 1.0 * 0.2), params=p2)
    assert r1 == pytest.approx(r2, rel=1e-12)


def test_design_rejects_bad_inputs():
    with pytest.raises(pf.ParameterError, match="target_ratio"):
        critical_density(THETA_MID, 5e-3, 1.5)
    with pytest.raises(pf.ParameterError, match="theta_deg"):
        critical_density(math.radians(20.0), 5e-3, 0.5)
    with pytest.raises(pf.ParameterError, match="h_m"):
        critical_density(THETA_MID, -1.0, 0.5)


def test_flux_ratio_vectorised():
    r = pf.flux_ratio(math.radians(29.5), np.array([2e-3, 4e-3]), 5100.0)
    assert np.all((r > 0) & (r < 1))


def test_inertial_transposition_with_lab_grains_warns():
    # Lab grains (450 µm) in a 1 m deep flow give Fr >> 1 under μ(I): the inertial
    # estimate is then outside the model's range and must say so.
    with pytest.warns(pf.PillarflowWarning, match="Fr"):
        critical_density(THETA_MID, 1.0, 2 / 3, params=PAPER.replace(pillar_diameter_m=0.2))
