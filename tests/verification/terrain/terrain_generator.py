"""Rough avalanche terrain, seeded, that the terrain solver was never tuned on (issue #19).

A terrain is an analytic function z(x, y) over a fixed extent (so that every cell size
samples the same surface and refinement studies compare like with like):

- a valley: an exponentially flattening thalweg (about 40° at the top, a few degrees at the
  foot) that ends in a counter-slope, between side walls that rise as (y − y_c)²: a closed
  basin, so that a frictionless flow stays on the grid;
- a fractal surface: a sum of Fourier modes with random phases and directions, amplitude
  ∝ k^−β (β = 1.6, wavelengths 25–400 m, RMS a few metres);
- gullies (meandering Gaussian channels along the fall line), a crest across the path
  (a Gaussian ridge: convex, then concave), and a cliff (a tanh step whose steepest slope,
  with the valley's, reaches 60–70°).

x grows downslope (columns), y across (rows); the raster is returned in the solver's
(row = y, column = x) layout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EXTENT_X_M = 1000.0
EXTENT_Y_M = 500.0


@dataclass(frozen=True)
class GeneratedTerrain:
    """A sampled terrain: z (ny, nx) [m], release thickness h0 (bed-normal) [m], cell size."""

    z_m: np.ndarray
    release_m: np.ndarray
    cell_size_m: float
    seed: int

    @property
    def max_slope_deg(self) -> float:
        gy, gx = np.gradient(self.z_m, self.cell_size_m)
        return float(np.degrees(np.arctan(np.hypot(gx, gy))).max())


def _modes(rng: np.random.Generator, n: int = 48, beta: float = 1.6, rms_m: float = 3.0):
    lam = np.exp(rng.uniform(np.log(25.0), np.log(400.0), n))  # wavelengths [m]
    k = 2 * np.pi / lam
    ang = rng.uniform(0, np.pi, n)
    amp = k ** -beta
    amp *= rms_m / np.sqrt(0.5 * np.sum(amp ** 2))
    return k * np.cos(ang), k * np.sin(ang), amp, rng.uniform(0, 2 * np.pi, n)


def elevation(x: np.ndarray, y: np.ndarray, seed: int) -> np.ndarray:
    """z(x, y) [m] of terrain ``seed`` at points x ∈ [0, 1000], y ∈ [0, 500] m."""
    rng = np.random.default_rng(seed)
    yc = EXTENT_Y_M / 2 + rng.uniform(-30, 30)
    lam = 380.0 + rng.uniform(-40, 40)
    tan0 = np.tan(np.radians(40.0 + rng.uniform(-3, 3)))
    z = tan0 * lam * np.exp(-x / lam)                       # thalweg
    z = z + 0.5 * 0.004 * np.maximum(x - 850.0, 0.0) ** 2   # counter-slope at the foot
    z = z + 0.0012 * (y - yc) ** 2                           # side walls
    kx, ky, amp, ph = _modes(rng)
    for a, b, c, d in zip(kx, ky, amp, ph, strict=True):
        z = z + c * np.cos(a * x + b * y + d)
    for _ in range(2):                                       # gullies
        y0 = yc + rng.uniform(-60, 60)
        wl = rng.uniform(250, 400)
        amp_m = rng.uniform(15, 35)
        yg = y0 + amp_m * np.sin(2 * np.pi * x / wl + rng.uniform(0, 2 * np.pi))
        depth = rng.uniform(5, 9)
        width = rng.uniform(12, 20)
        z = z - depth * np.exp(-0.5 * ((y - yg) / width) ** 2) * np.clip(x / 100.0, 0, 1)
    xr = rng.uniform(450, 550)                               # a crest across the path
    z = z + rng.uniform(5, 8) * np.exp(-0.5 * ((x - xr) / 25.0) ** 2)
    xc = rng.uniform(260, 320)                               # a cliff band
    hc = rng.uniform(18, 22)
    wc = 4.5
    band = np.exp(-0.5 * ((y - yc - rng.uniform(-40, 40)) / 70.0) ** 4)
    z = z - hc * 0.5 * (1 + np.tanh((x - xc) / wc)) * band
    return z


def generate(seed: int, cell_size_m: float, release_thickness_m: float = 1.5
             ) -> GeneratedTerrain:
    """Terrain ``seed`` sampled at cell centres of ``cell_size_m``, with a release block
    (x ∈ [40, 150] m, |y − y_c| < 60 m, bed-normal thickness ``release_thickness_m``)."""
    nx = int(round(EXTENT_X_M / cell_size_m))
    ny = int(round(EXTENT_Y_M / cell_size_m))
    x = (np.arange(nx) + 0.5) * cell_size_m
    y = (np.arange(ny) + 0.5) * cell_size_m
    X, Y = np.meshgrid(x, y)
    z = elevation(X, Y, seed)
    yc = EXTENT_Y_M / 2
    rel = np.where((X >= 40) & (X <= 150) & (np.abs(Y - yc) < 60), release_thickness_m, 0.0)
    return GeneratedTerrain(z_m=np.ascontiguousarray(z), release_m=rel,
                            cell_size_m=float(cell_size_m), seed=seed)


def free_fall_ratio(peak_speed_m_s: np.ndarray, peak_thickness_m: np.ndarray,
                    z_m: np.ndarray, z_top_m: float, g_m_s2: float = 9.81,
                    h_min_m: float = 0.1) -> np.ndarray:
    """Peak speed over the frictionless bound √(2 g (z_top − z)) in the cells whose peak
    thickness exceeds ``h_min_m`` (0 elsewhere); inf where a cell above z_top moved."""
    bound = np.sqrt(2 * g_m_s2 * np.maximum(z_top_m - z_m, 0.0))
    m = peak_thickness_m > h_min_m
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(m, peak_speed_m_s / bound, 0.0)
    return np.where(m & (bound == 0) & (peak_speed_m_s > 0), np.inf, np.nan_to_num(r))
