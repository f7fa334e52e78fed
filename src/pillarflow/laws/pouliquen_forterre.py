"""Pouliquen–Forterre friction μ(h, Fr), without start/stop hysteresis.

Pouliquen & Forterre, J. Fluid Mech. 453, 133 (2002), Eqs. 2.5–2.7 with μ_start = μ_stop:

.. math::
    \\mu(h, Fr) = \\mu_{stop}\\!\\left(\\frac{\\beta_{PF}\\,h}{\\max(Fr, \\beta_{PF})}\\right),
    \\qquad \\mu_{stop}(h) = \\frac{h \\tan\\theta_1 + L\\tan\\theta_2}{h + L},
    \\quad L = \\lambda d,

Fr = |u|/√(g h cos θ); see :func:`pillarflow.physics.friction_laws.pouliquen_forterre_mu`.
Its stopping thickness is the paper's h_stop(θ) (arXiv:2303.01617 Eq. 1). Optionally
tan θ1(χ) = tan θ1(0) + α χ D d (``alpha_theta1`` > 0: the forest's shift of θ1, paper
Fig. 2 inset; the forest drag β χ h D of the solver then also acts — choose one or
document both).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .._cubic import ACCELERATING, ARRESTED, STEADY, positive_root
from ..errors import ParameterError
from ..physics import tan_theta_stop
from ..physics.friction_laws import pouliquen_forterre_mu
from . import _kernels as K
from .registry import FROM_MODEL, FrictionLawBase, LawKernels, Param, register_law

# slots of the parameter vector: tan θ1(0), tan θ2, L = λ d, β_PF, α d
TAN1, TAN2, LD, BETA_PF, ALPHA_D = range(5)


def _tan_deg(x: float) -> float:
    return math.tan(math.radians(x))


def _deg_atan(x: float) -> float:
    return math.degrees(math.atan(x))


@K.law_kernel
def prefactor(p, h, gc, g):
    """a = Fr/|u| = 1/√(g cosθ h) [s/m]."""
    return 1.0 / math.sqrt(gc * h)


@K.law_kernel
def mu_static(p, h, chid):
    """μ_stop(h) with tan θ1(χ) = tan θ1 + α d χD."""
    t1 = p[TAN1] + p[ALPHA_D] * chid
    return (h * t1 + p[LD] * p[TAN2]) / (h + p[LD])


@K.law_kernel
def mu_dmu(p, h, s, a, chid):
    t1 = p[TAN1] + p[ALPHA_D] * chid
    ld = p[LD]
    t2 = p[TAN2]
    fr = s * a
    if fr <= p[BETA_PF]:
        return (h * t1 + ld * t2) / (h + ld), 0.0
    hp = h * p[BETA_PF] / fr
    r = 1.0 / (hp + ld)
    return (hp * t1 + ld * t2) * r, (hp / s) * ld * (t2 - t1) * (r * r)


@njit(**K.JIT_OPTIONS)
def _steady_froude(b, h, t1, t2, ld, beta_pf, k):
    """Steady Froude number and state of B − μ(h, Fr) − k Fr² = 0 (see steady_speed)."""
    excess = b - (h * t1 + ld * t2) / (h + ld)
    if not excess > 0.0:
        return 0.0, ARRESTED
    if k > 0.0 and k * beta_pf * beta_pf >= excess:
        return math.sqrt(excess / k), STEADY  # on the branch Fr ≤ β_PF, μ = μ_stop(h)
    c = beta_pf * h / ld
    if t1 < t2:
        # one positive root (Descartes), and it lies on Fr > β_PF
        y, state = positive_root(b - t1, t2 - t1, k * c * c)
        return c * y, state
    # tan θ1(χ) ≥ tan θ2 (a forest shift α χ D d ≥ tan θ2 − tan θ1): μ falls with Fr, the
    # bounds of positive_root do not hold, and for A = b − tan θ1 ≤ 0 the cubic has a second
    # positive root below y0 = L/h (off its branch); the flow reaches the one above y0
    y = _froude_above(b - t1, t2 - t1, k * c * c, ld / h)
    return c * y, (STEADY if y < math.inf else ACCELERATING)


@njit(**K.JIT_OPTIONS)
def _froude_above(a_, dmu, kk, y0):
    """Root above y0 of P(y) = K y³ + K y² + (Δμ − A) y − A, where P(y0) < 0 (see
    steady_speed), K > 0 (else inf: accelerating). P is convex on y > 0, so Newton's
    iteration from a point where P > 0 decreases monotonically to it."""
    if not kk > 0.0:
        return math.inf
    b1 = dmu - a_
    y = max(2.0 * y0, 1.0)
    for _ in range(2100):
        if ((kk * y + kk) * y + b1) * y - a_ > 0.0:
            break
        y *= 2.0
    for _ in range(200):
        f = ((kk * y + kk) * y + b1) * y - a_
        df = (3.0 * kk * y + 2.0 * kk) * y + b1
        step = f / df
        y_new = y - step
        if not y_new < y or y_new <= y0:
            return y
        y = y_new
    return y


@njit(**K.JIT_OPTIONS)
def _steady_kernel(theta, h, chi, t1_0, t2, ld, beta_pf, alpha_d, beta, cd, big_d, g,
                   u_out, code_out):
    for j in range(theta.shape[0]):
        c = math.cos(theta[j])
        chid = chi[j] * big_d
        fr, state = _steady_froude(math.tan(theta[j]) - beta * chid * h[j], h[j],
                                   t1_0 + alpha_d * chid, t2, ld, beta_pf, cd * chid * h[j])
        u_out[j] = fr * math.sqrt(g * h[j] * c)
        code_out[j] = state


@register_law
@dataclass(frozen=True, slots=True)
class PouliquenForterreFriction(FrictionLawBase):
    """μ(h, Fr) of Pouliquen & Forterre (2002) (module docstring).

    A layer thinner than h_stop(θ) is held at rest (μ_s(h) = tan θ_stop(h)).
    """

    tan_theta1: float
    tan_theta2: float
    lambda_: float
    grain_diameter_m: float
    beta_pf: float = 0.136
    alpha: float = 0.0

    name = "pouliquen_forterre"
    title = "Pouliquen–Forterre μ(h, Fr) (2002), h_stop of the paper's Eq. 1"
    PARAMS = (
        Param("theta1_deg", "deg", "friction angle θ1 (tan θ1 = μ_stop of thick layers)",
              FROM_MODEL, 0.0, 90.0, field="tan_theta1", to_field=_tan_deg,
              from_field=_deg_atan, model_field=lambda mp: mp.friction.mu1),
        Param("theta2_deg", "deg", "friction angle θ2 (tan θ2 = μ_stop of thin layers)",
              FROM_MODEL, 0.0, 90.0, field="tan_theta2", to_field=_tan_deg,
              from_field=_deg_atan, model_field=lambda mp: mp.friction.mu2),
        Param("lambda", "1", "λ of the stopping law, L = λ d", FROM_MODEL, 0.0,
              field="lambda_"),
        Param("grain_diameter_m", "m", "grain diameter d", FROM_MODEL, 0.0),
        Param("beta_pf", "1", "β of Pouliquen's flow rule Fr = β h/h_stop (PF02: 0.136)",
              0.136, 0.0),
        Param("alpha_theta1", "1", "α of the forest shift tan θ1(χ) = tan θ1 + α χ D d "
              "(0: none; the paper's 10.2)", 0.0, 0.0, low_inclusive=True, field="alpha"),
    )
    KERNELS = LawKernels(prefactor, mu_dmu, mu_static, K.no_fast_solve, K.newton_speed,
                         K.no_fast_row)

    def __post_init__(self) -> None:
        FrictionLawBase.__post_init__(self)
        if not self.tan_theta1 < self.tan_theta2:
            raise ParameterError(
                f"theta1_deg = {_deg_atan(self.tan_theta1):.12g} must be smaller than "
                f"theta2_deg = {_deg_atan(self.tan_theta2):.12g}; valid range: "
                "0 < theta1_deg < theta2_deg < 90")

    @classmethod
    def from_params(cls, params=None, *, beta_pf: float = 0.136,
                    shift_theta1_with_chi: bool = False) -> PouliquenForterreFriction:
        """The law of the model parameters (θ1, θ2, λ, d; α if ``shift_theta1_with_chi``)."""
        from ..params import PAPER

        mp = PAPER if params is None else params
        return cls.from_values(mp, beta_pf=beta_pf,
                               alpha_theta1=mp.stopping.alpha if shift_theta1_with_chi else 0.0)

    def kernel_params(self) -> np.ndarray:
        d = self.grain_diameter_m
        return np.array([self.tan_theta1, self.tan_theta2, self.lambda_ * d, self.beta_pf,
                         self.alpha * d], dtype=float)

    def _tan1(self, chi_d):
        # tan θ1(χ) = tan θ1(0) + α χ D d, with chi_d = χ D
        return self.tan_theta1 + self.alpha * np.asarray(chi_d) * self.grain_diameter_m

    def mu(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        fr = speed_m_s / np.sqrt(g_m_s2 * np.cos(theta_rad) * h_m)
        return pouliquen_forterre_mu(h_m, fr, tan_theta1=self._tan1(chi_d),
                                     tan_theta2=self.tan_theta2, lambda_=self.lambda_,
                                     grain_diameter_m=self.grain_diameter_m,
                                     beta_pf=self.beta_pf)

    def dmu_dspeed(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        h = np.asarray(h_m, dtype=float)
        s = np.asarray(speed_m_s, dtype=float)
        fr = s / np.sqrt(g_m_s2 * np.cos(theta_rad) * h)
        ld = self.lambda_ * self.grain_diameter_m
        with np.errstate(divide="ignore", invalid="ignore"):
            hp = h * self.beta_pf / np.maximum(fr, self.beta_pf)
            d = hp / s * ld * (self.tan_theta2 - self._tan1(chi_d)) / (hp + ld) ** 2
        return np.where(fr > self.beta_pf, d, 0.0)

    def mu_static(self, h_m, *, chi_d):
        return tan_theta_stop(h_m, tan_theta1=self._tan1(chi_d), tan_theta2=self.tan_theta2,
                              lambda_=self.lambda_, grain_diameter_m=self.grain_diameter_m)

    def steady_speed(self, theta_rad, h_m, chi_m2, *, pillar_diameter_m, beta, cd, g_m_s2):
        """Steady uniform speed and state (codes of :data:`pillarflow.steady.STATE_NAMES`).

        In Fr the balance is F(Fr) = B − μ(h, Fr) − k Fr² = 0 with B = tan θ − βχhD and
        k = C_d χ D h (since C_d χ D U²/(g cos θ) = k Fr²). F is non-increasing (μ grows
        with Fr), F(0) = B − μ_stop(h):

        - B ≤ μ_stop(h): arrested (h ≤ h_stop of the effective slope);
        - k β_PF² ≥ B − μ_stop(h) > 0: the root lies on the branch Fr ≤ β_PF where
          μ = μ_stop(h): Fr = √((B − μ_stop(h))/k);
        - otherwise, on Fr > β_PF, multiplying by (β_PF h + L Fr) and writing
          Fr = (β_PF h/L) y gives K y³ + K y² + (Δμ − A) y − A = 0 with A = B − tan θ1,
          Δμ = tan θ2 − tan θ1, K = k β_PF² h²/L²: the μ(I) cubic of
          :mod:`pillarflow._cubic` (one positive root), solved by the same kernel. At
          k = 0 it is Pouliquen's flow rule Fr = β_PF h (B − tan θ1)/(L (tan θ2 − B)),
          i.e. Fr = β_PF h/h_stop(θ) at χ = 0, accelerating where B ≥ tan θ2.

        With the forest shift (``alpha_theta1`` > 0) a dense forest can make
        tan θ1(χ) ≥ tan θ2; μ then falls with Fr (F is no longer monotone) and the state
        reported is the one reached from rest: arrested where B ≤ μ_stop(h) (the layer is
        held), the slow branch as above, else the first root above Fr = β_PF, i.e. the root
        above y0 = L/h of the same cubic (P(y0) < 0; P is convex there; Newton from above),
        and accelerating when k = 0 (μ → tan θ2 < B).
        """
        th, h, chi = np.broadcast_arrays(*(np.asarray(x, dtype=float)
                                           for x in (theta_rad, h_m, chi_m2)))
        shape = th.shape
        th, h, chi = (np.ascontiguousarray(a).reshape(-1) for a in (th, h, chi))
        u = np.empty(th.size)
        code = np.empty(th.size, dtype=np.int8)
        _steady_kernel(th, h, chi, self.tan_theta1,
                       self.tan_theta2, self.lambda_ * self.grain_diameter_m, self.beta_pf,
                       self.alpha * self.grain_diameter_m, beta, cd, pillar_diameter_m,
                       g_m_s2, u, code)
        return u.reshape(shape), code.reshape(shape)
