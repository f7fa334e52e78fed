"""The published values of the seed paper, each with its quoted error and where it is stated.

B. Darbois Texier, Y. Bertho & P. Gondret, *Downslope granular flow through a forest of
obstacles* (arXiv:2303.01617). This module is the one place where the paper's numbers are
typed: :data:`pillarflow.params.PAPER`, the "published" column of ``pillarflow reproduce``
and the help texts of the CLI read them from here.

Each value is a :class:`PaperValue`: the number in SI units (or the paper's unit where the
name says so, e.g. ``theta2_deg``), the error the paper quotes with it (``None`` where it
quotes none; ``approx`` marks values the paper gives with "≃"), and the place where the
paper states it (section, equation or figure caption). ``tests/unit/test_published.py``
checks every entry against the paper's LaTeX text, and against an independent route where
one exists (a linear fit of the four θ1 for the Fig. 2 inset law, ρ = φ ρ_g, χ = 1/Δ²).
"""

from __future__ import annotations

from dataclasses import dataclass

CITATION = ("B. Darbois Texier, Y. Bertho & P. Gondret, Downslope granular flow through a "
            "forest of obstacles, arXiv:2303.01617")


@dataclass(frozen=True, slots=True)
class PaperValue:
    """One number of the paper.

    Attributes
    ----------
    key : str
        Flat name with its unit (the keys of :meth:`pillarflow.params.ModelParams.to_dict`
        where the value is a model parameter).
    value : float
        The published value, in the unit of ``key`` (SI unless the key says ``_deg``,
        ``_per_cm2``).
    error : float or None
        The uncertainty the paper quotes with the value (same unit), ``None`` if none.
    where : str
        Where the paper states it (section, equation, figure caption).
    symbol : str
        The symbol for people (θ1, C_d, ...).
    approx : bool
        True where the paper writes "≃" (an order of magnitude, not a fit result).
    """

    key: str
    value: float
    error: float | None
    where: str
    symbol: str
    approx: bool = False

    def text(self, digits: str = "g") -> str:
        """``'1.5 ± 0.1'``, ``'≃ 10'`` or ``'0.35'``: the value as the paper quotes it."""
        v = format(self.value, digits)
        if self.error is not None:
            return f"{v} ± {format(self.error, digits)}"
        return f"≃ {v}" if self.approx else v


def _v(key: str, value: float, error: float | None, where: str, symbol: str,
       approx: bool = False) -> PaperValue:
    return PaperValue(key, value, error, where, symbol, approx)


# ------------------------------------------------------------------ the set-up (Sec. II.A)
GRAIN_DIAMETER_M = _v("grain_diameter_m", 450e-6, None, "Sec. II.A", "d")
RHO_GRAIN_KG_M3 = _v("rho_grain_kg_m3", 2520.0, None, "Sec. II.A", "ρ_g")
PHI = _v("phi", 0.60, 0.01, "Sec. II.A", "φ")
RHO_BULK_KG_M3 = _v("rho_bulk_kg_m3", 1510.0, None, "Sec. II.A (φ ρ_g, rounded)", "ρ")
PILLAR_DIAMETER_M = _v("pillar_diameter_m", 2e-3, None, "Sec. II.A", "D")
WIDTH_M = _v("width_m", 0.37, None, "Sec. II.A", "W")
LENGTH_M = _v("length_m", 0.50, None, "Sec. II.A", "L")
H_ACCURACY_M = _v("h_accuracy_m", 0.1e-3, None, "Sec. II.A (laser-sheet thickness)", "δh")
SPACINGS_M = (20e-3, 14e-3, 10e-3)
"""Lattice spacings Δ of the three forests [m] (Sec. II.A); χ = 1/Δ²."""
DENSITIES_PER_CM2 = (0.0, 0.25, 0.51, 1.00)
"""The pillar densities χ of the study [cm⁻²] (Sec. II.A; 0 is the bare plane)."""

# ------------------------------------------------------------- the protocol (Sec. II.A-B)
THICKNESS_SERIES_THETA_DEG = 29.5
"""Slope of the thickness series [deg] (Sec. II.A; Figs. 3b, 6a)."""
THICKNESS_SERIES_H_OVER_D = (5.0, 22.0)
"""Range of h/d of the thickness series (Sec. II.A: 60 experiments)."""
THICKNESS_SERIES_N = 60
SLOPE_SERIES_THETA_DEG = (24.5, 32.5, 0.5)
"""First slope, last slope and step [deg] of the slope series at h ≈ 10 d (Sec. II.A)."""
SLOPE_SERIES_H_OVER_D = 10.0
SLOPE_SERIES_N = 45
MIN_REPEATS = 3
"""Each experiment is repeated at least this many times (Sec. II.B)."""
FIG3A_GATE_MM = 5.5
FIG3A_CHI_PER_CM2 = 0.51
FIG3A_THETA_DEG = (28.0, 32.0, 0.5)
"""Fig. 3a caption: gate H = 5.5 mm, χ = 0.51 cm⁻², nine slopes from 28.0° to 32.0° by 0.5°."""

# ------------------------------------------------------- the stopping law (Sec. II.B, Fig. 2)
THETA1_DEG = {
    0.0: _v("theta1_deg", 22.2, None, "Sec. II.B; Fig. 2 caption", "θ1 (χ = 0)"),
    0.25: _v("theta1_deg", 22.4, None, "Sec. II.B; Fig. 2 caption", "θ1 (χ = 0.25 cm⁻²)"),
    0.51: _v("theta1_deg", 25.0, None, "Sec. II.B; Fig. 2 caption", "θ1 (χ = 0.51 cm⁻²)"),
    1.00: _v("theta1_deg", 26.2, None, "Sec. II.B; Fig. 2 caption", "θ1 (χ = 1.00 cm⁻²)"),
}
"""θ1 fitted per pillar density χ [cm⁻²] with Eq. (1), θ2 and λ held (Fig. 2 caption)."""
THETA2_DEG = _v("theta2_deg", 36.6, None, "Sec. II.B; Fig. 2 caption", "θ2")
LAMBDA = _v("lambda", 1.55, None, "Sec. II.B; Fig. 2 caption", "λ")
TAN_THETA1_0 = _v("tan_theta1_0", 0.404, None, "Fig. 2 caption (inset's linear fit)",
                  "tan θ1(0)")
ALPHA = _v("alpha", 10.2, None, "Fig. 2 caption (inset's linear fit); Sec. II.B: α ≃ 10", "α")
B_POULIQUEN = _v("b", 0.14, None, "Sec. II.B and Fig. 5 caption (Pouliquen 1999)", "b")

# ----------------------------------------------------------------- the model (Sec. III)
I0 = _v("i0", 0.35, None, "Sec. III (fit of Eq. 4 on χ = 0, Fig. 6)", "I0")
BETA = _v("beta", 1.5, 0.1, "Sec. III (fits of Eq. 7, C_d = 0, and Eq. 6, Fig. 6)", "β")
CD = _v("cd", 3.0, 1.0, "Sec. III (fit of Eq. 6, Fig. 6)", "C_d")
FROUDE_CRITICAL = _v("Fr_c", 0.7, None, "Sec. III: Fr_c = (β/C_d)^½", "Fr_c", approx=True)

# ------------------------------------------------------------------ discussion (Sec. IV)
CHI_C_LAB_PER_CM2 = _v("chi_c_per_cm2", 0.2, None,
                       "Sec. IV: χ_c ≃ 0.02/(hD), h ≈ 5 mm, D = 2 mm", "χ_c (lab)")
CHI_C_FOREST_M2 = _v("chi_c_m2", 0.1, None, "Sec. IV: h ~ 1 m, D ~ 0.2 m", "χ_c (forest)")
CHI_C_FOREST_TERM = _v("forest_term", 0.02, None,
                       "Sec. IV: χ_c h D, where βχhD is a fifth of tan θ − tan θ1 at "
                       "θ = (θ1 + θ2)/2", "χ_c h D",
                       approx=True)
FLUX_RATIO_AT_CHI_C = 2.0 / 3.0
"""The flux ratio Q(χ_c)/Q(0) the paper reads at χ_c (Sec. IV: "a factor of two thirds")."""

MODEL_VALUES: tuple[PaperValue, ...] = (
    GRAIN_DIAMETER_M, RHO_GRAIN_KG_M3, PHI, PILLAR_DIAMETER_M, WIDTH_M, LENGTH_M,
    THETA1_DEG[0.0], THETA2_DEG, I0, LAMBDA, ALPHA, BETA, CD,
)
"""The values behind :data:`pillarflow.params.PAPER` (keys of ``ModelParams.to_dict``)."""

ALL_VALUES: tuple[PaperValue, ...] = (
    *MODEL_VALUES, RHO_BULK_KG_M3, H_ACCURACY_M, *(THETA1_DEG[c] for c in (0.25, 0.51, 1.0)),
    TAN_THETA1_0, B_POULIQUEN, FROUDE_CRITICAL, CHI_C_LAB_PER_CM2, CHI_C_FOREST_M2,
    CHI_C_FOREST_TERM,
)
"""Every :class:`PaperValue` of this module."""

BY_KEY: dict[str, PaperValue] = {v.key: v for v in MODEL_VALUES}
"""The model parameters' published values by flat key (``theta1_deg`` is θ1 at χ = 0)."""


def value(key: str) -> float:
    """The published value of the model parameter ``key`` (a key of :data:`BY_KEY`)."""
    return BY_KEY[key].value


def help_text(key: str) -> str:
    """``'(paper: 1.5 ± 0.1)'``: the published value for a CLI help text ('' if none)."""
    v = BY_KEY.get(key)
    return f"(paper: {v.text()})" if v is not None else ""


def reproduce_table() -> dict[str, object]:
    """The published values compared in ``pillarflow reproduce``'s parameter table.

    Keys as in that table (``theta1_deg`` maps χ [cm⁻²] to θ1 [deg]); values floats.
    """
    return {
        "theta2_deg": THETA2_DEG.value, "lambda": LAMBDA.value, "alpha": ALPHA.value,
        "tan_theta1_0": TAN_THETA1_0.value, "I0": I0.value, "beta": BETA.value,
        "cd": CD.value, "b": B_POULIQUEN.value,
        "theta1_deg": {chi: v.value for chi, v in THETA1_DEG.items()},
    }

