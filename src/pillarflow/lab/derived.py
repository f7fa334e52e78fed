"""Quantities derived from a steady flow rate: Q̃, U, Fr and I_b.

Paper Sec. II.B: Q̃ = ⟨Q⟩/(ρ W g^½ d^{3/2}) and U = Q/(ρ W h), ρ = φ ρ_g; the Froude number
and the basal inertial number are those of :mod:`pillarflow.physics`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ..params import PAPER, ModelParams
from ..physics import bagnold_inertial_number, froude_number


def q_tilde_scale_kg_s(params: ModelParams = PAPER) -> float:
    """The flux unit ρ W g^½ d^{3/2} [kg/s] with ρ = φ ρ_g (paper: Q̃ = ⟨Q⟩ / this).

    >>> round(q_tilde_scale_kg_s(), 6)  # 1512 * 0.37 * 9.81**0.5 * (450e-6)**1.5
    0.016727
    """
    g = params.grains
    return (g.rho_bulk_kg_m3 * params.setup.width_m * math.sqrt(params.setup.g_m_s2)
            * g.diameter_m**1.5)


def normalised_flow_rate(q_kg_s: ArrayLike, params: ModelParams = PAPER) -> np.ndarray:
    """Q̃ = Q/(ρ W g^½ d^{3/2}) (dimensionless; paper Fig. 3b)."""
    return np.asarray(q_kg_s, dtype=float) / q_tilde_scale_kg_s(params)


def mean_velocity(q_kg_s: ArrayLike, h_m: ArrayLike, params: ModelParams = PAPER) -> np.ndarray:
    """Depth-averaged velocity U = Q/(ρ W h) [m/s] (paper Sec. II.B)."""
    rho_w = params.grains.rho_bulk_kg_m3 * params.setup.width_m
    return np.asarray(q_kg_s, dtype=float) / (rho_w * np.asarray(h_m, dtype=float))


def derived_quantities(q_kg_s: float, h_m: float, theta_deg: float,
                       params: ModelParams = PAPER) -> dict[str, float]:
    """``U_m_s``, ``Fr`` and ``I_b`` of a measured flow rate (NaN where h or θ is unknown)."""
    nan = float("nan")
    if not (np.isfinite(h_m) and h_m > 0 and np.isfinite(q_kg_s)):
        return {"U_m_s": nan, "Fr": nan, "I_b": nan}
    u = float(mean_velocity(q_kg_s, h_m, params))
    if not np.isfinite(theta_deg):
        return {"U_m_s": u, "Fr": nan, "I_b": nan}
    theta = math.radians(theta_deg)
    g = params.setup.g_m_s2
    fr = float(froude_number(u, h_m, theta_rad=theta, g_m_s2=g))
    i_b = float(bagnold_inertial_number(u, h_m, theta_rad=theta,
                                        grain_diameter_m=params.grains.diameter_m,
                                        phi=params.grains.phi, g_m_s2=g))
    return {"U_m_s": u, "Fr": fr, "I_b": i_b}
