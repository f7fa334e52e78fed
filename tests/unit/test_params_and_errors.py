"""Parameters validate on construction; bad input gives one clear error."""

from __future__ import annotations

import dataclasses
import math

import pytest

import pillarflow as pf
from pillarflow.params import PAPER, Forest, Grains, MuI


def test_paper_preset_values():
    assert PAPER.grains.rho_bulk_kg_m3 == pytest.approx(1512.0)
    assert PAPER.friction.theta1_deg == pytest.approx(22.2)
    assert PAPER.friction.theta2_deg == pytest.approx(36.6)
    assert PAPER.drag.critical_froude == pytest.approx(math.sqrt(0.5))
    f = Forest.from_per_cm2(0.25)
    assert f.spacing_m == pytest.approx(0.02)
    assert f.solid_fraction == pytest.approx(math.pi / 4 * 0.01)


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PAPER.drag.beta = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(theta_deg=0.0, h_over_d=5), "theta_deg"),
        (dict(theta_deg=90.0, h_over_d=5), "theta_deg"),
        (dict(theta_deg=30.0, h_over_d=0.0), "h_over_d"),
        (dict(theta_deg=30.0, h_over_d=-2.0), "h_over_d"),
        (dict(theta_deg=30.0, h_over_d=5, chi_per_cm2=-0.1), "chi_per_cm2"),
        (dict(theta_deg=30.0, h_over_d=5, chi_per_cm2=25.0), "chi_per_cm2"),
        (dict(theta_deg=float("nan"), h_over_d=5), "theta_deg"),
        (dict(theta_deg=30.0, h_over_d=float("inf")), "h_over_d"),
        (dict(theta_deg=30.0, h_over_d=5, theta1_deg=40.0), "theta1_deg"),
        (dict(theta_deg=30.0, h_over_d=5, beta=-1.0), "beta"),
        (dict(theta_deg=30.0, h_over_d=5, phi=1.2), "phi"),
        (dict(theta_deg=30.0, h_over_d=5, i0=0.0), "i0"),
        (dict(theta_deg=30.0, h_over_d=5, bogus=1.0), "bogus"),
        (dict(theta_deg="abc", h_over_d=5), "theta_deg"),
    ],
)
def test_bad_input_names_the_parameter(kwargs, name):
    with pytest.raises(pf.ParameterError) as info:
        pf.predict(**kwargs)
    msg = str(info.value)
    assert name in msg
    assert "\n" not in msg


def test_overlap_message_gives_the_range():
    with pytest.raises(pf.ParameterError, match=r"chi_per_cm2 < 25"):
        pf.predict(30.0, 5.0, 30.0)


def test_constructor_validation():
    with pytest.raises(pf.ParameterError, match="phi"):
        Grains(phi=0.0)
    with pytest.raises(pf.ParameterError, match="theta1_deg"):
        MuI.from_degrees(theta1_deg=30, theta2_deg=20, i0=0.3)
    with pytest.raises(pf.ParameterError, match="chi_m2"):
        Forest(chi_m2=1e6, pillar_diameter_m=2e-3)


def test_replace_and_to_dict_round_trip():
    p = PAPER.replace(beta=2.0, theta1_deg=21.0, cd=0.0)
    assert p.drag.beta == 2.0 and p.drag.cd == 0.0
    assert p.friction.theta1_deg == pytest.approx(21.0)
    q = PAPER.replace(**p.to_dict())
    assert q == p


def test_prediction_access_and_shapes():
    import numpy as np

    p = pf.predict([25.0, 30.0], 10.0, 0.51)  # 25°: arrested (βχhD > tan θ − tan θ1)
    assert p["Q_tilde"].shape == (2,)
    assert list(p.state) == ["arrested", "steady"]
    d = p.to_dict()
    assert set(d) >= {"Q_tilde", "U_m_s", "Fr", "I_b", "state"}
    s = pf.predict(30.0, 10.0, 0.51)
    assert isinstance(s.state, str) and isinstance(float(s.Q_tilde), float)
    assert np.ndim(s.Q_tilde) == 0
