"""From the lab's SI parameters (θ, h/d, χ in cm⁻², D, d) to a DEM cell in reduced units."""

from __future__ import annotations

import math
from enum import Enum

from .. import published
from .._enums import parse_enum
from .._validate import check_range, scalar
from ..errors import ParameterError
from ..params import PER_CM2
from .geometry import bare_layout, random_layout_like, square_lattice
from .inputs import ContactModel, DemConfig
from .units import ReducedUnits


class Arrangement(str, Enum):
    """How the pillars are placed in the cell."""

    LATTICE = "lattice"
    RANDOM = "random"

    @classmethod
    def parse(cls, value: str | Arrangement) -> Arrangement:
        return parse_enum(cls, value, "arrangement")


def cell_config(*, theta_deg: float, h_over_d: float, chi_per_cm2: float, cells: int = 1,
                orientation_deg: float = 0.0, arrangement: str | Arrangement = "lattice",
                n_random_pillars: int = 4, min_gap_d: float = 2.0,
                grain_diameter_m: float = published.GRAIN_DIAMETER_M.value,
                pillar_diameter_m: float = published.PILLAR_DIAMETER_M.value,
                rho_grain_kg_m3: float = published.RHO_GRAIN_KG_M3.value,
                bare_cell_d: float = 20.0, seed: int = 1,
                contact: ContactModel | None = None, **config_kw: float
                ) -> tuple[DemConfig, ReducedUnits]:
    """The DEM cell of a lab point and its unit scales.

    With χ > 0 the lattice spacing is Δ = 1/√χ (χ in m⁻²), in grain diameters Δ/d; the
    cell holds ``cells`` × ``cells`` periodic squares of the lattice at ``orientation_deg``
    (see :mod:`pillarflow.dem.geometry`), or, for ``arrangement = "random"``,
    ``n_random_pillars`` pillars at random with the same χ. χ = 0 gives a bare square cell
    of side ``bare_cell_d`` grain diameters.
    """
    units = ReducedUnits(grain_diameter_m=grain_diameter_m, rho_grain_kg_m3=rho_grain_kg_m3)
    chi = float(check_range("chi_per_cm2", scalar("chi_per_cm2", chi_per_cm2), 0.0,
                            low_inclusive=True))
    big_d = units.to_reduced_length(pillar_diameter_m)
    if chi == 0:
        layout = bare_layout(bare_cell_d)
    else:
        spacing = units.to_reduced_length(1.0 / math.sqrt(chi * PER_CM2))
        if spacing <= big_d:
            raise ParameterError(f"chi_per_cm2 = {chi!r} puts the pillars closer than their "
                                 f"diameter; valid range: 0 <= chi_per_cm2 < "
                                 f"{1 / (pillar_diameter_m**2 * PER_CM2):g}")
        layout = square_lattice(spacing, big_d, orientation_deg=orientation_deg, cells=cells)
        if Arrangement.parse(arrangement) is Arrangement.RANDOM:
            layout = random_layout_like(layout, n_pillars=n_random_pillars,
                                        min_gap=min_gap_d, seed=seed)
    cfg = DemConfig(theta_deg=theta_deg, layout=layout, h_target=h_over_d, seed=seed,
                    contact=contact or ContactModel(), **config_kw)
    return cfg, units
