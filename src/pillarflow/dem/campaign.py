"""The DEM calibration campaign of issue #15: which runs, in which cells, at what cost.

Three groups, each answering one question (``docs/dem.md``, "Campaign plan"):

* ``contacts`` — bare incline (12 d cell, h ≈ 10 d): restitution e beside the rolling
  resistance μ_r = 0.1 as the second contact knob, chosen by the rule of ``docs/dem.md``
  (bare-incline U within 10 % of the paper's beads' μ(I) over 25–31°);
* ``drag`` — steady forest runs at χ = 1 and 0.51 cm⁻² spanning Fr ≈ 0.1–0.8, for a
  β + C_d Fr² fit with ≥ 4 degrees of freedom (h/d = 8 to keep the cells small: a thinner
  layer costs 20 % fewer grains, and the drag law is per unit h², so it is tested at
  another h than the paper's ≈ 10 d);
* ``arrangement`` — at matched χ = 1 cm⁻², h/d = 8, θ = 33°: the aligned lattice (the
  drag group's 33° run), the lattice at 45° (the centred square seen along the slope) and
  random arrangements of two pillars per cell with three seeds.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class CampaignRun:
    """One planned ``pillarflow dem run`` (flags of that command, in its units)."""

    group: str
    theta_deg: float
    h_over_d: float
    chi_per_cm2: float
    arrangement: str = "lattice"
    orientation_deg: float = 0.0
    random_pillars: int = 2
    seed: int = 1
    restitution: float | None = None
    bare_cell_d: float = 12.0

    @property
    def name(self) -> str:
        tag = (f"random_s{self.seed}" if self.arrangement == "random"
               else f"lattice{self.orientation_deg:g}")
        e = "" if self.restitution is None else f"_e{self.restitution:g}"
        return f"{self.group}_th{self.theta_deg:g}_h{self.h_over_d:g}_chi{self.chi_per_cm2:g}" \
               f"_{tag}{e}"

    def flags(self) -> list[str]:
        out = ["--theta-deg", f"{self.theta_deg:g}", "--h-over-d", f"{self.h_over_d:g}",
               "--chi-per-cm2", f"{self.chi_per_cm2:g}"]
        if self.chi_per_cm2 == 0:
            out += ["--bare-cell-d", f"{self.bare_cell_d:g}"]
        elif self.arrangement == "random":
            out += ["--arrangement", "random", "--random-pillars", str(self.random_pillars),
                    "--seed", str(self.seed)]
        elif self.orientation_deg:
            out += ["--orientation-deg", f"{self.orientation_deg:g}"]
        if self.restitution is not None:
            out += ["--restitution", f"{self.restitution:g}"]
        return out


def _drag(theta: float, chi: float) -> CampaignRun:
    return CampaignRun("drag", theta, 8.0, chi)


#: the campaign (``pillarflow dem calibrate --plan`` prints it with its measured cost)
DEFAULT_CAMPAIGN: tuple[CampaignRun, ...] = (
    CampaignRun("contacts", 27.0, 10.0, 0.0, restitution=0.6),
    CampaignRun("contacts", 29.0, 10.0, 0.0, restitution=0.6),
    CampaignRun("contacts", 31.0, 10.0, 0.0, restitution=0.6),
    *(_drag(t, 1.0) for t in (31.0, 33.0, 34.5, 36.0)),
    *(_drag(t, 0.51) for t in (29.0, 32.0)),
    CampaignRun("arrangement", 33.0, 8.0, 1.0, orientation_deg=45.0),
    *(CampaignRun("arrangement", 33.0, 8.0, 1.0, arrangement="random", seed=s)
      for s in (1, 2, 3)),
)
