"""Mitigation: how dense a forest must be to cut a flow by a chosen factor.

The paper's discussion (arXiv:2303.01617, Sec. IV): the forest matters when its term
βχhD is comparable with tan θ − tan θ1 or tan θ2 − tan θ; at θ midway (both differences
≈ 0.17) a forest term of one fifth of that cuts the flux to 2/3, which needs
χ_c ≈ 0.02/(hD): 0.2 cm⁻² for D = 2 mm, h ≈ 5 mm, and 0.1 m⁻² for trees of D ≈ 0.2 m in
a flow of h ≈ 1 m.

With C_d = 0 the flux ratio r = Q(χ)/Q(0) at fixed θ and h follows from Eq. 7 alone:
with A0 = tan θ − tan θ1, B0 = tan θ2 − tan θ and s = βχhD,

.. math:: r = \\frac{(A_0 - s)\\,B_0}{A_0\\,(B_0 + s)}
    \\quad\\Longleftrightarrow\\quad
    s = \\frac{A_0 B_0 (1-r)}{B_0 + r A_0},

independent of the grain size, so it transposes from the lab to a forest unchanged. With
C_d > 0 the ratio depends on the scale and the critical density is found by a bracketed
root search on the exact steady solution.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

from scipy.optimize import brentq

from ._validate import check_range, scalar
from .errors import ParameterError, PillarflowWarning
from .params import PAPER, PER_CM2, RANGES, ModelParams
from .physics import spacing_from_chi
from .steady import flux_ratio, solve_steady


def forest_term(chi_m2: float, h_m: float, *, params: ModelParams = PAPER) -> float:
    """The forest's share of the friction budget, βχhD (dimensionless)."""
    return params.drag.beta * chi_m2 * h_m * params.drag.pillar_diameter_m


def noninertial_forest_term_for_ratio(theta_rad: float, ratio: float, *,
                                      params: ModelParams = PAPER) -> float:
    """Forest term s = βχhD that gives the flux ratio ``ratio`` when C_d = 0 (see module)."""
    a0 = math.tan(theta_rad) - params.friction.mu1
    b0 = params.friction.mu2 - math.tan(theta_rad)
    return a0 * b0 * (1.0 - ratio) / (b0 + ratio * a0)


M2_PER_HECTARE = 1.0e4
"""Square metres in one hectare (χ in m⁻² × M2_PER_HECTARE = stems per hectare)."""


@dataclass(frozen=True, slots=True)
class CriticalDensity:
    """The forest needed for a target flux ratio Q(χ)/Q(0) (SI, plus lab units)."""

    chi_m2: float
    target_ratio: float
    theta_deg: float
    h_m: float
    pillar_diameter_m: float
    inertial: bool
    forest_term: float

    @property
    def chi_per_cm2(self) -> float:
        return self.chi_m2 / PER_CM2

    @property
    def spacing_m(self) -> float:
        """Spacing Δ = χ^{-1/2} of the square lattice with this density."""
        return float(spacing_from_chi(self.chi_m2))

    @property
    def stems_per_hectare(self) -> float:
        """χ_c in stems (trunks) per hectare, the forester's unit: 1 ha = 10⁴ m²."""
        return self.chi_m2 * M2_PER_HECTARE

    @property
    def trees_per_hectare(self) -> float:
        """Alias of :attr:`stems_per_hectare`."""
        return self.stems_per_hectare

    def to_dict(self) -> dict[str, float | bool]:
        return {
            "chi_c_m2": self.chi_m2,
            "chi_c_per_cm2": self.chi_per_cm2,
            "spacing_m": self.spacing_m,
            "chi_c_stems_per_ha": self.stems_per_hectare,
            "trees_per_hectare": self.trees_per_hectare,
            "target_ratio": self.target_ratio,
            "theta_deg": self.theta_deg,
            "h_m": self.h_m,
            "pillar_diameter_m": self.pillar_diameter_m,
            "inertial": self.inertial,
            "forest_term": self.forest_term,
        }


def critical_density(
    theta_rad: float,
    h_m: float,
    target_ratio: float,
    *,
    params: ModelParams = PAPER,
    inertial: bool = True,
) -> CriticalDensity:
    """Pillar density χ_c [m⁻²] at which the steady flux falls to ``target_ratio`` × bare.

    Parameters
    ----------
    theta_rad : float
        Slope θ [rad]; the bare incline must flow steadily there (θ1 < θ < θ2).
    h_m : float
        Flow thickness h [m] (held fixed, as in the paper's discussion).
    target_ratio : float
        Wanted Q(χ)/Q(0), 0 < r < 1 (the paper's example: 2/3).
    params : ModelParams
        Parameters; ``params.drag.pillar_diameter_m`` is the tree or pillar diameter.
    inertial : bool
        Include the C_d term (default); ``False`` uses the closed form with C_d = 0.

    Examples
    --------
    Trees of 0.2 m in a 1 m deep flow, θ midway in tan between θ1 and θ2, C_d = 0
    (paper Sec. IV: ≈ 0.1 m⁻², one tree every ≈ 3 m):

    >>> import math, dataclasses
    >>> from pillarflow.params import PAPER
    >>> p = PAPER.replace(pillar_diameter_m=0.2)
    >>> t = math.atan((PAPER.friction.mu1 + PAPER.friction.mu2) / 2)
    >>> round(critical_density(t, 1.0, 2 / 3, params=p, inertial=False).chi_m2, 3)
    0.112
    """
    theta = float(check_range("theta_rad", scalar("theta_rad", theta_rad), 0.0, math.pi / 2))
    h = float(check_range("h_m", scalar("h_m", h_m), 0.0, RANGES["h_m"][1], high_inclusive=True))
    r = float(check_range("target_ratio", scalar("target_ratio", target_ratio), 0.0, 1.0))
    fr = params.friction
    if not fr.mu1 < math.tan(theta) < fr.mu2:
        raise ParameterError(
            f"theta_deg = {math.degrees(theta):.6g} gives no steady flow on the bare incline; "
            f"valid range: {fr.theta1_deg:.6g} < theta_deg < {fr.theta2_deg:.6g}"
        )
    big_d = params.drag.pillar_diameter_m
    beta = params.drag.beta
    if not inertial or params.drag.cd == 0:
        if beta == 0:
            raise ParameterError("beta = 0 with cd = 0: no forest density reduces the flux")
        s = noninertial_forest_term_for_ratio(theta, r, params=params)
        chi = s / (beta * h * big_d)
    else:
        chi = _inertial_critical_density(theta, h, r, params)
    if chi * big_d**2 >= 1.0:
        raise ParameterError(
            f"target_ratio = {r!r} would need pillars that overlap (chi D^2 = {chi * big_d**2:.3g}"
            " >= 1); valid range: a larger target_ratio"
        )
    return CriticalDensity(chi, r, math.degrees(theta), h, big_d, bool(inertial and
                           params.drag.cd > 0), forest_term(chi, h, params=params))


FROUDE_WARN = 5.0
"""Bare-incline Froude number above which the inertial estimate gets a warning."""


def _inertial_critical_density(theta: float, h: float, r: float, params: ModelParams) -> float:
    bare_sol = solve_steady(theta, h, 0.0, params=params)
    bare = float(bare_sol.Q_tilde)
    if float(bare_sol.Fr) > FROUDE_WARN:
        warnings.warn(
            f"the bare-incline flow has Fr = {float(bare_sol.Fr):.3g} with these grains "
            f"(d = {params.grains.diameter_m:g} m) at h = {h:g} m, far outside the dense regime "
            "the paper fitted; the inertial critical density depends on it strongly. Use "
            "inertial=False (the paper's transposition) or grain parameters of the field "
            "material.", PillarflowWarning, stacklevel=3)
    big_d = params.drag.pillar_diameter_m
    chi_max = (1.0 - 1e-12) / big_d**2
    if params.drag.beta > 0:
        chi_max = min(chi_max, (math.tan(theta) - params.friction.mu1)
                      / (params.drag.beta * h * big_d))

    def excess(chi: float) -> float:
        return float(solve_steady(theta, h, chi, params=params).Q_tilde) / bare - r

    if excess(chi_max) > 0:
        raise ParameterError(
            f"target_ratio = {r!r} is not reached by any non-overlapping forest "
            f"(ratio at densest = {excess(chi_max) + r:.4g})"
        )
    return float(brentq(excess, 0.0, chi_max, xtol=1e-14, rtol=1e-13, maxiter=200))


def flux_ratio_point(theta_rad: float, h_m: float, chi_m2: float, *,
                     params: ModelParams = PAPER) -> float:
    """Q(χ)/Q(0) at one point (convenience over :func:`pillarflow.steady.flux_ratio`)."""
    point = [scalar(n, v) for n, v in (("theta_rad", theta_rad), ("h_m", h_m), ("chi_m2", chi_m2))]
    return float(flux_ratio(*point, params=params))
