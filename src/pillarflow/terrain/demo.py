"""The embedded demo case: a generated slope–runout path with a band of forest.

``pillarflow simulate terrain --demo`` runs it with no files. The terrain is a "hockey
stick" like AvaFrame's ``in3Utils.generateTopo`` (HS): a slope whose inclination falls
smoothly from θ_top to flat around the transition, cut by a parabolic channel across the
slope so the flow stays on the axis. Along the path s (the x axis, eastwards, downhill)

.. math::
    \\tan\\theta(s) = \\tfrac12 \\tan\\theta_{top}\\,(1 - \\tanh((s - s_t)/w)),\\qquad
    z(s, y) = z_0 - \\int_0^s \\tan\\theta\\,ds' + c\\,y^2,

with the integral in closed form,
:math:`\\int_0^s = \\tfrac12\\tan\\theta_{top}\\,[s - w\\ln\\cosh((s-s_t)/w)
+ w\\ln\\cosh(s_t/w)]`.

The release is an ellipse 1 m thick near the top; the forest a band across the lower
track, 800 stems/ha of 0.25 m trunks (n D = 0.02 m⁻¹, the middle of the Norwegian path's
0.01–0.04 m⁻¹). Values are round numbers chosen for a short run, not a real site.
"""

from __future__ import annotations

import math

import numpy as np

from .rasters import Grid, Raster

LENGTH_M = 1600.0
WIDTH_M = 400.0
CELL_SIZE_M = 10.0
THETA_TOP_DEG = 35.0
TRANSITION_S_M = 800.0
TRANSITION_WIDTH_M = 250.0
CHANNEL_RISE_M = 30.0       # rise of the channel banks at y = ±WIDTH/2
RELEASE_CENTRE_S_M = 200.0
RELEASE_HALF_AXES_M = (60.0, 80.0)   # along, across
RELEASE_THICKNESS_M = 1.0
FOREST_BAND_S_M = (560.0, 760.0)
FOREST_STEMS_PER_HA = 800.0
FOREST_DIAMETER_M = 0.25
TOP_ELEVATION_M = 1200.0


def _grid(cell_size_m: float) -> Grid:
    ncols = int(round(LENGTH_M / cell_size_m))
    nrows = int(round(WIDTH_M / cell_size_m))
    return Grid(nrows, ncols, float(cell_size_m), 0.0, WIDTH_M / 2, None)


def _coords(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    s = grid.x_centres_m()[None, :]
    y = grid.y_centres_m()[:, None]
    return s, y


def _log_cosh(u: np.ndarray) -> np.ndarray:
    return np.logaddexp(u, -u) - math.log(2.0)


def path_elevation_m(s_m: np.ndarray) -> np.ndarray:
    """Elevation of the path's axis z(s) [m] (closed form of the module's integral)."""
    s = np.asarray(s_m, dtype=float)
    t = math.tan(math.radians(THETA_TOP_DEG))
    w, st = TRANSITION_WIDTH_M, TRANSITION_S_M
    drop = 0.5 * t * (s - w * _log_cosh((s - st) / w) + w * _log_cosh(np.asarray(-st / w)))
    return TOP_ELEVATION_M - drop


def demo_inputs(cell_size_m: float | None = None) -> tuple[Raster, Raster]:
    """The demo's terrain and release thickness rasters (cell size default 10 m)."""
    grid = _grid(CELL_SIZE_M if cell_size_m is None else cell_size_m)
    s, y = _coords(grid)
    c = CHANNEL_RISE_M / (WIDTH_M / 2) ** 2
    z = path_elevation_m(s) + c * y**2
    a, b = RELEASE_HALF_AXES_M
    inside = ((s - RELEASE_CENTRE_S_M) / a) ** 2 + (y / b) ** 2 <= 1.0
    rel = np.where(inside, RELEASE_THICKNESS_M, 0.0)
    return Raster(np.ascontiguousarray(z), grid, "demo terrain"), Raster(rel, grid, "demo release")


def demo_forest(grid: Grid) -> tuple[np.ndarray, np.ndarray]:
    """Stems per m² and diameters [m] of the demo's forest band on ``grid``."""
    s, y = _coords(grid)
    band = (s >= FOREST_BAND_S_M[0]) & (s <= FOREST_BAND_S_M[1]) & np.ones_like(y, bool)
    n = np.where(band, FOREST_STEMS_PER_HA / 1e4, 0.0)
    d = np.where(band, FOREST_DIAMETER_M, 0.0)
    return n, d
