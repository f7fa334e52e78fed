"""Voellmy friction: a Coulomb term plus a turbulent drag quadratic in the speed.

Basal stress τ_b = μ ρ g h cos θ + ρ g |u|²/ξ (Voellmy 1955; the form of avalanche codes such
as RAMMS, Christen et al., Cold Reg. Sci. Technol. 63, 1, 2010), i.e. the effective
coefficient

.. math:: \\mu_{eff}(h, |u|) = \\mu + \\frac{|u|^2}{\\xi\\,h\\cos\\theta}

with the Coulomb coefficient μ and the turbulent friction ξ [m/s²].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._cubic import ARRESTED, STEADY
from ..physics.friction_laws import voellmy_mu
from . import _kernels as K
from ._kernels import row_speeds, store_fast
from .registry import FrictionLawBase, LawKernels, Param, register_law

# slots of the parameter vector
MU, XI = 0, 1


@K.law_kernel
def prefactor(p, h, gc, g):
    """a = g/(g cosθ ξ h) [s²/m²], so that μ_eff = μ + a s²."""
    return g / (gc * p[XI] * h)


@K.law_kernel
def mu_dmu(p, h, s, a, chid):
    return p[MU] + a * s * s, 2.0 * a * s


@K.law_kernel
def mu_static(p, h, chid):
    return p[MU]


@K.law_kernel_inline
def solve_fast(p, h, m, dt, gc, a, chid, beta, cd, s_guess):
    """Closed form: τ(s) = g cosθ h (μ + βχD h) + (g cosθ h a + C_d χD h) s² is quadratic."""
    tau0 = gc * h * (p[MU] + beta * chid * h)
    return K.quadratic_speed(h, m, dt, tau0, h, dt * (gc * h * a + cd * chid * h))


@K.law_kernel
def solve_row(p, hn_b, mx_b, my_b, uo, vo, chid, fac_b, ok_b, n, h_dry, dt, gc, g, beta, cd):
    """:func:`solve_fast` over the n cells of a row (1-D views), warm-started from the speed
    before the step; the loop is here so that the solve is inlined and vectorised. Writes
    the factor s h/|m| and the accepted flags (:func:`~pillarflow.laws._kernels.store_fast`);
    returns the number of cells left to :func:`solve`."""
    nbad = 0
    for t in range(n):
        h = hn_b[t]
        m, s_guess = row_speeds(mx_b[t], my_b[t], uo[t], vo[t])
        s, ok = solve_fast(p, h, m, dt, gc, prefactor(p, h, gc, g), chid[t], beta, cd,
                           s_guess)
        nbad += store_fast(fac_b, ok_b, t, s, ok, h, m, h_dry)
    return nbad


@register_law
@dataclass(frozen=True, slots=True)
class VoellmyFriction(FrictionLawBase):
    """Voellmy friction τ_b = μ ρ g h cos θ + ρ g |u|²/ξ (module docstring).

    A layer at rest is held while its driving is below μ g h cos θ (μ_s = μ).
    """

    mu_coulomb: float
    xi_m_s2: float

    name = "voellmy"
    title = "Voellmy: Coulomb μ plus turbulent drag g|u|²/ξ"
    PARAMS = (
        Param("mu", "1", "Coulomb friction coefficient μ (default tan θ1 of the model)",
              lambda mp: mp.friction.mu1, 0.0, low_inclusive=True, field="mu_coulomb"),
        Param("xi_m_s2", "m/s²", "turbulent friction ξ", 1000.0, 0.0),
    )
    KERNELS = LawKernels(prefactor, mu_dmu, mu_static, solve_fast, K.newton_speed, solve_row)

    def kernel_params(self) -> np.ndarray:
        return np.array([self.mu_coulomb, self.xi_m_s2], dtype=float)

    def mu(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        return voellmy_mu(h_m, speed_m_s, mu=self.mu_coulomb, xi_m_s2=self.xi_m_s2,
                          theta_rad=theta_rad, g_m_s2=g_m_s2)

    def dmu_dspeed(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        return 2.0 * np.asarray(speed_m_s) / (self.xi_m_s2 * np.asarray(h_m)
                                              * np.cos(theta_rad))

    def mu_static(self, h_m, *, chi_d):
        return np.full_like(np.asarray(h_m, dtype=float), self.mu_coulomb)

    def steady_speed(self, theta_rad, h_m, chi_m2, *, pillar_diameter_m, beta, cd, g_m_s2):
        """Steady uniform speed and state (codes of :data:`pillarflow.steady.STATE_NAMES`).

        The balance tan θ − μ_eff − βχhD − C_d χ D U²/(g cos θ) = 0 (paper Eq. 6 with μ_b
        replaced by μ_eff) is linear in U²:

        .. math:: U^2 = \\frac{\\cos\\theta\\,(\\tan\\theta - \\mu - \\beta\\chi h D)}
                  {1/(\\xi h) + C_d \\chi D / g}

        (at χ = 0: U = √(ξ h cos θ (tan θ − μ)), the classical Voellmy speed). Arrested
        (U = 0) where the numerator is ≤ 0; never accelerating (ξ is finite).
        """
        th, h, chi = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                           for x in (theta_rad, h_m, chi_m2)))
        c = np.cos(th)
        excess = np.tan(th) - self.mu_coulomb - beta * chi * h * pillar_diameter_m
        den = 1.0 / (self.xi_m_s2 * h) + cd * chi * pillar_diameter_m / g_m_s2
        flowing = excess > 0
        u = np.sqrt(np.where(flowing, c * excess / den, 0.0))
        code = np.where(flowing, STEADY, ARRESTED).astype(np.int8)
        return u, code
