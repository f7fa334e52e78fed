"""Source terms of the transient model: gravity along the slope, forest fields.

Per unit bed area and divided by ρ, the x-momentum sources are

.. math:: g h \\sin\\theta - \\frac{u}{|u|}\\Big[\\mu_b\\,g\\cos\\theta\\,h
          + \\chi\\,(\\beta g h^2 D\\cos\\theta + C_d h D |u|^2)\\Big]

(the forest term is :func:`pillarflow.physics.forest_drag_per_area` over ρ; paper Eq. 6).
Gravity is explicit; friction and drag are implicit in the kernels (see
:mod:`~pillarflow.transient.numerics_numba`). The forest enters as two fields, χ [m⁻²]
and D [m], so that it may cover part of the plane.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import check_range
from ..params import PER_CM2
from .grid import Grid


@dataclass(frozen=True, slots=True)
class ForestField:
    """Pillar density χ [m⁻²] and pillar diameter D [m] on the interior cells (ny, nx)."""

    chi_m2: np.ndarray
    pillar_diameter_m: np.ndarray

    @classmethod
    def uniform(cls, grid: Grid, chi_m2: float, pillar_diameter_m: float) -> ForestField:
        return cls.region(grid, chi_m2, pillar_diameter_m)

    @classmethod
    def region(cls, grid: Grid, chi_m2: float, pillar_diameter_m: float, *,
               x_range_m: tuple[float, float] | None = None,
               y_range_m: tuple[float, float] | None = None) -> ForestField:
        """A forest of density χ on the cells whose centre lies in the given ranges."""
        check_range("chi_m2", chi_m2, 0.0, 1.0 / pillar_diameter_m**2, low_inclusive=True)
        check_range("pillar_diameter_m", pillar_diameter_m, 0.0)
        x, y = grid.x_m, grid.y_m
        inx = np.ones(x.shape, bool) if x_range_m is None else (
            (x >= x_range_m[0]) & (x <= x_range_m[1]))
        iny = np.ones(y.shape, bool) if y_range_m is None else (
            (y >= y_range_m[0]) & (y <= y_range_m[1]))
        mask = iny[:, None] & inx[None, :]
        chi = np.where(mask, float(chi_m2), 0.0)
        return cls(chi, np.full(mask.shape, float(pillar_diameter_m)))

    @classmethod
    def from_per_cm2(cls, grid: Grid, chi_per_cm2: float, pillar_diameter_m: float,
                     **region: tuple[float, float] | None) -> ForestField:
        return cls.region(grid, chi_per_cm2 * PER_CM2, pillar_diameter_m, **region)


def gravity_along_slope(h_m: np.ndarray, *, theta_rad: float, g_m_s2: float) -> np.ndarray:
    """Driving of gravity per unit area over ρ, g h sin θ [m²/s²]."""
    return g_m_s2 * np.asarray(h_m) * np.sin(theta_rad)
