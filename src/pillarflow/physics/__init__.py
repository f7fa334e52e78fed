"""Pure, vectorised physics functions: keyword parameters in SI, arrays in, arrays out.

Every higher layer (steady model, fits, transient solver, DEM analysis) calls these; none
keeps a second copy of an equation.
"""

from .forest import (
    chi_from_spacing,
    critical_froude,
    drag_regime_ratio,
    forest_drag_per_area,
    froude_number,
    gap_in_grains,
    inertial_drag_per_pillar,
    quasi_static_drag_per_pillar,
    solid_fraction,
    spacing_from_chi,
)
from .rheology import (
    bagnold_inertial_number,
    flow_rule_velocity,
    hstop,
    mu_of_i,
    tan_theta1_of_chi,
    tan_theta_stop,
)

__all__ = [
    "bagnold_inertial_number",
    "chi_from_spacing",
    "critical_froude",
    "drag_regime_ratio",
    "flow_rule_velocity",
    "forest_drag_per_area",
    "froude_number",
    "gap_in_grains",
    "hstop",
    "inertial_drag_per_pillar",
    "mu_of_i",
    "quasi_static_drag_per_pillar",
    "solid_fraction",
    "spacing_from_chi",
    "tan_theta1_of_chi",
    "tan_theta_stop",
]
