"""Named flow presets for the terrain solver: a friction law and a flow density.

=================  =========================================  ======  ====================
name               friction                                   ρ       source
=================  =========================================  ======  ====================
``snow``           Voellmy μ = 0.155, ξ = 4000 m/s²           200     AvaFrame com1DFA's
                                                                      default Voellmy
                                                                      configuration (the
                                                                      values of issue #13's
                                                                      contract)
``snow_salm``      Voellmy μ = 0.155, ξ = 1000 m/s²           300     Swiss guideline (Salm,
                                                                      Burkard & Gubler 1990,
                                                                      EISLF Mitt. 47): μ =
                                                                      0.155 for large,
                                                                      extreme avalanches,
                                                                      ξ ≈ 1000 m/s² open
                                                                      slopes; ρ = 300 kg/m³
``glass_beads``    μ(I) of the paper (θ1 = 22.2°, θ2 = 36.6°,  1512    the lab of
                   I0 = 0.35, d = 450 µm, φ = 0.6)                    arXiv:2303.01617
                                                                      (ρ = φ ρ_grain)
=================  =========================================  ======  ====================

The Voellmy values of avalanche practice span μ ≈ 0.155–0.30 and ξ ≈ 400–3000 m/s²
(Salm et al. 1990; the RAMMS::Avalanche manual, WSL-SLF; Christen, Kowalski & Bartelt 2010,
Cold Reg. Sci. Technol. 63, 1–14), chosen by return period, volume and terrain; calibrate
for the site. ``mu_raster`` / ``xi_raster`` of :func:`~pillarflow.terrain.run_terrain`
give them per cell.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ParameterError
from ..params import PAPER
from ..transient.friction import MuIFriction, VoellmyFriction


@dataclass(frozen=True, slots=True)
class FlowPreset:
    """A friction law and a flow density with their source."""

    name: str
    density_kg_m3: float
    source: str
    law: str
    mu: float | None = None
    xi_m_s2: float | None = None

    def friction(self):
        """The friction-law object of the preset."""
        if self.law == "voellmy":
            return VoellmyFriction(mu_coulomb=self.mu, xi_m_s2=self.xi_m_s2)
        return MuIFriction.from_params(PAPER)


PRESETS = {p.name: p for p in (
    FlowPreset("snow", 200.0, "AvaFrame com1DFA default Voellmy configuration", "voellmy",
               0.155, 4000.0),
    FlowPreset("snow_salm", 300.0, "Salm, Burkard & Gubler 1990 (Swiss guideline), large "
               "extreme avalanches on open slopes", "voellmy", 0.155, 1000.0),
    FlowPreset("glass_beads", PAPER.grains.rho_bulk_kg_m3, "arXiv:2303.01617 lab", "mu_i"),
)}


def preset(name: str) -> FlowPreset:
    """A preset by name (``snow``, ``snow_salm``, ``glass_beads``)."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ParameterError(f"preset = {name!r}; valid choices: {', '.join(PRESETS)}") from None
