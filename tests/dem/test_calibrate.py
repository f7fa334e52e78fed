"""β, C_d regression and the μ(I) comparison on synthetic runs (no LAMMPS)."""

import math

import numpy as np
import pytest

from pillarflow.dem.calibrate import compare_bare, fit_drag
from pillarflow.params import PAPER
from pillarflow.physics.rheology import bagnold_inertial_number


def test_fit_drag_recovers_a_known_law():
    rng = np.random.default_rng(0)
    fr = np.linspace(0.1, 1.0, 8)
    y = 1.5 + 3.0 * fr**2 + rng.normal(0, 0.02, fr.size)  # the paper's law + noise
    runs = [{"n_pillars": 1, "Fr": f, "F_pillar_normalised": v, "steady": True}
            for f, v in zip(fr, y, strict=True)]
    unsteady = {"n_pillars": 1, "Fr": 0.5, "F_pillar_normalised": 100.0, "steady": False}
    fit = fit_drag(runs + [{"n_pillars": 0, "Fr": 0.3}, unsteady])  # both are left out
    assert fit.n_runs == 8
    assert fit.beta == pytest.approx(1.5, abs=4 * fit.beta_err)
    assert fit.cd == pytest.approx(3.0, abs=4 * fit.cd_err)
    assert 0 < fit.beta_err < 0.1


def test_compare_bare_uses_bagnold_inertial_number():
    d, h, u, th = 450e-6, 10 * 450e-6, 0.2, math.radians(25)
    run = {"n_pillars": 0, "theta_deg": 25.0, "h_over_d": 10.0, "U_m_s": u, "phi": 0.6,
           "basal_shear_stress_Pa": 1.0, "driving_stress_Pa": 1.0, "steady": True}
    (row,) = compare_bare([run])
    # I_b = 5 U d / (2 sqrt(φ g h³ cos θ)) (paper Sec. III)
    assert row["I_b"] == pytest.approx(5 * u * d / (2 * math.sqrt(0.6 * 9.81 * h**3
                                                                  * math.cos(th))))
    assert row["I_b"] == pytest.approx(float(bagnold_inertial_number(
        u, h, theta_rad=th, grain_diameter_m=d, phi=0.6, g_m_s2=9.81)))
    fr = PAPER.friction
    assert fr.mu1 < row["mu_paper"] < fr.mu2


def _bare_run(theta_deg, i_b, h_over_d=10.0, d=450e-6, phi=0.6):
    """A synthetic steady bare run whose U gives the Bagnold basal I = i_b (inverted by
    hand: U = 2 I_b sqrt(φ g h³ cos θ) / (5 d))."""
    th = math.radians(theta_deg)
    h = h_over_d * d
    u = 2 * i_b * math.sqrt(phi * 9.81 * h**3 * math.cos(th)) / (5 * d)
    return {"n_pillars": 0, "theta_deg": theta_deg, "h_over_d": h_over_d, "U_m_s": u,
            "phi": phi, "basal_shear_stress_Pa": 1.0, "driving_stress_Pa": 1.0, "steady": True}


def test_fit_mu_of_i_recovers_a_known_law():
    from pillarflow.dem.calibrate import fit_mu_of_i

    mu1, mu2, i0 = math.tan(math.radians(21.0)), math.tan(math.radians(33.0)), 0.4
    runs = []
    for th in (23.0, 25.0, 27.0, 29.0, 31.0):
        t = math.tan(math.radians(th))
        i_b = i0 * (t - mu1) / (mu2 - t)  # the inverse of μ(I), solved by hand
        runs.append(_bare_run(th, i_b))
    runs.append(dict(_bare_run(26.0, 0.1), steady=False))  # not steady: left out
    fit = fit_mu_of_i(runs)
    assert fit.n_runs == 5
    assert fit.theta1_deg == pytest.approx(21.0, abs=1e-6)
    assert fit.theta2_deg == pytest.approx(33.0, abs=1e-6)
    assert fit.i0 == pytest.approx(0.4, rel=1e-6)


def test_fit_mu_of_i_needs_three_slopes():
    from pillarflow.dem.calibrate import fit_mu_of_i
    from pillarflow.errors import ParameterError

    with pytest.raises(ParameterError, match=">= 3 steady"):
        fit_mu_of_i([_bare_run(25.0, 0.1), _bare_run(27.0, 0.2)])
