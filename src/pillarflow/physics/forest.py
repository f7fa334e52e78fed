"""The forest of pillars: drag per pillar and per bed area, Froude regimes, geometry.

Source: arXiv:2303.01617 Sec. III (f_h = βρgh²D cos θ after Albert et al. 1999; f_i =
C_d ρ h D U²; their sum over χ pillars per unit area; f_i/f_h = (C_d/β) Fr²), and
Sec. II for the lattice geometry.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def quasi_static_drag_per_pillar(
    thickness_m: ArrayLike,
    *,
    theta_rad: ArrayLike,
    beta: float,
    rho_kg_m3: float,
    pillar_diameter_m: float,
    g_m_s2: float = 9.81,
) -> np.ndarray:
    """Hydrostatic-like drag on one pillar [N]: f_h = β ρ g h² D cos θ."""
    h = np.asarray(thickness_m, dtype=float)
    return beta * rho_kg_m3 * g_m_s2 * h**2 * pillar_diameter_m * np.cos(theta_rad)


def inertial_drag_per_pillar(
    thickness_m: ArrayLike,
    velocity_m_s: ArrayLike,
    *,
    cd: float,
    rho_kg_m3: float,
    pillar_diameter_m: float,
) -> np.ndarray:
    """Inertial drag on one pillar [N]: f_i = C_d ρ h D U²."""
    h = np.asarray(thickness_m, dtype=float)
    u = np.asarray(velocity_m_s, dtype=float)
    return cd * rho_kg_m3 * h * pillar_diameter_m * u**2


def forest_drag_per_area(
    thickness_m: ArrayLike,
    velocity_m_s: ArrayLike,
    *,
    chi_m2: ArrayLike,
    theta_rad: ArrayLike,
    beta: float,
    cd: float,
    rho_kg_m3: float,
    pillar_diameter_m: float,
    g_m_s2: float = 9.81,
) -> np.ndarray:
    """Force of the forest per unit bed area [Pa] (paper Eq. 6):

    .. math:: \\tau_f = \\chi\\,(\\beta\\rho g h^2 D\\cos\\theta + C_d\\rho h D U^2)
    """
    chi = np.asarray(chi_m2, dtype=float)
    f_h = quasi_static_drag_per_pillar(
        thickness_m, theta_rad=theta_rad, beta=beta, rho_kg_m3=rho_kg_m3,
        pillar_diameter_m=pillar_diameter_m, g_m_s2=g_m_s2,
    )
    f_i = inertial_drag_per_pillar(
        thickness_m, velocity_m_s, cd=cd, rho_kg_m3=rho_kg_m3,
        pillar_diameter_m=pillar_diameter_m,
    )
    return chi * (f_h + f_i)


def froude_number(
    velocity_m_s: ArrayLike, thickness_m: ArrayLike, *, theta_rad: ArrayLike,
    g_m_s2: float = 9.81,
) -> np.ndarray:
    """Froude number Fr = U / √(g h cos θ)."""
    u = np.asarray(velocity_m_s, dtype=float)
    h = np.asarray(thickness_m, dtype=float)
    return u / np.sqrt(g_m_s2 * h * np.cos(theta_rad))


def drag_regime_ratio(froude: ArrayLike, *, beta: float, cd: float) -> np.ndarray:
    """Ratio of inertial to quasi-static drag, f_i/f_h = (C_d/β) Fr²."""
    fr = np.asarray(froude, dtype=float)
    if cd == 0:
        return np.zeros_like(fr)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.divide(cd, beta) * fr**2 if beta > 0 else np.full_like(fr, np.inf)


def critical_froude(*, beta: float, cd: float) -> float:
    """Froude number at which f_i = f_h: Fr_c = √(β/C_d) (paper: ≈ 0.7)."""
    return float("inf") if cd == 0 else float(np.sqrt(beta / cd))


def chi_from_spacing(spacing_m: ArrayLike) -> np.ndarray:
    """Pillar density χ = 1/Δ² [m⁻²] of a square lattice of spacing Δ."""
    return 1.0 / np.asarray(spacing_m, dtype=float) ** 2


def spacing_from_chi(chi_m2: ArrayLike) -> np.ndarray:
    """Lattice spacing Δ = χ^{-1/2} [m] (inf for χ = 0)."""
    chi = np.asarray(chi_m2, dtype=float)
    with np.errstate(divide="ignore"):
        return 1.0 / np.sqrt(chi)


def solid_fraction(chi_m2: ArrayLike, *, pillar_diameter_m: float) -> np.ndarray:
    """Bed-area fraction covered by pillars, φ_s = (π/4) χ D² (paper Sec. II)."""
    return np.pi / 4 * np.asarray(chi_m2, dtype=float) * pillar_diameter_m**2


def gap_in_grains(
    spacing_m: ArrayLike, *, pillar_diameter_m: float, grain_diameter_m: float
) -> np.ndarray:
    """Number of grains that fit between neighbouring pillars, (Δ − D)/d."""
    return (np.asarray(spacing_m, dtype=float) - pillar_diameter_m) / grain_diameter_m
