"""Names for people: a variable name with its unit suffix (``runout_m``) → "Runout (m)".

The house convention of every figure: a quantity's name, then its unit in parentheses,
``θ (°)``, ``runout (m)``, ``Q = dM/dt (kg/s)``; dimensionless quantities carry no unit.
"""

from __future__ import annotations

import re

KNOWN = {
    "runout_m": "Runout (m)",
    "affected_area_m2": "Affected area (m²)",
    "max_speed_m_s": "Max speed (m/s)",
    "max_pressure_kPa": "Max pressure (kPa)",
    "max_thickness_m": "Max thickness (m)",
    "deposit_volume_m3": "Deposit volume (m³)",
    "t_stop_s": "Time at the stop (s)",
    "mass_balance_rel_error": "Relative mass-balance error",
    "Q_tilde": "Q̃ (dimensionless flux)",
    "Q_plateau_kg_s": "Plateau flux Q (kg/s)",
    "U_m_s": "Mean speed U (m/s)",
    "Fr": "Froude number Fr",
    "flux_ratio": "Flux ratio Q(forest)/Q(bare)",
    "h_center_over_d": "Centre thickness h/d",
    "deposit_kg": "Deposit (kg)",
    "theta_deg": "Slope θ (°)",
    "theta1_deg": "θ1 (°)",
    "theta2_deg": "θ2 (°)",
    "delta_deg": "δ (°)",
    "chi_per_cm2": "Stem density χ (cm⁻²)",
    "chi_scale": "Stem density scale",
    "release_scale": "Release scale",
    "release_thickness_m": "Release thickness (m)",
    "forest_scale": "Forest (n D) scale",
    "mu": "Voellmy μ",
    "xi_m_s2": "Voellmy ξ (m/s²)",
    "beta": "Drag β",
    "cd": "Drag C_d",
    "h_over_d": "h/d",
}
"""Names whose label is not read off the suffix alone."""

UNITS = (
    ("_per_cm2", "cm⁻²"), ("_per_ha", "1/ha"), ("_per_m2", "m⁻²"), ("_per_m", "1/m"),
    ("_kg_m3", "kg/m³"), ("_kg_s", "kg/s"), ("_m_s2", "m/s²"), ("_m2_s", "m²/s"),
    ("_m_s", "m/s"), ("_m2", "m²"), ("_m3", "m³"), ("_kPa", "kPa"), ("_pa", "Pa"),
    ("_Pa", "Pa"), ("_deg", "°"), ("_kg", "kg"), ("_cm", "cm"), ("_mm", "mm"),
    ("_m", "m"), ("_s", "s"), ("_J", "J"),
)
"""Unit suffixes of names at the boundary (longest first) and how a figure writes them."""


def label(name: str) -> str:
    """The axis or title label of a variable name: ``runout_m`` → ``Runout (m)``.

    Areas of a probability map (``area_pressure_gt_1kPa_m2``) read ``Area with pressure
    > 1 kPa (m²)``.
    """
    if name in KNOWN:
        return KNOWN[name]
    m = re.fullmatch(r"area_(.+)_gt_(.+)_m2", name)
    if m:
        return f"Area with {m.group(1).replace('_', ' ')} > {threshold(m.group(2))} (m²)"
    for suffix, unit in UNITS:
        if name.endswith(suffix) and len(name) > len(suffix):
            words = name[: -len(suffix)].replace("_", " ")
            return f"{words[:1].upper()}{words[1:]} ({unit})"
    words = name.replace("_", " ")
    return words[:1].upper() + words[1:]


def threshold(text: str) -> str:
    """``1kPa`` → ``1 kPa``, ``50cm`` → ``50 cm``, ``5d`` → ``5 d``."""
    m = re.fullmatch(r"([0-9.]+)([A-Za-zμ]*)", text)
    return f"{m.group(1)} {m.group(2)}".strip() if m else text.replace("_", " ")


def probability_title(lab: str) -> str:
    """``pressure_gt_30kPa`` → ``P(peak pressure > 30 kPa)``."""
    if "_gt_" in lab:
        what, thr = lab.split("_gt_", 1)
        what = {"pressure": "peak pressure", "thickness": "peak thickness",
                "h": "peak thickness h"}.get(what, what.replace("_", " "))
        return f"P({what} > {threshold(thr)})"
    return f"P({lab.replace('_', ' ')})"


__all__ = ["label", "probability_title", "threshold"]
