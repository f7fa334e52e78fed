"""Coulomb-viscous friction: a Coulomb term plus the basal stress of a laminar viscous film.

.. math::
    \\tau_b = \\mu\\,\\rho g h\\cos\\theta + \\frac{3\\rho\\nu|u|}{h},\\qquad
    \\mu_{eff}(h, |u|) = \\mu + \\frac{3\\nu|u|}{g\\cos\\theta\\,h^2}

The viscous term is the wall stress of a Newtonian film with the parabolic (Nusselt)
profile of depth-averaged speed |u| and kinematic viscosity ν (Bird, Stewart & Lightfoot,
Transport Phenomena, 2nd ed., 2002, §2.2: ū = g sinθ h²/(3ν)); with a Coulomb term it is
a Coulomb-viscous resistance law, one of the forms compared for debris flows by Naef et al.,
Nat. Hazards Earth Syst. Sci. 6, 155 (2006).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .._cubic import ARRESTED, STEADY
from . import _kernels as K
from ._kernels import row_speeds, store_fast
from .registry import FrictionLawBase, LawKernels, Param, register_law

# slots of the parameter vector
MU, NU = 0, 1


def coulomb_viscous_mu(thickness_m: ArrayLike, speed_m_s: ArrayLike, *, mu: float,
                       nu_m2_s: float, theta_rad: ArrayLike, g_m_s2: float = 9.81
                       ) -> np.ndarray:
    """Effective friction coefficient μ + 3ν|u|/(g cosθ h²) (module docstring).

    Examples
    --------
    >>> round(float(coulomb_viscous_mu(0.01, 0.1, mu=0.2, nu_m2_s=1e-3, theta_rad=0.0,
    ...       g_m_s2=10.0)), 12)
    0.5
    """
    h = np.asarray(thickness_m, dtype=float)
    s = np.asarray(speed_m_s, dtype=float)
    return mu + 3.0 * nu_m2_s * s / (g_m_s2 * np.cos(theta_rad) * h * h)


@K.law_kernel
def prefactor(p, h, gc, g):
    """a = 3ν/(g cosθ h²) [s/m], so that μ_eff = μ + a s."""
    return 3.0 * p[NU] / (gc * h * h)


@K.law_kernel
def mu_dmu(p, h, s, a, chid):
    return p[MU] + a * s, a


@K.law_kernel
def mu_static(p, h, chid):
    return p[MU]


@K.law_kernel_inline
def solve_fast(p, h, m, dt, gc, a, chid, beta, cd, s_guess):
    """Closed form: h s + dt τ(s) − m is quadratic in s, with the linear coefficient
    h + dt g cosθ h a and the quadratic dt C_d χD h."""
    tau0 = gc * h * (p[MU] + beta * chid * h)
    return K.quadratic_speed(h, m, dt, tau0, h + dt * gc * h * a, dt * cd * chid * h)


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
class CoulombViscousFriction(FrictionLawBase):
    """Coulomb-viscous friction τ_b = μ ρ g h cos θ + 3 ρ ν |u|/h; μ_s = μ."""

    mu_coulomb: float
    nu_m2_s: float

    name = "coulomb_viscous"
    title = "Coulomb μ plus a laminar viscous film 3ν|u|/h"
    PARAMS = (
        Param("mu", "1", "Coulomb friction coefficient μ (default tan θ1 of the model)",
              lambda mp: mp.friction.mu1, 0.0, low_inclusive=True, field="mu_coulomb"),
        Param("nu_m2_s", "m²/s", "kinematic viscosity ν of the flowing layer", 1e-2, 0.0),
    )
    KERNELS = LawKernels(prefactor, mu_dmu, mu_static, solve_fast, K.newton_speed, solve_row)

    def kernel_params(self) -> np.ndarray:
        return np.array([self.mu_coulomb, self.nu_m2_s], dtype=float)

    def mu(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        return coulomb_viscous_mu(h_m, speed_m_s, mu=self.mu_coulomb, nu_m2_s=self.nu_m2_s,
                                  theta_rad=theta_rad, g_m_s2=g_m_s2)

    def dmu_dspeed(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        h = np.asarray(h_m, dtype=float)
        return 3.0 * self.nu_m2_s / (g_m_s2 * np.cos(theta_rad) * h * h) + 0.0 * np.asarray(
            speed_m_s)

    def mu_static(self, h_m, *, chi_d):
        return np.full_like(np.asarray(h_m, dtype=float), self.mu_coulomb)

    def steady_speed(self, theta_rad, h_m, chi_m2, *, pillar_diameter_m, beta, cd, g_m_s2):
        """Steady uniform speed and state (codes of :data:`pillarflow.steady.STATE_NAMES`).

        The balance tan θ − μ − βχhD − b U − k U² = 0 with b = 3ν/(g cos θ h²) and
        k = C_d χ D/(g cos θ) is quadratic in U; its positive root, in the form without
        cancellation, is U = 2A/(b + √(b² + 4kA)) with A = tan θ − μ − βχhD > 0 (Nusselt's
        U = g sin θ h²/(3ν) at μ = 0, χ = 0); arrested where A ≤ 0; never accelerating.
        """
        th, h, chi = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                           for x in (theta_rad, h_m, chi_m2)))
        gc = g_m_s2 * np.cos(th)
        excess = np.tan(th) - self.mu_coulomb - beta * chi * h * pillar_diameter_m
        b = 3.0 * self.nu_m2_s / (gc * h * h)
        k = cd * chi * pillar_diameter_m / gc
        flowing = excess > 0
        a = np.where(flowing, excess, 0.0)
        u = 2.0 * a / (b + np.sqrt(b * b + 4.0 * k * a))
        return u, np.where(flowing, STEADY, ARRESTED).astype(np.int8)
