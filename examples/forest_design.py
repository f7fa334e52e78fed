"""Mitigation: the tree density that cuts an avalanche's flux to two thirds (paper Sec. IV).

Run: python examples/forest_design.py
"""

import math

from pillarflow.design import critical_density
from pillarflow.params import PAPER

# θ midway between θ1 and θ2 (in tan), as in the paper's discussion
theta = math.atan((PAPER.friction.mu1 + PAPER.friction.mu2) / 2)
lab = critical_density(theta, 5e-3, 2 / 3, inertial=False)
print(f"lab, D = 2 mm, h = 5 mm:  chi_c = {lab.chi_per_cm2:.3f} cm^-2 "
      f"(spacing {1e3 * lab.spacing_m:.1f} mm)")
trees = critical_density(theta, 1.0, 2 / 3, params=PAPER.replace(pillar_diameter_m=0.2),
                         inertial=False)
print(f"forest, D = 0.2 m, h = 1 m: chi_c = {trees.chi_m2:.3f} m^-2 = "
      f"{trees.trees_per_hectare:.0f} trees/ha (one every {trees.spacing_m:.1f} m)")
