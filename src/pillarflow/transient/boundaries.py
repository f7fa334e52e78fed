"""Boundary conditions: kinds, the four sides of the plane, ghost-cell filling (NumPy).

Kinds: ``periodic``; ``wall`` (reflective: mirror h, negate the normal momentum);
``outflow`` (zero-gradient, transmissive: the foot of the plane, where grains fall onto the
scale); ``inflow`` (upslope only: a prescribed mass and momentum flux through the face, the
gate of the reservoir; a reflective wall when the flux is zero). The numba kernels fill
ghosts with the same rules (:func:`pillarflow.transient.numerics_numba.fill_ghosts`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from .._enums import parse_enum
from ..errors import ParameterError
from .grid import NG


class BC(enum.IntEnum):
    """Boundary kinds (integer codes read by the kernels)."""

    PERIODIC = 0
    WALL = 1
    OUTFLOW = 2
    INFLOW = 3

    @classmethod
    def parse(cls, name: str | BC) -> BC:
        return parse_enum(cls, name, "boundary")


@dataclass(frozen=True, slots=True, kw_only=True)
class Boundaries:
    """Kinds of the four sides: x_lo (upslope), x_hi (foot), y_lo, y_hi (side walls)."""

    x_lo: BC = BC.WALL
    x_hi: BC = BC.OUTFLOW
    y_lo: BC = BC.WALL
    y_hi: BC = BC.WALL

    def __post_init__(self) -> None:
        for side in ("x_lo", "x_hi", "y_lo", "y_hi"):
            object.__setattr__(self, side, BC.parse(getattr(self, side)))
        if BC.INFLOW in (self.x_hi, self.y_lo, self.y_hi):
            raise ParameterError("inflow is only available on the upslope side x_lo")
        if (self.x_lo is BC.PERIODIC) != (self.x_hi is BC.PERIODIC):
            raise ParameterError("x_lo and x_hi must both be periodic or neither")
        if (self.y_lo is BC.PERIODIC) != (self.y_hi is BC.PERIODIC):
            raise ParameterError("y_lo and y_hi must both be periodic or neither")

    @classmethod
    def periodic(cls) -> Boundaries:
        return cls(x_lo=BC.PERIODIC, x_hi=BC.PERIODIC, y_lo=BC.PERIODIC, y_hi=BC.PERIODIC)

    @classmethod
    def closed(cls) -> Boundaries:
        return cls(x_lo=BC.WALL, x_hi=BC.WALL, y_lo=BC.WALL, y_hi=BC.WALL)

    def codes(self) -> np.ndarray:
        return np.array([self.x_lo, self.x_hi, self.y_lo, self.y_hi], dtype=np.int64)


def _side_x(a: np.ndarray, kind: int, lo: bool, negate: bool, nx: int) -> None:
    for k in range(NG):
        if lo:
            dst = NG - 1 - k
            # interior cells only, also for nx < NG (mirror / wrap within the interior)
            src = {BC.PERIODIC: NG + (nx - 1 - k) % nx, BC.OUTFLOW: NG}.get(
                kind, NG + min(k, nx - 1))
        else:
            dst = nx + NG + k
            src = {BC.PERIODIC: NG + k % nx, BC.OUTFLOW: nx + NG - 1}.get(
                kind, NG + max(nx - 1 - k, 0))
        sign = -1.0 if (negate and kind in (BC.WALL, BC.INFLOW)) else 1.0
        a[..., dst] = sign * a[..., src]


def fill_ghosts(q: np.ndarray, codes: np.ndarray, dims: int) -> None:
    """Fill the ghost layers of the state ``q`` (3, ny+2NG, nx+2NG) in place.

    Rows are filled first over the interior columns, then columns over all rows.
    """
    nyt, nxt = q.shape[-2:]
    nx, ny = nxt - 2 * NG, nyt - 2 * NG
    for c in range(q.shape[0]):
        a = q[c]
        _side_x(a, int(codes[0]), True, c == 1, nx)
        _side_x(a, int(codes[1]), False, c == 1, nx)
        at = a.T  # a view: y becomes the last axis
        if dims == 2:
            _side_x(at, int(codes[2]), True, c == 2, ny)
            _side_x(at, int(codes[3]), False, c == 2, ny)
        else:
            _side_x(at, int(BC.OUTFLOW), True, False, ny)
            _side_x(at, int(BC.OUTFLOW), False, False, ny)


def fill_field_ghosts(f: np.ndarray, codes: np.ndarray, dims: int) -> None:
    """Fill the ghosts of a scalar coefficient field (no sign changes)."""
    q = f[None]
    fill_ghosts(q, codes, dims)
