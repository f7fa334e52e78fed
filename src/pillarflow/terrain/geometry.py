"""Bed geometry of a terrain raster: slope, bed normal and the metric of the projection.

Axis convention (``docs/terrain.md``): arrays are ``(ny, nx)`` with row 0 the northern row
and column 0 the western column, as an ESRI ASCII grid is read. Internally the solver works
in the frame (x, y') with x = east (column index increasing) and y' = south (row index
increasing); the equations are invariant under that reflection, and only magnitudes
(thickness, speed, pressure) leave the solver.

With p = ∇z = (∂z/∂x, ∂z/∂y') (centred differences, one-sided at the edges), the bed normal
has vertical component c = cos θ = 1/√(1 + |p|²). The projected pressure term uses the
tensor (see :mod:`pillarflow.terrain.kernel_numba`)

.. math:: T = (I - c^2\\,p\\,p^T)/c,

the horizontal part of the inverse surface metric divided by c: on a plane inclined by θ
along x, T = diag(cos θ, 1/cos θ).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import check_range, scalar
from ..errors import ParameterError


@dataclass(frozen=True, slots=True)
class BedGeometry:
    """Per-cell and per-face metric arrays of a terrain (all float64, C-contiguous).

    Attributes
    ----------
    z : (ny, nx) elevation [m]
    px, py : (ny, nx) ∂z/∂x (east) and ∂z/∂y' (south) [-]
    cos : (ny, nx) cos θ [-]
    txx, txy, tyy : (ny, nx) the tensor T of each cell [-]
    fx_txx, fx_txy : (ny, nx + 1) T at the x-faces (face i between columns i−1 and i)
    fy_tyy, fy_txy : (ny + 1, nx) T at the y-faces (face j between rows j−1 and j)
    gc3 : (ny, nx) g cos³θ [m/s²]
    sgx, sgy : (ny, nx) √(g cos³θ T_xx), √(g cos³θ T_yy) [√(m)/s]: the celerities over √H
    dpf : (4, ny + 1, nx + 1) jumps of the slope p across the faces, for the centripetal
        bed reaction (``docs/terrain.md``, curvature): [0], [1]: Δp_x, Δp_y across the
        x-faces (p of column i minus p of column i − 1, at [:, :ny, i]); [2], [3]: Δp_y, Δp_x
        across the y-faces (row j minus row j − 1, at [:, j, :nx]); 0 on the domain edge
    """

    dx: float
    z: np.ndarray
    px: np.ndarray
    py: np.ndarray
    cos: np.ndarray
    txx: np.ndarray
    txy: np.ndarray
    tyy: np.ndarray
    fx_txx: np.ndarray
    fx_txy: np.ndarray
    fy_tyy: np.ndarray
    fy_txy: np.ndarray
    gc3: np.ndarray
    sgx: np.ndarray
    sgy: np.ndarray
    dpf: np.ndarray

    @property
    def bed_area_m2(self) -> np.ndarray:
        """Bed (surface) area of each cell, dx²/cos θ [m²]."""
        return self.dx * self.dx / self.cos

    @property
    def slope_deg(self) -> np.ndarray:
        """Local slope angle θ [deg]."""
        return np.degrees(np.arccos(self.cos))


def _faces(a: np.ndarray, axis: int) -> np.ndarray:
    """Face values: the mean of the two cells, the cell's own value on the domain edge."""
    if axis == 1:
        out = np.empty((a.shape[0], a.shape[1] + 1))
        out[:, 1:-1] = 0.5 * (a[:, 1:] + a[:, :-1])
        out[:, 0] = a[:, 0]
        out[:, -1] = a[:, -1]
    else:
        out = np.empty((a.shape[0] + 1, a.shape[1]))
        out[1:-1] = 0.5 * (a[1:] + a[:-1])
        out[0] = a[0]
        out[-1] = a[-1]
    return np.ascontiguousarray(out)


def bed_geometry(elevation_m: np.ndarray, cell_size_m: float, g_m_s2: float = 9.81
                 ) -> BedGeometry:
    """Slope, bed normal and metric tensor of a terrain raster.

    Parameters
    ----------
    elevation_m : array (ny, nx)
        Terrain z [m], row 0 = north. Every value must be finite.
    cell_size_m : float
        dx = dy [m].
    g_m_s2 : float
        Gravitational acceleration [m/s²].
    """
    dx = float(check_range("cell_size_m", scalar("cell_size_m", cell_size_m), 0.0))
    z = np.ascontiguousarray(elevation_m, dtype=float)
    if z.ndim != 2 or min(z.shape) < 2:
        raise ParameterError(f"elevation_m has shape {z.shape}; expected a 2-D raster with "
                             "at least 2 rows and 2 columns")
    if not np.all(np.isfinite(z)):
        r, c = np.argwhere(~np.isfinite(z))[0]
        raise ParameterError(f"elevation_m[{r}, {c}] = {z[r, c]!r}; the terrain must be "
                             "finite everywhere inside the domain")
    dzdr, dzdc = np.gradient(z, dx)
    px = np.ascontiguousarray(dzdc)
    py = np.ascontiguousarray(dzdr)  # row index increasing = south = +y'
    c = 1.0 / np.sqrt(1.0 + px * px + py * py)
    c2 = c * c
    txx = (1.0 - c2 * px * px) / c
    txy = -c2 * px * py / c
    tyy = (1.0 - c2 * py * py) / c
    gc3 = np.ascontiguousarray(g_m_s2 * c2 * c)
    ny, nx = z.shape
    dpf = np.zeros((4, ny + 1, nx + 1))
    dpf[0, :ny, 1:nx] = px[:, 1:] - px[:, :-1]
    dpf[1, :ny, 1:nx] = py[:, 1:] - py[:, :-1]
    dpf[2, 1:ny, :nx] = py[1:] - py[:-1]
    dpf[3, 1:ny, :nx] = px[1:] - px[:-1]
    return BedGeometry(
        dx=dx, z=z, px=px, py=py, cos=np.ascontiguousarray(c), txx=txx, txy=txy, tyy=tyy,
        fx_txx=_faces(txx, 1), fx_txy=_faces(txy, 1), fy_tyy=_faces(tyy, 0),
        fy_txy=_faces(txy, 0), gc3=gc3, sgx=np.sqrt(gc3 * txx), sgy=np.sqrt(gc3 * tyy),
        dpf=dpf)
