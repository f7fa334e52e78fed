"""Coulomb friction: a constant basal friction coefficient μ = tan δ.

Savage & Hutter, J. Fluid Mech. 199, 177 (1989): τ_b = tan δ ρ g h cos θ, δ the basal
friction angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._cubic import ACCELERATING, ARRESTED, STEADY
from ..physics.friction_laws import coulomb_mu
from . import _kernels as K
from ._kernels import row_speeds, store_fast
from .registry import FrictionLawBase, LawKernels, Param, register_law

# slots of the parameter vector
TAN_DELTA = 0


@K.law_kernel
def prefactor(p, h, gc, g):
    """No speed-independent factor (μ does not depend on h or s)."""
    return 0.0


@K.law_kernel
def mu_dmu(p, h, s, a, chid):
    return p[TAN_DELTA], 0.0


@K.law_kernel
def mu_static(p, h, chid):
    return p[TAN_DELTA]


@K.law_kernel_inline
def solve_fast(p, h, m, dt, gc, a, chid, beta, cd, s_guess):
    """Closed form: with τ(s) = g cosθ h (tan δ + βχD h) + C_d χD h s², quadratic in s."""
    tau0 = gc * h * (p[TAN_DELTA] + beta * chid * h)
    return K.quadratic_speed(h, m, dt, tau0, h, dt * cd * chid * h)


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
class CoulombFriction(FrictionLawBase):
    """Coulomb friction μ = tan δ (Savage & Hutter 1989); μ_s = tan δ."""

    delta_rad: float

    name = "coulomb"
    title = "Coulomb: constant μ = tan δ"
    PARAMS = (
        Param("delta_deg", "deg", "basal friction angle δ (default θ1 of the model)",
              lambda mp: mp.friction.theta1_deg, 0.0, 90.0, low_inclusive=True,
              field="delta_rad", to_field=math.radians, from_field=math.degrees),
    )
    KERNELS = LawKernels(prefactor, mu_dmu, mu_static, solve_fast, K.newton_speed, solve_row)

    @classmethod
    def from_degrees(cls, delta_deg: float) -> CoulombFriction:
        return cls.from_values(delta_deg=delta_deg)

    def kernel_params(self) -> np.ndarray:
        return np.array([math.tan(self.delta_rad)], dtype=float)

    def mu(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        return coulomb_mu(np.asarray(h_m) + 0.0 * np.asarray(speed_m_s),
                          tan_delta=math.tan(self.delta_rad))

    def dmu_dspeed(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        return np.zeros(np.broadcast(h_m, speed_m_s).shape)

    def mu_static(self, h_m, *, chi_d):
        return coulomb_mu(h_m, tan_delta=math.tan(self.delta_rad))

    def steady_speed(self, theta_rad, h_m, chi_m2, *, pillar_diameter_m, beta, cd, g_m_s2):
        """Steady uniform speed and state (codes of :data:`pillarflow.steady.STATE_NAMES`).

        The balance tan θ − tan δ − βχhD − C_d χ D U²/(g cos θ) = 0 has, with an inertial
        forest drag (C_d χ > 0), the root

        .. math:: U = \\sqrt{g\\cos\\theta\\,(\\tan\\theta - \\tan\\delta - \\beta\\chi hD)
                  /(C_d \\chi D)} .

        Without it the friction does not depend on U and a steady state exists only in a
        degenerate sense: where tan θ − tan δ − βχhD ≤ 0 the layer is arrested (U = 0; at
        equality every U balances, and the solver holds a layer at rest there, so 0 is
        reported), where it is > 0 the layer accelerates for ever (U = inf).
        """
        th, h, chi = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                           for x in (theta_rad, h_m, chi_m2)))
        excess = np.tan(th) - math.tan(self.delta_rad) - beta * chi * h * pillar_diameter_m
        k = cd * chi * pillar_diameter_m / (g_m_s2 * np.cos(th))
        flowing = excess > 0
        braked = flowing & (k > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(braked, np.sqrt(excess / np.where(braked, k, 1.0)), 0.0)
        u = np.where(flowing & ~braked, np.inf, u)
        code = np.where(~flowing, ARRESTED, np.where(braked, STEADY, ACCELERATING))
        return u, code.astype(np.int8)
