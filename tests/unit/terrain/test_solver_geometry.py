"""The bed metric of the terrain solver against closed forms on planes."""

import math

import numpy as np
import pytest

from pillarflow.errors import ParameterError
from pillarflow.terrain.geometry import bed_geometry


@pytest.mark.parametrize("azimuth_deg", [0.0, 37.0, 90.0, 200.0])
def test_plane_metric(azimuth_deg):
    theta = math.radians(31.0)
    a = math.radians(azimuth_deg)
    y, x = np.mgrid[0:9, 0:11] * 4.0
    # falls towards the azimuth (0 = east, 90 = south: the row index grows southwards)
    z = -(x * math.cos(a) + y * math.sin(a)) * math.tan(theta)
    g = bed_geometry(z, 4.0, 9.81)
    np.testing.assert_allclose(g.cos, math.cos(theta), rtol=1e-13)
    np.testing.assert_allclose(g.slope_deg, 31.0, rtol=1e-12)
    # T = (I − c² p pᵀ)/c: along the fall line cos θ, across it 1/cos θ
    e = np.array([math.cos(a), math.sin(a)])
    n = np.array([-math.sin(a), math.cos(a)])
    t = np.array([[g.txx[4, 5], g.txy[4, 5]], [g.txy[4, 5], g.tyy[4, 5]]])
    assert e @ t @ e == pytest.approx(math.cos(theta), rel=1e-12)
    assert n @ t @ n == pytest.approx(1 / math.cos(theta), rel=1e-12)
    assert e @ t @ n == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(g.gc3, 9.81 * math.cos(theta) ** 3, rtol=1e-12)
    np.testing.assert_allclose(g.bed_area_m2, 16.0 / math.cos(theta), rtol=1e-12)


def test_bad_terrain():
    with pytest.raises(ParameterError, match="cell_size_m"):
        bed_geometry(np.zeros((3, 3)), -1.0)
    with pytest.raises(ParameterError, match="2-D raster"):
        bed_geometry(np.zeros(5), 1.0)
    z = np.zeros((3, 3))
    z[1, 2] = np.inf
    with pytest.raises(ParameterError, match=r"elevation_m\[1, 2\]"):
        bed_geometry(z, 1.0)
