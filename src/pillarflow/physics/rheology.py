"""Granular rheology of the layer: μ(I), the basal inertial number, h_stop, flow rule.

Sources: Jop, Forterre & Pouliquen (2006) for μ(I); Pouliquen (1999) for h_stop and the
flow rule; Darbois Texier, Bertho & Gondret, arXiv:2303.01617 (“the paper”), Eqs. 1–4.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def mu_of_i(inertial_number: ArrayLike, *, mu1: float, mu2: float, i0: float) -> np.ndarray:
    """Friction coefficient of the μ(I) law (paper Eq. 3).

    .. math:: \\mu(I) = \\mu_1 + \\frac{\\mu_2-\\mu_1}{1+I_0/I}
              = \\mu_1 + (\\mu_2-\\mu_1)\\frac{I}{I+I_0}

    Parameters
    ----------
    inertial_number : array_like
        Inertial number I ≥ 0 (dimensionless); ``inf`` gives μ2.
    mu1, mu2 : float
        tan θ1 and tan θ2.
    i0 : float
        I0 > 0.

    Examples
    --------
    >>> round(float(mu_of_i(0.35, mu1=0.4, mu2=0.8, i0=0.35)), 12)
    0.6
    """
    i = np.asarray(inertial_number, dtype=float)
    with np.errstate(invalid="ignore"):
        frac = np.where(np.isinf(i), 1.0, i / (i + i0))
    return mu1 + (mu2 - mu1) * frac


def bagnold_inertial_number(
    velocity_m_s: ArrayLike,
    thickness_m: ArrayLike,
    *,
    theta_rad: ArrayLike,
    grain_diameter_m: float,
    phi: float,
    g_m_s2: float = 9.81,
) -> np.ndarray:
    """Inertial number at the base of a Bagnold profile (paper Sec. III).

    With the basal shear rate of a Bagnold profile, γ̇_b = 5U/(2h), and the basal
    pressure P = ρ g h cos θ, ρ = φ ρ_g:

    .. math:: I_b = \\frac{5\\,U d}{2\\sqrt{\\phi g h^3\\cos\\theta}}

    Parameters
    ----------
    velocity_m_s : array_like
        Depth-averaged velocity U [m/s].
    thickness_m : array_like
        Layer thickness h [m], > 0.
    theta_rad : array_like
        Slope θ [rad].
    grain_diameter_m : float
        d [m].
    phi : float
        Packing fraction φ.
    g_m_s2 : float
        g [m/s²].
    """
    u = np.asarray(velocity_m_s, dtype=float)
    h = np.asarray(thickness_m, dtype=float)
    return 5.0 * u * grain_diameter_m / (
        2.0 * np.sqrt(phi * g_m_s2 * h**3 * np.cos(theta_rad))
    )


def tan_theta1_of_chi(
    chi_m2: ArrayLike,
    *,
    tan_theta1_0: float,
    alpha: float,
    pillar_diameter_m: float,
    grain_diameter_m: float,
) -> np.ndarray:
    """Stopping angle θ1 shifted by the forest (paper, Fig. 2 inset).

    .. math:: \\tan\\theta_1(\\chi) = \\tan\\theta_1(0) + \\alpha\\,\\chi D d

    The paper's fit of its four densities gives tan θ1(0) = 0.404 and α = 10.2.
    """
    chi = np.asarray(chi_m2, dtype=float)
    return tan_theta1_0 + alpha * chi * pillar_diameter_m * grain_diameter_m


def hstop(
    theta_rad: ArrayLike,
    *,
    tan_theta1: ArrayLike,
    tan_theta2: float,
    lambda_: float,
    grain_diameter_m: float,
) -> np.ndarray:
    """Stopping thickness of Pouliquen's law (paper Eq. 1) [m].

    .. math:: \\frac{h_{stop}}{d} = \\lambda\\,\\frac{\\tan\\theta_2-\\tan\\theta}
              {\\tan\\theta-\\tan\\theta_1}

    Returns ``inf`` for tan θ ≤ tan θ1 (no flow of any thickness) and 0 for
    tan θ ≥ tan θ2 (no layer stays at rest).
    """
    t = np.tan(np.asarray(theta_rad, dtype=float))
    t1 = np.asarray(tan_theta1, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = lambda_ * (tan_theta2 - t) / (t - t1)
    out = np.where(t <= t1, np.inf, np.where(t >= tan_theta2, 0.0, ratio))
    return out * grain_diameter_m


def tan_theta_stop(
    thickness_m: ArrayLike,
    *,
    tan_theta1: ArrayLike,
    tan_theta2: float,
    lambda_: float,
    grain_diameter_m: float,
) -> np.ndarray:
    """Inverse of :func:`hstop`: the slope at which a layer of thickness h stops.

    .. math:: \\tan\\theta_{stop}(h) = \\frac{(h/d)\\tan\\theta_1 + \\lambda\\tan\\theta_2}
              {h/d + \\lambda}

    This is also μ_stop(h) of Pouliquen & Forterre (2002) with L = λd.
    """
    x = np.asarray(thickness_m, dtype=float) / grain_diameter_m
    t1 = np.asarray(tan_theta1, dtype=float)
    with np.errstate(invalid="ignore"):
        return np.where(np.isinf(x), t1 + 0.0 * x, (x * t1 + lambda_ * tan_theta2) / (x + lambda_))


def flow_rule_velocity(
    thickness_m: ArrayLike,
    hstop_m: ArrayLike,
    *,
    b: float = 0.136,
    g_m_s2: float = 9.81,
) -> np.ndarray:
    """Pouliquen's (1999) flow rule for the depth-averaged velocity [m/s].

    .. math:: \\frac{U}{\\sqrt{g h}} = b\\,\\frac{h}{h_{stop}}

    Hence Q̃ = b (h/d)^{3/2} h/h_stop (the paper's Fig. 5, b ≈ 0.14). Returns 0 for
    h ≤ h_stop is *not* applied: the rule is the one fitted to flowing layers.
    """
    h = np.asarray(thickness_m, dtype=float)
    hs = np.asarray(hstop_m, dtype=float)
    with np.errstate(divide="ignore"):
        return b * np.sqrt(g_m_s2 * h) * h / hs
