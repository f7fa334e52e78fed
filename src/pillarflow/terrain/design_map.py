"""``design`` on a forest map: the flux cut each cell's forest gives, and where it falls short.

Per cell of a terrain with a forest map, for a flow of given depth h: the local slope
θ = arctan |∇z| (central differences of the DEM, :func:`numpy.gradient`), the stems per
unit *bed* area n_b = n cos θ (n per map area, as the inventory gives it), and the steady
flux ratio at fixed h of the paper's model with C_d = 0 (its Eq. 7; the transposition of
:mod:`pillarflow.design`, independent of the grain size):

.. math::
    A_0 = \\tan\\theta - \\tan\\theta_1,\\quad B_0 = \\tan\\theta_2 - \\tan\\theta,\\quad
    s = \\beta\\, n_b h D,\\qquad
    r = \\frac{Q(n)}{Q(0)} = \\frac{(A_0 - s)\\,B_0}{A_0\\,(B_0 + s)}\\ (s < A_0),\\quad
    r = 0\\ (s \\ge A_0,\\ \\text{arrest}).

The forest a cell needs for a target ratio r_t follows by inverting it,
:math:`s_c = A_0 B_0 (1 - r_t)/(B_0 + r_t A_0)`, i.e.
n_c = s_c/(β h D cos θ) per map area (reported in stems per hectare), with D the cell's
trunk diameter (or ``design_diameter_m`` where the map has no trees). The ratio is defined
only where the bare slope carries a steady flow, θ1 < θ < θ2: below θ1 the bare flow stops
by itself, above θ2 it accelerates (no steady state without inertial drag); those cells are
NODATA in the ratio and counted apart.

Defaults: the paper's lab angles θ1 = 22.2°, θ2 = 36.6° and β = 1.5 (arXiv:2303.01617),
which is the paper's own transposition to trees; give the angles of the field material
where they are known.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from .rasters import Grid, write_raster

BELOW_THETA1, STEADY, ABOVE_THETA2 = 1, 0, 2
"""Codes of the ``regime`` raster."""


@dataclass(frozen=True, slots=True)
class DesignMap:
    """Per-cell design rasters (row 0 north) and their summary; see the module."""

    grid: Grid
    slope_deg: np.ndarray
    regime: np.ndarray
    flux_ratio: np.ndarray
    required_stems_per_ha: np.ndarray
    stems_per_ha: np.ndarray
    deficit_stems_per_ha: np.ndarray
    forest_mask: np.ndarray
    target_ratio: float
    h_m: float
    theta1_deg: float = 22.2
    theta2_deg: float = 36.6

    def summary(self) -> dict[str, Any]:
        """Areas [m²] that partition the map, and the same partition inside the forest.

        ``area_m2 = below_theta1_area_m2 + steady_area_m2 + above_theta2_area_m2`` and
        ``steady_area_m2 = meets_target_area_m2 + short_of_target_area_m2`` (every cell
        with a steady bare flow, forested or not: outside the forest "short" means the
        stems it would need); ``forest_area_m2`` splits the same way into the ``forest_*``
        keys. ``area_partition`` states both sums in words.
        """
        a = self.grid.cell_area_m2
        steady = self.regime == STEADY
        below = self.regime == BELOW_THETA1
        above = self.regime == ABOVE_THETA2
        f = self.forest_mask
        meets = steady & (self.flux_ratio <= self.target_ratio)
        short = steady & ~meets
        ratios = self.flux_ratio[steady & f]

        def area(m: np.ndarray) -> float:
            return float(a * np.count_nonzero(m))

        return {
            "target_ratio": self.target_ratio, "h_m": self.h_m,
            "area_m2": float(a * self.regime.size),
            "below_theta1_area_m2": area(below),
            "steady_area_m2": area(steady),
            "above_theta2_area_m2": area(above),
            "meets_target_area_m2": area(meets),
            "short_of_target_area_m2": area(short),
            "forest_area_m2": area(f),
            "forest_below_theta1_area_m2": area(below & f),
            "forest_above_theta2_area_m2": area(above & f),
            "forest_meets_target_area_m2": area(meets & f),
            "short_of_target_forest_area_m2": area(short & f),
            "area_partition": (
                "area_m2 = below_theta1_area_m2 + steady_area_m2 + above_theta2_area_m2; "
                "steady_area_m2 = meets_target_area_m2 + short_of_target_area_m2 (forested "
                "or not); forest_area_m2 = forest_below_theta1_area_m2 + "
                "forest_meets_target_area_m2 + short_of_target_forest_area_m2 + "
                "forest_above_theta2_area_m2"),
            "median_flux_ratio_in_forest": float(np.median(ratios)) if ratios.size else None,
            "median_deficit_stems_per_ha": (float(np.median(self.deficit_stems_per_ha[short]))
                                            if short.any() else None),
        }

    def summary_text(self) -> str:
        """The summary in words, areas in km², each total with the parts that make it."""
        d = self.summary()

        def km2(k: str) -> str:
            return f"{d[k] / 1e6:.3g} km²"

        med = d["median_deficit_stems_per_ha"]
        return (
            f"map {km2('area_m2')} = {km2('below_theta1_area_m2')} below θ1 = "
            f"{self.theta1_deg:g}° (flows stop without forest) + {km2('steady_area_m2')} "
            f"steady + {km2('above_theta2_area_m2')} above θ2 = {self.theta2_deg:g}° (no "
            f"steady flow: forest cannot hold); steady {km2('steady_area_m2')} = "
            f"{km2('meets_target_area_m2')} meeting Q/Q0 <= {self.target_ratio:g} + "
            f"{km2('short_of_target_area_m2')} short of it (median "
            f"{0 if med is None else med:.4g} stems/ha missing); forest "
            f"{km2('forest_area_m2')} = {km2('forest_below_theta1_area_m2')} below θ1 + "
            f"{km2('forest_meets_target_area_m2')} meeting + "
            f"{km2('short_of_target_forest_area_m2')} short + "
            f"{km2('forest_above_theta2_area_m2')} above θ2")


def slope_rad(elevation_m: np.ndarray, cell_size_m: float) -> np.ndarray:
    """Local slope angle θ = arctan |∇z| (central differences, one-sided at the edges)."""
    dz_dy, dz_dx = np.gradient(np.asarray(elevation_m, float), cell_size_m)
    return np.arctan(np.hypot(dz_dx, dz_dy))


def flux_ratio_map(theta_rad: np.ndarray, stems_per_m2: np.ndarray, diameter_m: np.ndarray,
                   h_m: float, *, theta1_deg: float = 22.2, theta2_deg: float = 36.6,
                   beta: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """Q(n)/Q(0) per cell and the regime code (see the module); NaN outside θ1 < θ < θ2."""
    t = np.tan(theta_rad)
    mu1, mu2 = math.tan(math.radians(theta1_deg)), math.tan(math.radians(theta2_deg))
    a0, b0 = t - mu1, mu2 - t
    s = beta * stems_per_m2 * np.cos(theta_rad) * h_m * diameter_m
    regime = np.where(a0 <= 0, BELOW_THETA1, np.where(b0 <= 0, ABOVE_THETA2, STEADY))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(s < a0, (a0 - s) * b0 / (a0 * (b0 + s)), 0.0)
    return np.where(regime == STEADY, r, np.nan), regime


def required_stems_per_m2(theta_rad: np.ndarray, diameter_m: np.ndarray, h_m: float,
                          target_ratio: float, *, theta1_deg: float = 22.2,
                          theta2_deg: float = 36.6, beta: float = 1.5) -> np.ndarray:
    """Stems per m² of map for the flux ratio ``target_ratio`` (NaN outside θ1 < θ < θ2)."""
    t = np.tan(theta_rad)
    mu1, mu2 = math.tan(math.radians(theta1_deg)), math.tan(math.radians(theta2_deg))
    a0, b0 = t - mu1, mu2 - t
    r = target_ratio
    with np.errstate(divide="ignore", invalid="ignore"):
        s_c = a0 * b0 * (1.0 - r) / (b0 + r * a0)
        n = s_c / (beta * h_m * diameter_m * np.cos(theta_rad))
    return np.where((a0 > 0) & (b0 > 0), n, np.nan)


def design_map(elevation_m: np.ndarray, grid: Grid, stems_per_m2: np.ndarray,
               diameter_m: np.ndarray, *, h_m: float, target_ratio: float,
               design_diameter_m: float | None = None, theta1_deg: float = 22.2,
               theta2_deg: float = 36.6, beta: float = 1.5) -> DesignMap:
    """The design rasters of a forest map (see the module).

    Parameters
    ----------
    elevation_m : ndarray
        Terrain [m] on ``grid``.
    stems_per_m2, diameter_m : ndarray
        Stems per m² of map and trunk diameter [m] (0 where no forest).
    h_m : float
        Flow depth (bed-normal) [m], > 0.
    target_ratio : float
        Wanted Q(forest)/Q(bare), 0 < r < 1.
    design_diameter_m : float, optional
        Trunk diameter assumed where the map has no trees (default: the median diameter of
        the forest).
    theta1_deg, theta2_deg, beta : float
        Friction angles and the quasi-static drag coefficient (paper defaults).
    """
    if not (h_m > 0 and math.isfinite(h_m)):
        raise ParameterError(f"h_m = {h_m!r} is out of range; valid range: h_m > 0")
    if not 0 < target_ratio < 1:
        raise ParameterError(f"target_ratio = {target_ratio!r} is out of range; valid range: "
                             "0 < target_ratio < 1")
    if not 0 < theta1_deg < theta2_deg < 90:
        raise ParameterError(f"theta1_deg = {theta1_deg!r}, theta2_deg = {theta2_deg!r}; "
                             "valid range: 0 < theta1_deg < theta2_deg < 90")
    if not beta > 0:
        raise ParameterError(f"beta = {beta!r} is out of range; valid range: beta > 0")
    forest = (stems_per_m2 > 0) & (diameter_m > 0)
    if design_diameter_m is None:
        if not forest.any():
            raise ParameterError("the map has no trees; give --design-diameter-m")
        design_diameter_m = float(np.median(diameter_m[forest]))
    if not design_diameter_m > 0:
        raise ParameterError(f"design_diameter_m = {design_diameter_m!r}; valid range: > 0")
    theta = slope_rad(elevation_m, grid.cell_size_m)
    kw = dict(theta1_deg=theta1_deg, theta2_deg=theta2_deg, beta=beta)
    n = np.where(forest, stems_per_m2, 0.0)
    d = np.where(forest, diameter_m, 0.0)
    ratio, regime = flux_ratio_map(theta, n, d, h_m, **kw)
    d_design = np.where(forest, diameter_m, design_diameter_m)
    need = required_stems_per_m2(theta, d_design, h_m, target_ratio, **kw) * 1e4
    have = n * 1e4
    deficit = np.where(regime == STEADY, np.maximum(need - have, 0.0), np.nan)
    return DesignMap(grid=grid, slope_deg=np.degrees(theta), regime=regime, flux_ratio=ratio,
                     required_stems_per_ha=need, stems_per_ha=have,
                     deficit_stems_per_ha=deficit, forest_mask=forest,
                     target_ratio=float(target_ratio), h_m=float(h_m),
                     theta1_deg=float(theta1_deg), theta2_deg=float(theta2_deg))


RASTER_META = {
    "slope_deg": ("local slope angle theta = arctan |grad z|", "degree"),
    "flux_ratio": ("steady flux ratio Q(forest)/Q(bare) at fixed h (NODATA outside "
                   "theta1 < theta < theta2)", "1"),
    "required_stems_per_ha": ("stems per hectare of map for the target flux ratio", "ha-1"),
    "deficit_stems_per_ha": ("stems per hectare missing for the target flux ratio", "ha-1"),
}
"""Band description and unit (UDUNITS) of each design raster."""


def write_design_map(out: Path, dm: DesignMap, elevation_m: np.ndarray, *,
                     maps: bool = True) -> list[Path]:
    """Rasters (ESRI ASCII + GeoTIFF) and the PNG map of a :class:`DesignMap`."""
    out = Path(out)
    files: list[Path] = []
    for name, (desc, units) in RASTER_META.items():
        for ext in (".asc", ".tif"):
            files.append(write_raster(out / f"{name}{ext}", getattr(dm, name), dm.grid,
                                      description=desc, units=units))
    files.append(write_raster(out / "regime.asc", dm.regime.astype(float), dm.grid))
    if maps:
        files.append(_figure(out / "design_map.png", dm, elevation_m))
    return files


REGIME_STYLE = {
    BELOW_THETA1: ("#9ecae1", "", "θ < θ1 = {t1:g}°: flows stop without forest"),
    ABOVE_THETA2: ("#8c8c8c", "xx", "θ > θ2 = {t2:g}°: no steady flow, forest cannot hold"),
}
"""Colour, hatch and legend text of the cells outside θ1 < θ < θ2."""
MEETS_COLOUR = "#74c476"


def _regime_layer(ax: Any, dm: DesignMap, ext: list[float]) -> list[Any]:
    """Cells outside θ1 < θ < θ2 in their own colours; returns their legend handles."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    handles = []
    x, y = dm.grid.x_centres_m(), dm.grid.y_centres_m()
    for code, (colour, hatch, text) in REGIME_STYLE.items():
        m = dm.regime == code
        if not m.any():
            continue
        ax.imshow(np.ma.masked_where(~m, np.ones(m.shape)), extent=ext, origin="upper",
                  cmap=ListedColormap([colour]), vmin=0, vmax=1, alpha=0.85,
                  interpolation="nearest", zorder=2)
        if hatch:
            ax.contourf(x, y, m.astype(float), levels=[0.5, 1.5], colors="none",
                        hatches=[hatch], zorder=2)
        handles.append(Patch(facecolor=colour, edgecolor="0.2", hatch=hatch, alpha=0.85,
                             label=text.format(t1=dm.theta1_deg, t2=dm.theta2_deg)))
    return handles


def _figure(path: Path, dm: DesignMap, elevation_m: np.ndarray) -> Path:
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from .maps import _extent, base_map, forest_overlay

    aspect = dm.grid.nrows / dm.grid.ncols
    fig = Figure(figsize=(13.0, float(np.clip(4.6 * aspect + 1.6, 3.6, 8.5))), dpi=100,
                 layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    ext = _extent(dm.grid)
    for ax in (ax1, ax2):
        base_map(ax, elevation_m, dm.grid)
    im = ax1.imshow(np.ma.masked_invalid(dm.flux_ratio), extent=ext, origin="upper",
                    cmap="RdYlGn_r", vmin=0, vmax=1, alpha=0.85, interpolation="nearest",
                    zorder=2)
    fig.colorbar(im, ax=ax1, label="Q(forest)/Q(bare)", shrink=0.85)
    ax1.set_title(f"flux ratio of the local forest, h = {dm.h_m:g} m", fontsize=10)
    regimes = _regime_layer(ax1, dm, ext)
    _regime_layer(ax2, dm, ext)
    steady = dm.regime == STEADY
    meets = steady & (dm.flux_ratio <= dm.target_ratio)
    extra = []
    if meets.any():
        ax2.imshow(np.ma.masked_where(~meets, np.ones(meets.shape)), extent=ext,
                   origin="upper", cmap=ListedColormap([MEETS_COLOUR]), vmin=0, vmax=1,
                   alpha=0.85, interpolation="nearest", zorder=2)
        extra.append(Patch(facecolor=MEETS_COLOUR, alpha=0.85,
                           label=f"meets Q/Q0 ≤ {dm.target_ratio:g}"))
    short = np.ma.masked_where(~(steady & ~meets), dm.deficit_stems_per_ha)
    if short.count():
        im2 = ax2.imshow(short, extent=ext, origin="upper", cmap="magma_r", alpha=0.85,
                         interpolation="nearest", zorder=2)
        fig.colorbar(im2, ax=ax2, label="stems/ha missing", shrink=0.85)
    ax2.set_title(f"stems missing for the target Q/Q0 = {dm.target_ratio:g}", fontsize=10)
    forest = []
    for ax in (ax1, ax2):
        forest = forest_overlay(ax, dm.grid, dm.forest_mask)
    fig.legend(handles=regimes + extra + forest, loc="outside lower center",
               ncol=min(4, len(regimes + extra + forest)), fontsize=8, frameon=False)
    fig.savefig(path)
    return path
