"""Forests on a terrain: drag-law presets, tree breakage and detrainment (parameters).

The drag of the stems per unit bed area, opposing the motion (paper Eq. 6 with the pillar
density χ → the stem density n and D the trunk diameter):

.. math:: \\tau_f = \\rho\\, n_b D\\,(\\beta\\, g\\cos\\theta\\, h^2 + C_d\\, h_e\\, |u|^2),
    \\qquad h_e = \\min(h, h_{cap}),

with n_b = n cos θ the stems per unit *bed* area (a forest map gives n per unit map area:
a bed patch of area A projects to A cos θ on the map). See ``docs/terrain.md`` for the
presets and their mapping to MoT-Voellmy and AvaFrame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import check_range, scalar
from ..errors import ParameterError


@dataclass(frozen=True, slots=True, kw_only=True)
class ForestDrag:
    """Coefficients of the forest drag τ_f/ρ = n_b D (β g cosθ h² + C_d min(h, h_cap) |u|²).

    Parameters
    ----------
    beta : float
        Quasi-static coefficient β [-] (≥ 0).
    cd : float
        Inertial coefficient C_d [-] (≥ 0).
    h_cap_m : float
        Height above which the stems take no inertial drag [m] (inf: none).
    name : str
        Preset name (for the record).
    """

    beta: float
    cd: float
    h_cap_m: float = math.inf
    name: str = "custom"

    def __post_init__(self) -> None:
        check_range("forest_drag.beta", scalar("beta", self.beta), 0.0, low_inclusive=True)
        check_range("forest_drag.cd", scalar("cd", self.cd), 0.0, low_inclusive=True)
        if not (self.h_cap_m > 0):
            raise ParameterError(f"forest_drag.h_cap_m = {self.h_cap_m!r}; valid: > 0 m")


PAPER_DRAG = ForestDrag(beta=1.5, cd=3.0, name="paper")
"""The paper's lab drag law (β = 1.5 ± 0.1, C_d = 3 ± 1; arXiv:2303.01617 Sec. III)."""

MOT_VOELLMY_CD_TREE = 1.0
"""Drag coefficient c_D of one stem assumed for the ``mot-voellmy`` preset."""

MOT_VOELLMY_DRAG = ForestDrag(beta=1.25, cd=0.5 * MOT_VOELLMY_CD_TREE, name="mot-voellmy")
"""MoT-Voellmy's forest terms (NGI; as stated in issue #13): Δμ = 1.25 cosθ nD h added to
Voellmy's μ and Δk = ½ c_D cosθ nD h added to its k = g/ξ, with n per unit map area.
Since τ_f/ρ = Δμ g cosθ h + Δk |u|² must equal n_b D (β g cosθ h² + C_d h |u|²) with
n_b = n cos θ, the mapping is exact: β = 1.25, C_d = ½ c_D (c_D = 1 here)."""

AVAFRAME_CW = 0.5
AVAFRAME_H_RES_M = 10.0
AVAFRAME_DRAG = ForestDrag(beta=0.0, cd=0.5 * AVAFRAME_CW, h_cap_m=AVAFRAME_H_RES_M,
                           name="avaframe")
"""The resistance-area drag of AvaFrame com1DFA's documentation before version 2.1: a lumped
τ_res/ρ = cRes·min(h, hRes)·|u|² with cRes = ½ c_w n D (c_w = 0.5, hRes = 10 m), i.e. no
h² term: β = 0, C_d = ½ c_w, h_cap = hRes; n D from the forest map.

AvaFrame 2.1 (``com1DFACfg.ini``, ``ResistanceModel = default``) applies instead
τ_res = ρ cResH |u|² with cResH = 0.01, independent of h, n and D, only where
6 < |u| < 40 m/s and 0.6 < h < 10 m, with detrainment (K = 5) below those thresholds. That
form is emulated exactly for the side-by-side comparison with
``ForestDrag(beta=0, cd=1, h_cap_m=h_c)`` and n D = cResH/(h_c cos θ) over the resistance
area (``benchmarks/avaframe_compare.py``, ``docs/terrain_avaframe.md``); for the forest of
that comparison this preset's drag is about 0.14 × AvaFrame 2.1's."""

DRAG_PRESETS = {d.name: d for d in (PAPER_DRAG, MOT_VOELLMY_DRAG, AVAFRAME_DRAG)}


def parse_drag(drag: str | ForestDrag) -> ForestDrag:
    """A :class:`ForestDrag` from itself or a preset name (``paper``, ``mot-voellmy``,
    ``avaframe``)."""
    if isinstance(drag, ForestDrag):
        return drag
    try:
        return DRAG_PRESETS[str(drag)]
    except KeyError:
        raise ParameterError(f"drag = {drag!r} is not a forest-drag preset; valid choices: "
                             f"{', '.join(DRAG_PRESETS)}") from None


@dataclass(frozen=True, slots=True, kw_only=True)
class Breakage:
    """Tree breakage: a cell's stems break when the bending moment of the flow on a stem,
    M = ½ ρ |u|² D h² (a drag ρ C_d D h |u|²/2 with C_d = 2 acting at h/2), exceeds the
    moment of rupture of the trunk, M_r = σ_r π D³/32 (σ_r the modulus of rupture of the
    wood). Broken stems stop braking (the cell's forest drag is 0 afterwards).

    Parameters
    ----------
    modulus_of_rupture_pa : float
        σ_r [Pa] (> 0). Green Norway spruce: about 35–45 MPa (Wood Handbook, USDA FPL
        2010, Table 5-3b, green wood); the default 40 MPa.
    """

    modulus_of_rupture_pa: float = 40e6

    def __post_init__(self) -> None:
        check_range("breakage.modulus_of_rupture_pa",
                    scalar("modulus_of_rupture_pa", self.modulus_of_rupture_pa), 0.0)


@dataclass(frozen=True, slots=True, kw_only=True)
class Detrainment:
    """Detrainment of snow by the stems (Feistl et al. 2014, J. Glaciol. 60(219), 124–138):
    in forest cells, dh/dt = −K/(ρ |u|) while the flow moves (capped by the thickness there),
    the mass left behind carries its momentum out of the flow.

    Parameters
    ----------
    k_pa : float
        K [Pa] (> 0).
    """

    k_pa: float

    def __post_init__(self) -> None:
        check_range("detrainment.k_pa", scalar("k_pa", self.k_pa), 0.0)


def forest_nd(shape: tuple[int, int], *, nd_per_m=None, stems_per_m2=None,
              tree_diameter_m=None) -> tuple[np.ndarray, np.ndarray | None]:
    """The map-area n D [1/m] of each cell and the trunk diameter D [m] (None if unknown).

    Give either ``nd_per_m`` (n D, with an optional ``tree_diameter_m`` for breakage) or
    ``stems_per_m2`` and ``tree_diameter_m`` (each a scalar or an (ny, nx) raster). NaN in a
    forest raster means no forest there.
    """
    def field(name, value):
        a = np.asarray(value, dtype=float)
        if a.ndim == 0:
            a = np.full(shape, float(a))
        if a.shape != shape:
            raise ParameterError(f"{name} has shape {a.shape}; expected the terrain's {shape}")
        a = np.where(np.isnan(a), 0.0, a)
        if not np.all(np.isfinite(a)) or np.any(a < 0):
            bad = a[~(np.isfinite(a) & (a >= 0))][0]
            raise ParameterError(f"{name} contains {bad!r}; valid: finite values >= 0")
        return a

    diam = None if tree_diameter_m is None else field("tree_diameter_m", tree_diameter_m)
    if nd_per_m is not None:
        if stems_per_m2 is not None:
            raise ParameterError("give forest_nd_per_m or forest_stems_per_m2, not both")
        return np.ascontiguousarray(field("forest_nd_per_m", nd_per_m)), diam
    if stems_per_m2 is None:
        return np.zeros(shape), diam
    if diam is None:
        raise ParameterError("forest_stems_per_m2 needs tree_diameter_m")
    n = field("forest_stems_per_m2", stems_per_m2)
    return np.ascontiguousarray(n * diam), diam
