"""State of the depth-averaged solver: conserved fields h, h u, h v with ghost layers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .grid import Grid


@dataclass(slots=True)
class State:
    """Conserved variables q = (h, h u, h v) of shape (3, ny + 4, nx + 4) [m, m²/s, m²/s]
    and the time [s]. Mutable: the solver advances it in place."""

    grid: Grid
    q: np.ndarray
    time_s: float = 0.0

    @classmethod
    def from_fields(cls, grid: Grid, h_m, u_m_s=0.0, v_m_s=0.0, time_s: float = 0.0) -> State:
        """Build from interior fields (scalars broadcast) of h [m] and velocities [m/s]."""
        h = np.broadcast_to(np.asarray(h_m, dtype=float), (grid.ny, grid.nx))
        if np.any(~np.isfinite(h)) or np.any(h < 0):
            raise ParameterError("h_m must be finite and >= 0 everywhere")
        u = np.broadcast_to(np.asarray(u_m_s, dtype=float), h.shape)
        v = np.broadcast_to(np.asarray(v_m_s, dtype=float), h.shape)
        q = np.zeros((3, *grid.shape))
        q[(0, *grid.interior)] = h
        q[(1, *grid.interior)] = h * u
        q[(2, *grid.interior)] = h * v if grid.dims == 2 else 0.0
        return cls(grid, q, float(time_s))

    @property
    def h_m(self) -> np.ndarray:
        return self.q[(0, *self.grid.interior)]

    @property
    def hu_m2_s(self) -> np.ndarray:
        return self.q[(1, *self.grid.interior)]

    @property
    def hv_m2_s(self) -> np.ndarray:
        return self.q[(2, *self.grid.interior)]

    def velocity(self, h_dry_m: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
        """(u, v) [m/s], zero in dry cells."""
        h = self.h_m
        wet = h > h_dry_m
        safe = np.where(wet, h, 1.0)
        return np.where(wet, self.hu_m2_s / safe, 0.0), np.where(wet, self.hv_m2_s / safe, 0.0)

    def volume_m3(self) -> float:
        """Grains volume on the plane, Σ h dx dy [m³] (1D: the row stands for the width)."""
        return float(np.sum(self.h_m)) * self.grid.cell_area_m2

    def copy(self) -> State:
        return State(self.grid, self.q.copy(), self.time_s)
