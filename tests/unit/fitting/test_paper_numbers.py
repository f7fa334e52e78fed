"""The paper's own linear law: tan θ1 = 0.404 + 10.2 χDd (arXiv:2303.01617, Fig. 2 caption)."""

import numpy as np
import pytest

from pillarflow.fitting import fit_linear_law

# Fig. 2 caption: θ1 = 22.2°, 22.4°, 25.0°, 26.2° at χ = 0, 0.25, 0.51, 1.00 cm⁻²
# (D = 2 mm, d = 450 µm, the PAPER preset); inset: tan θ1 = 0.404 + 10.2 χDd.
CHI = np.array([0.0, 0.25, 0.51, 1.00])
THETA1 = np.array([22.2, 22.4, 25.0, 26.2])


def test_linear_law_reproduces_published_fit():
    res = fit_linear_law(CHI, THETA1)
    assert res.value("tan_theta1_0") == pytest.approx(0.404, abs=0.002)
    assert res.value("alpha") == pytest.approx(10.2, abs=0.3)
    # independent route: ordinary least squares by numpy.polyfit
    x = CHI * 1e4 * 2e-3 * 450e-6
    slope, icpt = np.polyfit(x, np.tan(np.radians(THETA1)), 1)
    assert res.value("alpha") == pytest.approx(slope, rel=1e-8)
    assert res.value("tan_theta1_0") == pytest.approx(icpt, rel=1e-8)
    # unweighted: errors from the scatter, t intervals with 2 dof
    assert 0 < res["alpha"].std < 5
    lo, hi = res["alpha"].ci95
    assert lo < res.value("alpha") < hi
    assert res.params.stopping.alpha == pytest.approx(slope, rel=1e-8)
    assert res.params.friction.theta1_deg == pytest.approx(22.2)
