"""Reduced units of the DEM and their conversion to SI.

Inside the DEM everything is in reduced units built on the mean grain diameter d, the mass
of a grain of diameter d, m = ρ_g π d³/6, and gravity g (LAMMPS ``units lj`` with d = m =
g = 1). Derived scales: time √(d/g), velocity √(g d), force m g, stress m g/d².
SI appears only at the boundary (CLI, results).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .. import published
from .._validate import check_range, scalar

#: density of the grain material in reduced units, so that a grain of diameter 1 has mass 1
RHO_GRAIN_REDUCED = 6.0 / math.pi


@dataclass(frozen=True, slots=True, kw_only=True)
class ReducedUnits:
    """Scales that turn reduced DEM quantities into SI.

    Parameters
    ----------
    grain_diameter_m : float
        Mean grain diameter d [m] (default: the paper's, :mod:`pillarflow.published`).
    rho_grain_kg_m3 : float
        Density of the grain material ρ_g [kg/m³] (default: the paper's).
    g_m_s2 : float
        Gravity g [m/s²].
    """

    grain_diameter_m: float = published.GRAIN_DIAMETER_M.value
    rho_grain_kg_m3: float = published.RHO_GRAIN_KG_M3.value
    g_m_s2: float = 9.81

    def __post_init__(self) -> None:
        for name in ("grain_diameter_m", "rho_grain_kg_m3", "g_m_s2"):
            value = float(check_range(name, scalar(name, getattr(self, name)), 0.0))
            object.__setattr__(self, name, value)

    @property
    def length_m(self) -> float:
        """d [m]."""
        return self.grain_diameter_m

    @property
    def mass_kg(self) -> float:
        """m = ρ_g π d³/6 [kg]."""
        return self.rho_grain_kg_m3 * math.pi * self.grain_diameter_m**3 / 6.0

    @property
    def time_s(self) -> float:
        """√(d/g) [s]."""
        return math.sqrt(self.grain_diameter_m / self.g_m_s2)

    @property
    def velocity_m_s(self) -> float:
        """√(g d) [m/s]."""
        return math.sqrt(self.g_m_s2 * self.grain_diameter_m)

    @property
    def force_n(self) -> float:
        """m g [N]."""
        return self.mass_kg * self.g_m_s2

    @property
    def stress_pa(self) -> float:
        """m g / d² [Pa]."""
        return self.force_n / self.grain_diameter_m**2

    def to_reduced_length(self, length_m: float) -> float:
        """A length in metres in units of d."""
        return float(length_m) / self.grain_diameter_m
