"""Geometry of a periodic DEM cell of the forest: lattice or random pillars, base, packing.

Reading of the paper's lattice (arXiv:2303.01617, Sec. II and Fig. 1b)
-----------------------------------------------------------------------
The pillars stand on a square lattice of spacing Δ, one pillar at each node, so that the
density is χ = 1/Δ². We read "centred square lattice" as this square lattice seen with its
axes at 45° to the slope: a square of side √2 Δ aligned with the slope then carries a pillar
at each corner and one at its centre (the "centred square"), and each pillar stands
downstream of the gap between two upstream ones. Both readings give the same χ; the
orientation is a parameter: ``orientation_deg`` is the angle between the lattice axes and
the slope direction x. A rectangular periodic cell exists only when tan(orientation) is
rational, p/q: the cell is then a square of side Δ √(p² + q²) holding p² + q² pillars
(0° → one pillar per Δ × Δ cell; 45° → two pillars per √2Δ × √2Δ cell). Orientations with
p, q ≤ 4 are accepted.

All lengths here are in grain diameters (reduced units).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._validate import check_range, scalar
from ..errors import ParameterError

MAX_PQ = 4


@dataclass(frozen=True)
class PillarLayout:
    """Pillar axes in a periodic rectangular cell (reduced units).

    Attributes
    ----------
    lx, ly : float
        Cell size along the slope (x) and across it (y) [d].
    xy : ndarray, shape (n, 2)
        Positions of the pillar axes in [0, lx) × [0, ly).
    diameter : float
        Pillar diameter D/d.
    """

    lx: float
    ly: float
    xy: np.ndarray
    diameter: float

    @property
    def n_pillars(self) -> int:
        return int(self.xy.shape[0])

    @property
    def chi(self) -> float:
        """Pillars per unit bed area [d⁻²]."""
        return self.n_pillars / (self.lx * self.ly)

    @property
    def free_area(self) -> float:
        """Bed area not covered by pillars, lx ly − n π D²/4 [d²]."""
        return self.lx * self.ly - self.n_pillars * math.pi * self.diameter**2 / 4


def lattice_orientations() -> dict[float, tuple[int, int]]:
    """Accepted lattice orientations in degrees → (p, q) with tan = p/q, p, q ≤ 4."""
    out: dict[float, tuple[int, int]] = {}
    for q in range(0, MAX_PQ + 1):
        for p in range(0, MAX_PQ + 1):
            if (p, q) == (0, 0) or math.gcd(p, q) != 1:
                continue
            ang = round(math.degrees(math.atan2(p, q)), 6)
            if ang <= 45.0 + 1e-9:
                out.setdefault(ang, (p, q))
    return dict(sorted(out.items()))


def _pq_for(orientation_deg: float) -> tuple[int, int]:
    orient = scalar("orientation_deg", orientation_deg) % 90.0
    if orient > 45.0:  # a square lattice is symmetric about 45°
        orient = 90.0 - orient
    table = lattice_orientations()
    for ang, pq in table.items():
        if abs(ang - orient) < 1e-3:
            return pq
    valid = ", ".join(f"{a:g}" for a in table)
    raise ParameterError(
        f"orientation_deg = {orientation_deg!r} gives no periodic rectangular cell; "
        f"valid orientations (mod 90, mirror at 45): {valid}"
    )


def square_lattice(spacing: float, pillar_diameter: float, *, orientation_deg: float = 0.0,
                   cells: int = 1) -> PillarLayout:
    """Square lattice of pillars of spacing Δ (``spacing``, in d) in a periodic cell.

    The cell is ``cells`` × ``cells`` repeats of the smallest periodic square of the
    lattice at this orientation (see the module docstring).
    """
    spacing = float(check_range("spacing_d", scalar("spacing_d", spacing), 0.0))
    pillar_diameter = float(check_range("pillar_diameter_d", pillar_diameter, 0.0, spacing))
    if int(cells) != cells or cells < 1:
        raise ParameterError(f"cells = {cells!r} must be an integer >= 1")
    p, q = _pq_for(orientation_deg)
    n_base = p * p + q * q
    side = spacing * math.sqrt(n_base) * cells
    c, s = q / math.sqrt(n_base), p / math.sqrt(n_base)
    a1 = spacing * np.array([c, s])
    a2 = spacing * np.array([-s, c])
    m = int(math.ceil(math.sqrt(n_base))) * cells + 2
    ij = np.array([(i, j) for i in range(-2 * m, 2 * m + 1) for j in range(-2 * m, 2 * m + 1)])
    pts = ij[:, :1] * a1 + ij[:, 1:] * a2
    pts = np.mod(pts, side)
    pts = np.where(np.isclose(pts, side, atol=1e-9 * side), 0.0, pts)
    pts = np.where(np.abs(pts) < 1e-9 * side, 0.0, pts)
    keys = np.round(pts / (1e-6 * spacing)).astype(np.int64)
    _, idx = np.unique(keys, axis=0, return_index=True)
    xy = pts[np.sort(idx)]
    xy = xy[np.lexsort((xy[:, 0], xy[:, 1]))]
    if xy.shape[0] != n_base * cells * cells:  # pragma: no cover - geometry invariant
        raise ParameterError(f"lattice construction found {xy.shape[0]} pillars, "
                             f"expected {n_base * cells * cells}")
    return PillarLayout(side, side, xy, pillar_diameter)


def periodic_distance(a: np.ndarray, b: np.ndarray, lx: float, ly: float) -> np.ndarray:
    """Minimum-image distance between points a (…, 2) and b (…, 2) in a periodic cell."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d[..., 0] -= lx * np.round(d[..., 0] / lx)
    d[..., 1] -= ly * np.round(d[..., 1] / ly)
    return np.hypot(d[..., 0], d[..., 1])


def random_pillars(n_pillars: int, side: float, pillar_diameter: float, *, min_gap: float,
                   seed: int, max_tries: int = 100_000) -> PillarLayout:
    """N pillars placed at random (uniform, seeded) in a periodic square of side ``side``.

    Random sequential addition: a candidate is kept when its axis is at least
    D + ``min_gap`` from every kept axis (minimum image), so pillars never overlap and
    leave a gap of at least ``min_gap`` grain diameters between their surfaces.
    """
    if int(n_pillars) != n_pillars or n_pillars < 1:
        raise ParameterError(f"n_pillars = {n_pillars!r} must be an integer >= 1")
    check_range("min_gap_d", min_gap, 0.0, low_inclusive=True)
    rng = np.random.default_rng(seed)
    kept: list[np.ndarray] = []
    for _ in range(max_tries):
        cand = rng.uniform(0.0, side, size=2)
        if not kept or np.all(periodic_distance(np.array(kept), cand, side, side)
                              >= pillar_diameter + min_gap):
            kept.append(cand)
            if len(kept) == n_pillars:
                return PillarLayout(side, side, np.array(kept), float(pillar_diameter))
    raise ParameterError(
        f"could not place n_pillars = {n_pillars} with min_gap_d = {min_gap} in a cell of "
        f"side {side:g} d after {max_tries} tries; lower n_pillars or min_gap_d"
    )


def random_layout_like(lattice: PillarLayout, *, n_pillars: int, min_gap: float,
                       seed: int) -> PillarLayout:
    """A random arrangement with the same density χ as ``lattice`` and ``n_pillars``."""
    side = math.sqrt(n_pillars / lattice.chi)
    return random_pillars(n_pillars, side, lattice.diameter, min_gap=min_gap, seed=seed)


def bare_layout(side: float) -> PillarLayout:
    """A square periodic cell of side ``side`` with no pillars (the bare incline)."""
    side = float(check_range("cell_size_d", scalar("cell_size_d", side), 0.0))
    return PillarLayout(side, side, np.zeros((0, 2)), 1.0)


def rough_base(lx: float, ly: float, *, diameter: float, roughness: float,
               rng: np.random.Generator) -> np.ndarray:
    """Fixed base grains: a square grid of pitch ≈ ``diameter`` with seeded jitter.

    The in-plane jitter (±0.1 d) keeps every hole narrower than a grain; the heights are
    uniform in [0, ``roughness``] (in d) and make the base bumpy (no-slip). Returns (n, 3).
    """
    nx = max(1, int(round(lx / diameter)))
    ny = max(1, int(round(ly / diameter)))
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * lx / nx, (np.arange(ny) + 0.5) * ly / ny,
                         indexing="ij")
    n = nx * ny
    x = np.mod(gx.ravel() + rng.uniform(-0.1, 0.1, n) * diameter, lx)
    y = np.mod(gy.ravel() + rng.uniform(-0.1, 0.1, n) * diameter, ly)
    z = rng.uniform(0.0, roughness, n)
    return np.column_stack([x, y, z])


def fill_sites(layout: PillarLayout, *, n_grains: int, z_start: float, pitch: float,
               rng: np.random.Generator) -> np.ndarray:
    """Loose initial positions of ``n_grains`` free grains, layer by layer from ``z_start``.

    Sites are a simple-cubic grid of pitch ≥ ``pitch`` (no two grains overlap), excluding
    sites closer than D/2 + pitch/2 to a pillar axis, with a small seeded jitter.
    """
    nx = max(1, int(layout.lx // pitch))
    ny = max(1, int(layout.ly // pitch))
    ax, ay = layout.lx / nx, layout.ly / ny
    gx, gy = np.meshgrid((np.arange(nx) + 0.5) * ax, (np.arange(ny) + 0.5) * ay, indexing="ij")
    plane = np.column_stack([gx.ravel(), gy.ravel()])
    if layout.n_pillars:
        dist = periodic_distance(plane[:, None, :], layout.xy[None, :, :], layout.lx, layout.ly)
        plane = plane[np.all(dist >= layout.diameter / 2 + pitch / 2, axis=1)]
    if plane.shape[0] == 0:
        raise ParameterError("the cell has no room for grains between the pillars")
    n_layers = int(math.ceil(n_grains / plane.shape[0]))
    z = z_start + pitch * np.arange(n_layers)
    sites = np.column_stack([np.tile(plane, (n_layers, 1)), np.repeat(z, plane.shape[0])])
    sites = sites[:n_grains]
    jitter = 0.5 * (min(ax, ay) - pitch)
    sites[:, :2] += rng.uniform(-jitter, jitter, size=(sites.shape[0], 2))
    sites[:, 0] = np.mod(sites[:, 0], layout.lx)
    sites[:, 1] = np.mod(sites[:, 1], layout.ly)
    return sites
