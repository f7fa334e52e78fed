"""Basal friction laws of the transient solver, as interchangeable objects.

Every law gives the effective basal friction coefficient μ(h, |u|) = τ_b/(ρ g h cos θ)
through the physics functions of :mod:`pillarflow.physics` (used by the NumPy oracle), its
derivative in |u| (for the implicit friction update), its static value μ_s(h) (the
yield threshold that holds a layer at rest) and a ``kernel_spec`` — an integer code and a
parameter vector — read by the numba kernels, which evaluate the same formula in scalar
form (the tests assert that both agree).

Laws are chosen by name from the CLI or a file with :func:`make_friction`; a bad name
lists the valid choices.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .._validate import check_range, scalar
from ..errors import ParameterError
from ..params import PAPER, ModelParams
from ..physics import bagnold_inertial_number, mu_of_i, tan_theta_stop
from ..physics.friction_laws import coulomb_mu, pouliquen_forterre_mu, voellmy_mu

# integer codes read by the numba kernels
MU_I, POULIQUEN_FORTERRE, COULOMB, VOELLMY = 0, 1, 2, 3


class FrictionLaw(Protocol):
    """What the solver needs from a basal friction law."""

    name: str

    def mu(self, h_m: np.ndarray, speed_m_s: np.ndarray, *, theta_rad: float, g_m_s2: float,
           chi_d: np.ndarray) -> np.ndarray: ...

    def dmu_dspeed(self, h_m: np.ndarray, speed_m_s: np.ndarray, *, theta_rad: float,
                   g_m_s2: float, chi_d: np.ndarray) -> np.ndarray: ...

    def mu_static(self, h_m: np.ndarray, *, chi_d: np.ndarray) -> np.ndarray: ...

    def kernel_spec(self) -> tuple[int, np.ndarray]: ...


@dataclass(frozen=True, slots=True)
class MuIFriction:
    """μ(I) of the paper (Jop et al. 2006; paper Eq. 4) with the basal inertial number of a
    Bagnold profile, I_b = 5 |u| d / (2 √(φ g h³ cos θ)).

    At rest μ_s = μ1 = tan θ1: a layer is held when its driving is below μ1 g h cos θ.
    """

    mu1: float
    mu2: float
    i0: float
    grain_diameter_m: float
    phi: float
    name: str = "mu_i"

    @classmethod
    def from_params(cls, params: ModelParams = PAPER) -> MuIFriction:
        f = params.friction
        return cls(mu1=f.mu1, mu2=f.mu2, i0=f.i0, grain_diameter_m=params.grains.diameter_m,
                   phi=params.grains.phi)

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

    def kernel_spec(self):
        return MU_I, np.array([self.mu1, self.mu2, self.i0, self.grain_diameter_m, self.phi])


@dataclass(frozen=True, slots=True)
class PouliquenForterreFriction:
    """μ(h, Fr) of Pouliquen & Forterre (2002), see
    :func:`pillarflow.physics.friction_laws.pouliquen_forterre_mu`.

    Its stopping thickness is the paper's h_stop(θ) (Eq. 1, θ1, θ2, λ); optionally with the
    forest-shifted tan θ1(χ) = tan θ1(0) + α χ D d (``alpha`` > 0; note that the forest drag
    β χ h D of the solver then also acts — choose one or document both). A layer thinner
    than h_stop(θ) is held at rest (μ_s(h) = tan θ_stop(h)).
    """

    tan_theta1: float
    tan_theta2: float
    lambda_: float
    grain_diameter_m: float
    beta_pf: float = 0.136
    alpha: float = 0.0
    name: str = "pouliquen_forterre"

    @classmethod
    def from_params(cls, params: ModelParams = PAPER, *, beta_pf: float = 0.136,
                    shift_theta1_with_chi: bool = False) -> PouliquenForterreFriction:
        check_range("beta_pf", scalar("beta_pf", beta_pf), 0.0)
        return cls(tan_theta1=params.friction.mu1, tan_theta2=params.friction.mu2,
                   lambda_=params.stopping.lambda_, grain_diameter_m=params.grains.diameter_m,
                   beta_pf=float(beta_pf),
                   alpha=params.stopping.alpha if shift_theta1_with_chi else 0.0)

    def _tan1(self, chi_d):
        # tan θ1(χ) = tan θ1(0) + α χ D d, with chi_d = χ D
        return self.tan_theta1 + self.alpha * np.asarray(chi_d) * self.grain_diameter_m

    def mu(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        fr = speed_m_s / np.sqrt(g_m_s2 * math.cos(theta_rad) * h_m)
        return pouliquen_forterre_mu(h_m, fr, tan_theta1=self._tan1(chi_d),
                                     tan_theta2=self.tan_theta2, lambda_=self.lambda_,
                                     grain_diameter_m=self.grain_diameter_m,
                                     beta_pf=self.beta_pf)

    def dmu_dspeed(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        h = np.asarray(h_m, dtype=float)
        s = np.asarray(speed_m_s, dtype=float)
        fr = s / np.sqrt(g_m_s2 * math.cos(theta_rad) * h)
        ld = self.lambda_ * self.grain_diameter_m
        with np.errstate(divide="ignore", invalid="ignore"):
            hp = h * self.beta_pf / np.maximum(fr, self.beta_pf)
            d = hp / s * ld * (self.tan_theta2 - self._tan1(chi_d)) / (hp + ld) ** 2
        return np.where(fr > self.beta_pf, d, 0.0)

    def mu_static(self, h_m, *, chi_d):
        return tan_theta_stop(h_m, tan_theta1=self._tan1(chi_d), tan_theta2=self.tan_theta2,
                              lambda_=self.lambda_, grain_diameter_m=self.grain_diameter_m)

    def kernel_spec(self):
        return POULIQUEN_FORTERRE, np.array([
            self.tan_theta1, self.tan_theta2, self.lambda_ * self.grain_diameter_m,
            self.beta_pf, self.alpha * self.grain_diameter_m])


@dataclass(frozen=True, slots=True)
class CoulombFriction:
    """Coulomb friction μ = tan δ (Savage & Hutter 1989)."""

    delta_rad: float
    name: str = "coulomb"

    def __post_init__(self) -> None:
        check_range("delta_deg", math.degrees(scalar("delta_rad", self.delta_rad)), 0.0, 90.0,
                    low_inclusive=True)

    @classmethod
    def from_degrees(cls, delta_deg: float) -> CoulombFriction:
        return cls(delta_rad=math.radians(scalar("delta_deg", delta_deg)))

    def mu(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        return coulomb_mu(h_m + 0.0 * speed_m_s, tan_delta=math.tan(self.delta_rad))

    def dmu_dspeed(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        return np.zeros(np.broadcast(h_m, speed_m_s).shape)

    def mu_static(self, h_m, *, chi_d):
        return coulomb_mu(h_m, tan_delta=math.tan(self.delta_rad))

    def kernel_spec(self):
        return COULOMB, np.array([math.tan(self.delta_rad)])


@dataclass(frozen=True, slots=True)
class VoellmyFriction:
    """Voellmy friction τ_b = μ ρ g h cos θ + ρ g |u|²/ξ (see
    :func:`pillarflow.physics.friction_laws.voellmy_mu`)."""

    mu_coulomb: float
    xi_m_s2: float
    name: str = "voellmy"

    def __post_init__(self) -> None:
        check_range("voellmy_mu", scalar("voellmy_mu", self.mu_coulomb), 0.0,
                    low_inclusive=True)
        check_range("voellmy_xi_m_s2", scalar("voellmy_xi_m_s2", self.xi_m_s2), 0.0)

    def mu(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        return voellmy_mu(h_m, speed_m_s, mu=self.mu_coulomb, xi_m_s2=self.xi_m_s2,
                          theta_rad=theta_rad, g_m_s2=g_m_s2)

    def dmu_dspeed(self, h_m, speed_m_s, *, theta_rad, g_m_s2, chi_d):
        return 2.0 * speed_m_s / (self.xi_m_s2 * h_m * math.cos(theta_rad))

    def mu_static(self, h_m, *, chi_d):
        return np.full_like(np.asarray(h_m, dtype=float), self.mu_coulomb)

    def kernel_spec(self):
        return VOELLMY, np.array([self.mu_coulomb, self.xi_m_s2])


class FrictionName(str, enum.Enum):
    """Names of the friction laws accepted by the CLI and :func:`make_friction`."""

    MU_I = "mu_i"
    POULIQUEN_FORTERRE = "pouliquen_forterre"
    COULOMB = "coulomb"
    VOELLMY = "voellmy"

    @classmethod
    def parse(cls, name: str | FrictionName) -> FrictionName:
        try:
            return cls(name)
        except ValueError:
            raise ParameterError(
                f"friction = {name!r} is not a friction law; valid choices: "
                f"{', '.join(m.value for m in cls)}"
            ) from None


def make_friction(
    name: str | FrictionName,
    params: ModelParams = PAPER,
    *,
    coulomb_delta_deg: float | None = None,
    voellmy_mu_coulomb: float | None = None,
    voellmy_xi_m_s2: float = 1000.0,
    beta_pf: float = 0.136,
    shift_theta1_with_chi: bool = False,
) -> FrictionLaw:
    """Build a friction law by name, with defaults taken from ``params``.

    Coulomb and Voellmy default to μ = tan θ1 of the parameters (the friction of a layer
    near arrest); Voellmy's ξ defaults to 1000 m/s² (a common avalanche-code value).
    """
    which = FrictionName.parse(name)
    if which is FrictionName.MU_I:
        return MuIFriction.from_params(params)
    if which is FrictionName.POULIQUEN_FORTERRE:
        return PouliquenForterreFriction.from_params(
            params, beta_pf=beta_pf, shift_theta1_with_chi=shift_theta1_with_chi)
    if which is FrictionName.COULOMB:
        delta = (params.friction.theta1_deg if coulomb_delta_deg is None
                 else coulomb_delta_deg)
        return CoulombFriction.from_degrees(delta)
    mu_c = params.friction.mu1 if voellmy_mu_coulomb is None else voellmy_mu_coulomb
    return VoellmyFriction(mu_coulomb=mu_c, xi_m_s2=voellmy_xi_m_s2)


FRICTION_LAWS = {m.value: m for m in FrictionName}
"""Registry of law names (for tests that run over all of them)."""
