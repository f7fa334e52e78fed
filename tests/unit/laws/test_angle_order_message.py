"""The θ1 < θ2 error names the angles as given (not their tan round trip, 29.999999999999996)."""

import pytest

from pillarflow.errors import ParameterError
from pillarflow.laws import make_law


@pytest.mark.parametrize("name", ["mu_i", "pouliquen_forterre"])
def test_angle_order_error_names_the_given_values(name):
    with pytest.raises(ParameterError) as err:
        make_law(name, theta1_deg=40.0, theta2_deg=30.0)
    msg = str(err.value)
    assert "theta1_deg = 40 " in msg and "theta2_deg = 30;" in msg, msg
    assert "\n" not in msg
