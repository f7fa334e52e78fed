"""Frozen, validated parameter objects in SI units.

Angles are stored in radians, lengths in metres, densities in kg/m³ and pillar densities
(number of pillars per unit bed area) in m⁻². Constructors with units in their names
(:meth:`MuI.from_degrees`, :meth:`Forest.from_per_cm2`) convert from the units of the lab.

The laboratory values of Darbois Texier, Bertho & Gondret (arXiv:2303.01617, Sec. II and
III) are the preset :data:`PAPER`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from . import published as _pub
from ._validate import check_range, scalar
from .errors import ParameterError, ParameterTypeError

PER_CM2 = 1.0e4
"""Number of m⁻² in one cm⁻² (χ in cm⁻² × PER_CM2 = χ in m⁻²)."""


#: physical range (low, high, low_inclusive) of every parameter, by its flat name. The
#: bounds hold for any granular flow pillarflow models, from a lab chute of glass beads to a
#: forested avalanche slope; a value outside is an input error, not a regime (a 1e308 m
#: pillar is not a pillar). Checked where the objects are built, so the API and the CLI
#: share them.
RANGES: dict[str, tuple[float, float, bool]] = {
    "grain_diameter_m": (1e-6, 1.0, True),          # 1 µm powders .. 1 m boulders
    "rho_grain_kg_m3": (10.0, 25000.0, True),        # foams .. osmium (22 600 kg/m³)
    "phi": (0.0, 0.7405, False),                     # < π/(3√2), densest sphere packing
    "i0": (0.0, 100.0, False),                       # measured 0.1 .. 1
    "lambda": (0.0, 1e4, False),
    "alpha": (0.0, 1e4, True),
    "beta": (0.0, 1e3, True),
    "cd": (0.0, 1e4, True),
    "pillar_diameter_m": (1e-6, 100.0, True),       # fibres .. bridge piers
    "width_m": (1e-6, 1e5, True),
    "length_m": (1e-6, 1e6, True),
    "g_m_s2": (0.0, 300.0, False),                   # the Sun's surface: 274 m/s²
    "h_m": (0.0, 1e4, False),                        # flow thickness: up to 10 km
}


def _in_range(name: str, value: float) -> float:
    low, high, low_inc = RANGES[name]
    return float(check_range(name, scalar(name, value), low, high, low_inclusive=low_inc,
                             high_inclusive=True))


def _pos(name: str, value: float) -> float:
    if name in RANGES:
        return _in_range(name, value)
    return float(check_range(name, scalar(name, value), 0.0))


def _nonneg(name: str, value: float) -> float:
    if name in RANGES:
        return _in_range(name, value)
    return float(check_range(name, scalar(name, value), 0.0, low_inclusive=True))


@dataclass(frozen=True, slots=True, kw_only=True)
class Grains:
    """The granular material.

    Parameters
    ----------
    diameter_m : float
        Mean grain diameter d [m]. Paper: 450 µm glass beads.
    rho_grain_kg_m3 : float
        Density of the grain material ρ_g [kg/m³]. Paper: 2520.
    phi : float
        Packing (volume) fraction φ of the flowing layer, 0 < φ < 1. Paper: 0.60 ± 0.01.
    """

    diameter_m: float = _pub.GRAIN_DIAMETER_M.value
    rho_grain_kg_m3: float = _pub.RHO_GRAIN_KG_M3.value
    phi: float = _pub.PHI.value

    def __post_init__(self) -> None:
        object.__setattr__(self, "diameter_m", _pos("grain_diameter_m", self.diameter_m))
        object.__setattr__(
            self, "rho_grain_kg_m3", _pos("rho_grain_kg_m3", self.rho_grain_kg_m3)
        )
        object.__setattr__(self, "phi", _in_range("phi", self.phi))

    @property
    def rho_bulk_kg_m3(self) -> float:
        """Bulk density ρ = φ ρ_g [kg/m³] (paper: 1512, rounded there to 1510)."""
        return self.phi * self.rho_grain_kg_m3


@dataclass(frozen=True, slots=True, kw_only=True)
class MuI:
    """The μ(I) basal friction law (Jop, Forterre & Pouliquen 2006; paper Eq. 3).

    .. math:: \\mu_b(I) = \\tan\\theta_1 + \\frac{\\tan\\theta_2-\\tan\\theta_1}{1 + I_0/I}

    Parameters
    ----------
    theta1_rad : float
        Friction angle θ1 of the bare incline, μ at I → 0 [rad], 0 < θ1 < θ2.
        Paper: 22.2°.
    theta2_rad : float
        Friction angle θ2, μ at I → ∞ [rad], θ1 < θ2 < π/2. Paper: 36.6°.
    i0 : float
        Characteristic inertial number I0 (> 0). Paper: 0.35.
    """

    theta1_rad: float = math.radians(_pub.THETA1_DEG[0.0].value)
    theta2_rad: float = math.radians(_pub.THETA2_DEG.value)
    i0: float = _pub.I0.value

    def __post_init__(self) -> None:
        t1 = float(check_range("theta1_deg", math.degrees(scalar("theta1", self.theta1_rad)),
                               0.0, 90.0))
        t2 = float(check_range("theta2_deg", math.degrees(scalar("theta2", self.theta2_rad)),
                               0.0, 90.0))
        if not t1 < t2:
            raise ParameterError(
                f"theta1_deg = {t1!r} must be smaller than theta2_deg = {t2!r}; "
                "valid range: 0 < theta1_deg < theta2_deg < 90"
            )
        object.__setattr__(self, "i0", _pos("i0", self.i0))

    @classmethod
    def from_degrees(cls, *, theta1_deg: float, theta2_deg: float, i0: float) -> MuI:
        """Build from friction angles in degrees."""
        return cls(
            theta1_rad=math.radians(scalar("theta1_deg", theta1_deg)),
            theta2_rad=math.radians(scalar("theta2_deg", theta2_deg)),
            i0=i0,
        )

    @property
    def mu1(self) -> float:
        """μ1 = tan θ1."""
        return math.tan(self.theta1_rad)

    @property
    def mu2(self) -> float:
        """μ2 = tan θ2."""
        return math.tan(self.theta2_rad)

    @property
    def theta1_deg(self) -> float:
        return math.degrees(self.theta1_rad)

    @property
    def theta2_deg(self) -> float:
        return math.degrees(self.theta2_rad)


@dataclass(frozen=True, slots=True, kw_only=True)
class StoppingLaw:
    """Parameters of the stopping thickness h_stop(θ, χ) (paper Eq. 1 and Fig. 2 inset).

    .. math::
        \\frac{h_{stop}}{d} = \\lambda\\,\\frac{\\tan\\theta_2-\\tan\\theta}
        {\\tan\\theta-\\tan\\theta_1(\\chi)},\\qquad
        \\tan\\theta_1(\\chi) = \\tan\\theta_1(0) + \\alpha\\,\\chi D d

    The angles θ1(0) and θ2 are those of :class:`MuI`.

    Parameters
    ----------
    lambda_ : float
        Prefactor λ (> 0). Paper: 1.55.
    alpha : float
        Slope α of tan θ1 against χDd (≥ 0). Paper: 10.2 (“α ≃ 10”).
    """

    lambda_: float = _pub.LAMBDA.value
    alpha: float = _pub.ALPHA.value

    def __post_init__(self) -> None:
        object.__setattr__(self, "lambda_", _pos("lambda", self.lambda_))
        object.__setattr__(self, "alpha", _nonneg("alpha", self.alpha))


@dataclass(frozen=True, slots=True, kw_only=True)
class PillarDrag:
    """Drag of the pillars on the layer (paper Sec. III, force per pillar f_h + f_i).

    .. math:: f = \\beta\\rho g h^2 D\\cos\\theta + C_d\\,\\rho h D U^2

    Parameters
    ----------
    pillar_diameter_m : float
        Pillar (or trunk) diameter D [m]. Paper: 2 mm.
    beta : float
        Quasi-static force coefficient β (≥ 0). Paper: 1.5 ± 0.1.
    cd : float
        Inertial drag coefficient C_d (≥ 0). Paper: 3 ± 1.
    """

    pillar_diameter_m: float = _pub.PILLAR_DIAMETER_M.value
    beta: float = _pub.BETA.value
    cd: float = _pub.CD.value

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "pillar_diameter_m", _pos("pillar_diameter_m", self.pillar_diameter_m)
        )
        object.__setattr__(self, "beta", _nonneg("beta", self.beta))
        object.__setattr__(self, "cd", _nonneg("cd", self.cd))

    @property
    def critical_froude(self) -> float:
        """Fr_c = √(β/C_d), where inertial and quasi-static drag are equal (inf if C_d = 0)."""
        from .physics.forest import critical_froude

        return critical_froude(beta=self.beta, cd=self.cd)


@dataclass(frozen=True, slots=True, kw_only=True)
class Forest:
    """A forest of pillars: a density χ of cylinders of diameter D.

    Parameters
    ----------
    chi_m2 : float
        Number of pillars per unit bed area χ [m⁻²], 0 ≤ χ < 1/D² (no overlap).
    pillar_diameter_m : float
        Pillar diameter D [m].
    """

    chi_m2: float = 0.0
    pillar_diameter_m: float = _pub.PILLAR_DIAMETER_M.value

    def __post_init__(self) -> None:
        d_p = _pos("pillar_diameter_m", self.pillar_diameter_m)
        object.__setattr__(self, "pillar_diameter_m", d_p)
        chi = float(check_range("chi_m2", scalar("chi_m2", self.chi_m2), 0.0, 1.0 / d_p**2,
                                low_inclusive=True))
        object.__setattr__(self, "chi_m2", chi)

    @classmethod
    def from_per_cm2(cls, chi_per_cm2: float,
                    pillar_diameter_m: float = _pub.PILLAR_DIAMETER_M.value) -> Forest:
        """Build from a density in cm⁻² (the paper's unit)."""
        return cls(chi_m2=scalar("chi_per_cm2", chi_per_cm2) * PER_CM2,
                   pillar_diameter_m=pillar_diameter_m)

    @property
    def chi_per_cm2(self) -> float:
        return self.chi_m2 / PER_CM2

    @property
    def spacing_m(self) -> float:
        """Lattice spacing Δ = χ^{-1/2} [m] (inf for no pillars)."""
        return math.inf if self.chi_m2 == 0 else self.chi_m2**-0.5

    @property
    def solid_fraction(self) -> float:
        """Bed-area fraction covered by pillars φ_s = (π/4) χ D²."""
        return math.pi / 4 * self.chi_m2 * self.pillar_diameter_m**2


@dataclass(frozen=True, slots=True, kw_only=True)
class Setup:
    """The incline and gravity.

    Parameters
    ----------
    width_m : float
        Width W of the flow [m] (converts Q̃ into a mass flux). Paper: 0.37 m.
    length_m : float
        Length L of the plane [m]. Paper: 0.50 m.
    g_m_s2 : float
        Gravitational acceleration g [m/s²]. Default 9.81.
    """

    width_m: float = _pub.WIDTH_M.value
    length_m: float = _pub.LENGTH_M.value
    g_m_s2: float = 9.81

    def __post_init__(self) -> None:
        object.__setattr__(self, "width_m", _pos("width_m", self.width_m))
        object.__setattr__(self, "length_m", _pos("length_m", self.length_m))
        object.__setattr__(self, "g_m_s2", _pos("g_m_s2", self.g_m_s2))


@dataclass(frozen=True, slots=True, kw_only=True)
class ModelParams:
    """Everything the steady model needs apart from the point (θ, h, χ)."""

    grains: Grains = field(default_factory=Grains)
    friction: MuI = field(default_factory=MuI)
    stopping: StoppingLaw = field(default_factory=StoppingLaw)
    drag: PillarDrag = field(default_factory=PillarDrag)
    setup: Setup = field(default_factory=Setup)

    def __post_init__(self) -> None:
        for part, cls in (("grains", Grains), ("friction", MuI), ("stopping", StoppingLaw),
                          ("drag", PillarDrag), ("setup", Setup)):
            if not isinstance(getattr(self, part), cls):
                raise ParameterTypeError(f"{part} = {getattr(self, part)!r:.40} is not a "
                                         f"{cls.__name__}")

    def replace(self, **overrides: float) -> ModelParams:
        """A copy with flat, unit-suffixed overrides applied.

        Valid keys are those of :data:`OVERRIDE_KEYS`; any other key raises
        :class:`~pillarflow.errors.ParameterError` listing the valid ones.
        """
        return apply_overrides(self, overrides)

    def to_dict(self) -> dict[str, float]:
        """Flat dictionary with units in the keys (the inverse of :meth:`replace`).

        Built from the one key table :data:`OVERRIDE_KEYS` (angles back to degrees).
        """
        out: dict[str, float] = {}
        for key in OVERRIDE_KEYS:
            part, attr, _ = _OVERRIDES[key]
            value = float(getattr(getattr(self, part), attr))
            out[key] = math.degrees(value) if key.endswith("_deg") else value
        return out


PAPER = ModelParams()
"""The laboratory of the paper: d = 450 µm, ρ_g = 2520 kg/m³, φ = 0.60, θ1 = 22.2°,
θ2 = 36.6°, I0 = 0.35, λ = 1.55, α = 10.2, D = 2 mm, β = 1.5, C_d = 3, W = 0.37 m,
L = 0.50 m, g = 9.81 m/s² (arXiv:2303.01617, Secs. II–III, Fig. 2), read from
:mod:`pillarflow.published`."""

# flat override key -> (sub-object field of ModelParams, attribute, converter)
_OVERRIDES: dict[str, tuple[str, str, object]] = {
    "theta1_deg": ("friction", "theta1_rad", math.radians),
    "theta2_deg": ("friction", "theta2_rad", math.radians),
    "i0": ("friction", "i0", float),
    "lambda": ("stopping", "lambda_", float),
    "lambda_": ("stopping", "lambda_", float),
    "alpha": ("stopping", "alpha", float),
    "beta": ("drag", "beta", float),
    "cd": ("drag", "cd", float),
    "pillar_diameter_m": ("drag", "pillar_diameter_m", float),
    "grain_diameter_m": ("grains", "diameter_m", float),
    "rho_grain_kg_m3": ("grains", "rho_grain_kg_m3", float),
    "phi": ("grains", "phi", float),
    "width_m": ("setup", "width_m", float),
    "length_m": ("setup", "length_m", float),
    "g_m_s2": ("setup", "g_m_s2", float),
}
OVERRIDE_KEYS: tuple[str, ...] = tuple(k for k in _OVERRIDES if k != "lambda_")
"""Names accepted by :meth:`ModelParams.replace` and :func:`pillarflow.predict`."""


def check_params(params: object, name: str = "params") -> ModelParams:
    """``params`` if it is a :class:`ModelParams`, else a ParameterTypeError naming it."""
    if not isinstance(params, ModelParams):
        raise ParameterTypeError(
            f"{name} = {params!r:.40} is not a ModelParams; pass pillarflow.PAPER, "
            "PAPER.replace(...) or a fit result's .params")
    return params


def apply_overrides(params: ModelParams, overrides: dict[str, float]) -> ModelParams:
    """Return ``params`` with flat overrides (see :data:`OVERRIDE_KEYS`) applied."""
    check_params(params)
    changes: dict[str, dict[str, float]] = {}
    for key, value in overrides.items():
        if key not in _OVERRIDES:
            raise ParameterError(
                f"unknown parameter {key!r}; valid parameters: {', '.join(OVERRIDE_KEYS)}"
            )
        if value is None:
            continue
        part, attr, conv = _OVERRIDES[key]
        changes.setdefault(part, {})[attr] = conv(scalar(key, value))  # type: ignore[operator]
    new = {part: dataclasses.replace(getattr(params, part), **attrs)
           for part, attrs in changes.items()}
    return dataclasses.replace(params, **new)
