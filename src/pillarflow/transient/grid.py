"""Uniform Cartesian grid in slope-aligned coordinates (x down-slope, y across).

Arrays of the solver carry ``NG = 2`` ghost layers on every side (needed by the MUSCL
reconstruction); the interior is ``[NG:NG+ny, NG:NG+nx]``. A 1D run is a grid with
``ny = 1`` and no fluxes across the slope (its single row represents the whole width).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import check_range, scalar
from ..errors import ParameterError

NG = 2
"""Number of ghost layers."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Grid:
    """A grid of ``nx × ny`` cells over ``[0, length_m] × [0, width_m]``.

    Parameters
    ----------
    nx, ny : int
        Cells along and across the slope (``ny = 1`` with ``dims = 1``).
    length_m, width_m : float
        Extent of the plane along x and y [m].
    dims : int
        1 (along-slope only; the row stands for the whole width) or 2.
    x0_m : float
        x of the left (upslope) edge [m].
    """

    nx: int
    ny: int = 1
    length_m: float
    width_m: float
    dims: int = 1
    x0_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("nx", "ny"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise ParameterError(f"{name} = {v!r} must be an integer >= 1")
        if self.dims not in (1, 2):
            raise ParameterError(f"dims = {self.dims!r}; valid choices: 1, 2")
        if self.dims == 1 and self.ny != 1:
            raise ParameterError(f"ny = {self.ny!r} must be 1 when dims = 1")
        check_range("length_m", scalar("length_m", self.length_m), 0.0)
        check_range("width_m", scalar("width_m", self.width_m), 0.0)

    @property
    def dx(self) -> float:
        return self.length_m / self.nx

    @property
    def dy(self) -> float:
        return self.width_m / self.ny

    @property
    def shape(self) -> tuple[int, int]:
        """Shape of a field with ghosts, (ny + 2 NG, nx + 2 NG)."""
        return (self.ny + 2 * NG, self.nx + 2 * NG)

    @property
    def interior(self) -> tuple[slice, slice]:
        return (slice(NG, NG + self.ny), slice(NG, NG + self.nx))

    @property
    def x_m(self) -> np.ndarray:
        """Cell-centre x [m] (interior)."""
        return self.x0_m + (np.arange(self.nx) + 0.5) * self.dx

    @property
    def y_m(self) -> np.ndarray:
        """Cell-centre y [m] (interior)."""
        return (np.arange(self.ny) + 0.5) * self.dy

    @property
    def cell_area_m2(self) -> float:
        return self.dx * self.dy

    @property
    def n_cells(self) -> int:
        return self.nx * self.ny

    def field(self, value: float | np.ndarray = 0.0) -> np.ndarray:
        """A field with ghosts; ``value`` (scalar or interior array) fills the interior."""
        out = np.zeros(self.shape)
        out[self.interior] = np.broadcast_to(np.asarray(value, dtype=float),
                                             (self.ny, self.nx))
        return out
