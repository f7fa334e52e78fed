"""Basal friction laws other than μ(I): Pouliquen–Forterre μ(h, Fr), Coulomb, Voellmy.

Each is a pure vectorised function giving the effective basal friction coefficient
μ = τ_b / (ρ g h cos θ). Sources: Pouliquen & Forterre, J. Fluid Mech. 453, 133 (2002)
(hereafter PF02); Voellmy (1955), as used in avalanche codes (e.g. RAMMS); Savage &
Hutter, J. Fluid Mech. 199, 177 (1989) for the Coulomb law.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .rheology import tan_theta_stop


def pouliquen_forterre_mu(
    thickness_m: ArrayLike,
    froude: ArrayLike,
    *,
    tan_theta1: ArrayLike,
    tan_theta2: float,
    lambda_: float,
    grain_diameter_m: float,
    beta_pf: float = 0.136,
) -> np.ndarray:
    """Friction coefficient μ(h, Fr) of Pouliquen & Forterre (2002), without hysteresis.

    .. math::
        \\mu(h, Fr) = \\mu_{stop}\\!\\left(\\frac{\\beta_{PF}\\,h}{\\max(Fr, \\beta_{PF})}\\right),
        \\qquad \\mu_{stop}(h) = \\tan\\theta_{stop}(h)
        = \\frac{(h/d)\\tan\\theta_1 + \\lambda\\tan\\theta_2}{h/d + \\lambda}

    (PF02 Eqs. 2.5–2.7 with L = λd and μ_start = μ_stop, i.e. no start/stop hysteresis).
    For Fr ≥ β_PF a steady uniform layer obeys tan θ = μ(h, Fr), i.e. Fr = β_PF h/h_stop(θ):
    Pouliquen's flow rule U/√(g h cos θ) = β_PF h/h_stop, whose h_stop(θ) is the paper's
    Eq. 1 with θ1, θ2, λ. For Fr < β_PF the friction is μ_stop(h): a layer thinner than
    h_stop(θ) is held at rest. ``froude`` is U/√(g h cos θ).

    Parameters
    ----------
    thickness_m : array_like
        Layer thickness h [m] (> 0).
    froude : array_like
        Froude number Fr = |u|/√(g h cos θ) (≥ 0).
    tan_theta1, tan_theta2 : float or array_like
        tan θ1 (may be θ1(χ) of :func:`~pillarflow.physics.tan_theta1_of_chi`) and tan θ2.
    lambda_ : float
        λ of the stopping law (paper: 1.55).
    grain_diameter_m : float
        d [m].
    beta_pf : float
        β of PF02 (their 0.136 for glass beads; the paper's b ≈ 0.14).

    Examples
    --------
    >>> round(float(pouliquen_forterre_mu(0.0045, 0.0, tan_theta1=0.4, tan_theta2=0.7,
    ...       lambda_=1.5, grain_diameter_m=450e-6)), 6)
    0.43913
    """
    h = np.asarray(thickness_m, dtype=float)
    fr = np.asarray(froude, dtype=float)
    h_eff = h * beta_pf / np.maximum(fr, beta_pf)
    return tan_theta_stop(h_eff, tan_theta1=tan_theta1, tan_theta2=tan_theta2,
                          lambda_=lambda_, grain_diameter_m=grain_diameter_m)


def coulomb_mu(thickness_m: ArrayLike, *, tan_delta: float) -> np.ndarray:
    """Coulomb friction of Savage & Hutter (1989): μ = tan δ, δ the basal friction angle."""
    h = np.asarray(thickness_m, dtype=float)
    return np.full_like(h, float(tan_delta))


def voellmy_mu(
    thickness_m: ArrayLike,
    speed_m_s: ArrayLike,
    *,
    mu: float,
    xi_m_s2: float,
    theta_rad: ArrayLike,
    g_m_s2: float = 9.81,
) -> np.ndarray:
    """Voellmy friction as an effective coefficient.

    The Voellmy basal stress τ_b = μ ρ g h cos θ + ρ g |u|²/ξ (ξ: turbulent friction
    [m/s²]) divided by ρ g h cos θ:

    .. math:: \\mu_{eff} = \\mu + \\frac{|u|^2}{\\xi\\,h\\cos\\theta}
    """
    h = np.asarray(thickness_m, dtype=float)
    s = np.asarray(speed_m_s, dtype=float)
    return mu + s**2 / (xi_m_s2 * h * np.cos(theta_rad))
