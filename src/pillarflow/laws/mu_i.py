"""μ(I) friction of the paper with the basal inertial number of a Bagnold profile.

.. math::
    \\mu_b(I_b) = \\mu_1 + \\frac{\\mu_2 - \\mu_1}{1 + I_0/I_b},\\qquad
    I_b = \\frac{5 |u| d}{2\\sqrt{\\phi g h^3 \\cos\\theta}}

(Jop, Forterre & Pouliquen 2006; arXiv:2303.01617 Eq. 3; μ1 = tan θ1, μ2 = tan θ2). At rest
μ_s = μ1: a layer is held while its driving is below μ1 g h cos θ.

The implicit friction speed is the positive root of a cubic (:func:`solve`), tried first by
two branch-free Halley steps (:func:`solve_fast`, vectorised over a row by the transient
kernel). The steady state is the exact cubic root of :mod:`pillarflow._cubic`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _cubic
from ..errors import ParameterError
from ..physics import bagnold_inertial_number, mu_of_i
from . import _kernels as K
from ._kernels import row_speeds, store_fast
from .registry import FROM_MODEL, FrictionLawBase, LawKernels, Param, register_law

# slots of the parameter vector: μ1, μ2, I0, d, φ
MU1, MU2, I0, D, PHI = range(5)


def _tan_deg(x: float) -> float:
    return math.tan(math.radians(x))


def _deg_atan(x: float) -> float:
    return math.degrees(math.atan(x))


@K.law_kernel
def prefactor(p, h, gc, g):
    """a = I_b/|u| = 5 d/(2 √(φ g cosθ h³)) [s/m]."""
    return 2.5 * p[D] / math.sqrt(p[PHI] * gc * h * h * h)


@K.law_kernel
def mu_dmu(p, h, s, a, chid):
    r = 1.0 / (a * s + p[I0])
    dmu = p[MU2] - p[MU1]
    return p[MU1] + dmu * (a * s) * r, dmu * a * p[I0] * (r * r)


@K.law_kernel
def mu_static(p, h, chid):
    return p[MU1]


@K.law_kernel
def _cubic_coefficients(p, h, m, dt, gc, a, chid, beta, cd):
    """τ(0) and the coefficients of the friction cubic of :func:`solve`:
    (τ0, C0, K, c3, c2, c1, c0·I0) with P(s) = c3 s³ + c2 s² + c1 s + C0 I0."""
    mu1 = p[MU1]
    i0 = p[I0]
    tau0 = gc * h * (mu1 + beta * chid * h)
    c0 = dt * tau0 - m
    k = dt * cd * chid * h
    d = dt * gc * h * (p[MU2] - mu1)
    return tau0, c0, k, k * a, k * i0 + h * a, h * i0 + (c0 + d) * a, c0 * i0


@K.law_kernel
def solve(mu_dmu_, mu_static_, p, h, m, dt, gc, a, chid, beta, cd, s_guess):
    """Implicit μ(I) friction speed as the positive root of a cubic (Halley); the law's
    own pieces (first two arguments, the common signature of ``solve``) are not needed.

    h s + dt τ(s) = m with τ = g cosθ h (μ1 + Δμ a s/(a s + I0) + βχD h) + C_d χD h s²,
    multiplied by a s + I0 > 0, is P(s) = K a s³ + (K I0 + h a) s² + (h I0 + (C0 + D) a) s
    + C0 I0 = 0 with K = dt C_d χD h, D = dt g cosθ h Δμ, C0 = dt τ(0) − m < 0 (the cell
    moves): one positive root (Descartes), P < 0 below it and > 0 above, P convex on
    s > 0, and root ≤ −C0/h. Halley's iteration from the warm start (or the bound),
    safeguarded by the sign bracket; it stops when the predicted next correction
    |A| c³ (A = (P''/(2P'))² − P'''/(6P'), c the last step) is below round-off.
    """
    tau0, c0, k, c3, c2, c1, cc = _cubic_coefficients(p, h, m, dt, gc, a, chid, beta, cd)
    if m <= dt * tau0:
        return 0.0
    lo = 0.0
    hi = -c0 / h
    if 0.0 < s_guess < hi:
        s = s_guess
    else:
        s = hi
        if k > 0.0:
            s = min(s, math.sqrt(-c0 / k))
    for _ in range(60):
        f = ((c3 * s + c2) * s + c1) * s + cc
        if f > 0.0:
            hi = s
        elif f < 0.0:
            lo = s
        else:
            return s
        df = (3.0 * c3 * s + 2.0 * c2) * s + c1
        d2 = 6.0 * c3 * s + 2.0 * c2
        den = 2.0 * df * df - f * d2
        if df > 0.0 and den > 0.0:
            c = 2.0 * f * df / den
            s_new = s - c
            if not (lo < s_new < hi):
                s_new = 0.5 * (lo + hi)
                c = 0.0
        else:
            s_new = 0.5 * (lo + hi)
            c = 0.0
        ac = abs(s_new - s)
        if ac <= 1e-14 * s_new or hi - lo <= 1e-16 * hi:
            return s_new
        # predicted next correction |A| c^3 below 1e-16 s: s_new is the root to round-off
        if c != 0.0 and (d2 * d2 + 4.0 * c3 * abs(df)) * (ac * ac * ac) <= 4e-16 * df * df * s_new:
            return s_new
        s = s_new
    return s


@K.law_kernel_inline
def solve_fast(p, h, m, dt, gc, a, chid, beta, cd, s_guess):
    """Branch-free form of :func:`solve`: the same warm start, two unconditional Halley
    steps and its convergence test on the second. ``ok`` is False where a step left the
    bracket or the test failed (the caller then runs :func:`solve`); a stopped cell
    (m ≤ dt τ(0)) gives (0, True)."""
    tau0, c0, k, c3, c2, c1, cc = _cubic_coefficients(p, h, m, dt, gc, a, chid, beta, cd)
    stopped = m <= dt * tau0
    hi = -c0 / h
    s0 = min(hi, math.sqrt(-c0 / k)) if k > 0.0 else hi
    s = s_guess if (0.0 < s_guess) & (s_guess < hi) else s0
    f = ((c3 * s + c2) * s + c1) * s + cc
    df = (3.0 * c3 * s + 2.0 * c2) * s + c1
    d2 = 6.0 * c3 * s + 2.0 * c2
    den = 2.0 * df * df - f * d2
    s1 = s - 2.0 * f * df / den
    good = (df > 0.0) & (den > 0.0) & (0.0 < s1) & (s1 < hi)
    f = ((c3 * s1 + c2) * s1 + c1) * s1 + cc
    df = (3.0 * c3 * s1 + 2.0 * c2) * s1 + c1
    d2 = 6.0 * c3 * s1 + 2.0 * c2
    den = 2.0 * df * df - f * d2
    s2 = s1 - 2.0 * f * df / den
    good = good & (df > 0.0) & (den > 0.0) & (0.0 < s2) & (s2 < hi)
    ac = abs(s2 - s1)
    conv = (ac <= 1e-14 * s2) | ((d2 * d2 + 4.0 * c3 * abs(df)) * (ac * ac * ac)
                                 <= 4e-16 * df * df * s2)
    return (0.0 if stopped else s2), stopped | (good & conv)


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
class MuIFriction(FrictionLawBase):
    """μ(I) of the paper (module docstring); parameters default to the model's."""

    mu1: float
    mu2: float
    i0: float
    grain_diameter_m: float
    phi: float

    name = "mu_i"
    title = "μ(I) of the paper (Eq. 3), basal I_b of a Bagnold profile"
    PARAMS = (
        Param("theta1_deg", "deg", "friction angle θ1, μ1 = tan θ1", FROM_MODEL, 0.0, 90.0,
              field="mu1", to_field=_tan_deg, from_field=_deg_atan,
              model_field=lambda mp: mp.friction.mu1),
        Param("theta2_deg", "deg", "friction angle θ2, μ2 = tan θ2", FROM_MODEL, 0.0, 90.0,
              field="mu2", to_field=_tan_deg, from_field=_deg_atan,
              model_field=lambda mp: mp.friction.mu2),
        Param("i0", "1", "inertial number I0", FROM_MODEL, 0.0),
        Param("grain_diameter_m", "m", "grain diameter d", FROM_MODEL, 0.0),
        Param("phi", "1", "packing fraction φ", FROM_MODEL, 0.0, 1.0),
    )
    KERNELS = LawKernels(prefactor, mu_dmu, mu_static, solve_fast, solve, solve_row)

    def __post_init__(self) -> None:
        FrictionLawBase.__post_init__(self)
        if not self.mu1 < self.mu2:
            raise ParameterError(
                f"theta1_deg = {_deg_atan(self.mu1):.12g} must be smaller than theta2_deg = "
                f"{_deg_atan(self.mu2):.12g}; valid range: 0 < theta1_deg < theta2_deg < 90")

    @classmethod
    def from_params(cls, params=None) -> MuIFriction:
        from ..params import PAPER

        return cls.from_values(PAPER if params is None else params)

    def kernel_params(self) -> np.ndarray:
        return np.array([self.mu1, self.mu2, self.i0, self.grain_diameter_m, self.phi],
                        dtype=float)

    def _a(self, h, theta_rad, g_m_s2):
        # I_b = a |u| with the physics function (a = I_b at |u| = 1)
        return bagnold_inertial_number(1.0, h, theta_rad=theta_rad,
                                       grain_diameter_m=self.grain_diameter_m, phi=self.phi,
                                       g_m_s2=g_m_s2)

    def mu(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        i_b = bagnold_inertial_number(speed_m_s, h_m, theta_rad=theta_rad,
                                      grain_diameter_m=self.grain_diameter_m, phi=self.phi,
                                      g_m_s2=g_m_s2)
        return mu_of_i(i_b, mu1=self.mu1, mu2=self.mu2, i0=self.i0)

    def dmu_dspeed(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        a = self._a(h_m, theta_rad, g_m_s2)
        den = a * speed_m_s + self.i0
        return (self.mu2 - self.mu1) * a * self.i0 / den**2

    def mu_static(self, h_m, *, chi_d):
        return np.full_like(np.asarray(h_m, dtype=float), self.mu1)

    def steady_speed(self, theta_rad, h_m, chi_m2, *, pillar_diameter_m, beta, cd, g_m_s2):
        """Steady uniform speed and state: the exact positive root of the cubic of
        :mod:`pillarflow._cubic` (paper Eq. 6; Eq. 7 at C_d = 0)."""
        th, h, chi = (np.ascontiguousarray(a, dtype=float).reshape(-1) for a in
                      np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                            for x in (theta_rad, h_m, chi_m2))))
        shape = np.broadcast(np.asarray(theta_rad), np.asarray(h_m), np.asarray(chi_m2)).shape
        n = th.size
        u, qt, q, fr, ib = (np.empty(n) for _ in range(5))
        code = np.empty(n, dtype=np.int8)
        _cubic.solve_steady_kernel(th, h, chi, self.mu1, self.mu2 - self.mu1, self.i0, beta,
                                   cd, pillar_diameter_m, self.grain_diameter_m, self.phi,
                                   g_m_s2, 1.0, u, qt, q, fr, ib, code)
        return u.reshape(shape), code.reshape(shape)
