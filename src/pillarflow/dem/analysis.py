"""Post-processing of DEM time series and profiles (reduced units, pure functions).

Source of the definitions: arXiv:2303.01617 Sec. II–III (Q̃ = U h/(g^½ d^{3/2}),
Fr = U/√(g h cos θ), f = βρgh²D cos θ + C_d ρ h D U²), and the Bagnold velocity profile of
dense inclined flows, u(ζ) = u_s [1 − (1 − ζ/h)^{3/2}] (GDR MiDi 2004; Silbert et al. 2001),
whose depth average is U = (3/5) u_s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterError


@dataclass(frozen=True)
class SlopeTest:
    """Outcome of :func:`windowed_slope_test` for one series."""

    mean: float
    drift: float
    drift_stderr: float
    steady: bool


def windowed_slope_test(t: ArrayLike, y: ArrayLike, *, rel_tol: float,
                        abs_floor: float = 0.0) -> SlopeTest:
    """Is the series y(t) flat over the window? (least-squares slope test).

    The drift over the window is D = s · (t_last − t_first), with s the least-squares slope
    and σ_D its standard error. The series is declared steady when

    .. math:: |D| \\le \\mathrm{rel\\_tol}\\,\\max(|\\bar y|, \\mathrm{abs\\_floor}) + 2\\sigma_D

    i.e. any trend is within tolerance of the mean or not distinguishable from noise at
    two standard errors.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size < 3 or t.size != y.size:
        raise ParameterError(f"the slope test needs >= 3 matching points, got {t.size}")
    tc = t - t.mean()
    sxx = float(tc @ tc)
    slope = float(tc @ (y - y.mean())) / sxx
    resid = y - y.mean() - slope * tc
    se = math.sqrt(float(resid @ resid) / (t.size - 2) / sxx)
    span = float(t[-1] - t[0])
    drift, drift_se = slope * span, se * span
    mean = float(y.mean())
    ok = abs(drift) <= rel_tol * max(abs(mean), abs_floor) + 2.0 * drift_se
    return SlopeTest(mean, drift, drift_se, bool(ok))


def thickness_from_profile(z: ArrayLike, phi: ArrayLike, *, volume_per_area: float,
                           z_bed: float, iterations: int = 4) -> tuple[float, float]:
    """Thickness h and bulk packing fraction φ from a packing profile φ(z).

    h = (grain volume per free bed area) / φ_bulk, with φ_bulk the mean of φ(z) over the
    core of the layer z_bed + h/4 ≤ z ≤ z_bed + 3h/4, iterated from φ = 0.6. This is the
    thickness of a uniform layer of the same grains at the bulk packing; it does not depend
    on where exactly the bed level z_bed is, only the core band does.
    """
    z = np.asarray(z, dtype=float)
    phi = np.asarray(phi, dtype=float)
    phi_b = 0.6
    h = volume_per_area / phi_b
    for _ in range(iterations):
        band = (z >= z_bed + 0.25 * h) & (z <= z_bed + 0.75 * h)
        if not np.any(band) or not np.isfinite(phi[band]).any():
            break
        phi_b = float(np.nanmean(phi[band]))
        if phi_b <= 0:
            break
        h = volume_per_area / phi_b
    return h, phi_b


def bagnold_profile(zeta: ArrayLike, *, h: float, u_surface: float) -> np.ndarray:
    """Bagnold velocity profile u(ζ) = u_s [1 − (1 − ζ/h)^{3/2}] for 0 ≤ ζ ≤ h."""
    s = np.clip(1.0 - np.asarray(zeta, dtype=float) / h, 0.0, 1.0)
    return u_surface * (1.0 - s**1.5)


def bagnold_fit(zeta: ArrayLike, u: ArrayLike, *, h: float) -> tuple[float, float]:
    """Best u_s of a Bagnold profile to u(ζ) inside the layer and the rms misfit / u_s."""
    zeta = np.asarray(zeta, dtype=float)
    u = np.asarray(u, dtype=float)
    inside = (zeta >= 0) & (zeta <= h) & np.isfinite(u)
    if np.count_nonzero(inside) < 2:
        return math.nan, math.nan
    shape = bagnold_profile(zeta[inside], h=h, u_surface=1.0)
    u_s = float(shape @ u[inside] / (shape @ shape))
    rms = float(np.sqrt(np.mean((u[inside] - u_s * shape) ** 2)))
    return u_s, (rms / abs(u_s) if u_s else math.nan)


def momentum_budget(*, mass: float, theta_rad: float, gravity: float, area: float,
                    base_fx: float, pillar_fx: float, momentum_rate: float = 0.0
                    ) -> dict[str, float]:
    """Stream-wise momentum budget per unit bed area (reduced units).

    Driving stress ρ g h sin θ = M g sin θ / A (from the grains' mass), basal shear stress
    τ_b = F_base,x/A, forest stress τ_f = ΣF_pillar,x/A. At steady state drive = τ_b + τ_f;
    ``rel_error`` = (drive − τ_b − τ_f)/drive. With the measured momentum rate dP/dt
    included, ``rel_error_with_inertia`` tests Newton's second law of the whole layer.
    """
    drive = mass * gravity * math.sin(theta_rad) / area
    tau_b = base_fx / area
    tau_f = pillar_fx / area
    rate = momentum_rate / area
    scale = drive if drive != 0 else math.nan
    return {"driving_stress": drive, "basal_stress": tau_b, "forest_stress": tau_f,
            "momentum_rate_per_area": rate,
            "rel_error": (drive - tau_b - tau_f) / scale,
            "rel_error_with_inertia": (drive - tau_b - tau_f - rate) / scale}


def block_stderr(y: ArrayLike, n_blocks: int = 10) -> float:
    """Standard error of the mean of a time series from the scatter of block means.

    The series (chunk averages, in time order) is cut into ``n_blocks`` contiguous blocks of
    equal length (the remainder at the start dropped); the standard error is
    std(block means, ddof = 1)/√n_blocks (Flyvbjerg & Petersen, J. Chem. Phys. 91, 461,
    1989: blocks longer than the correlation time make the block means independent). NaN
    with fewer than 2 points per block or fewer than 2 blocks.
    """
    y = np.asarray(y, dtype=float)
    n_blocks = int(n_blocks)
    if n_blocks < 2 or y.size < 2 * n_blocks:
        return math.nan
    m = y.size // n_blocks
    means = y[y.size - m * n_blocks:].reshape(n_blocks, m).mean(axis=1)
    return float(means.std(ddof=1) / math.sqrt(n_blocks))


def block_means(y: ArrayLike, n_blocks: int = 10) -> np.ndarray:
    """The ``n_blocks`` block means of :func:`block_stderr` along the first axis."""
    y = np.asarray(y, dtype=float)
    m = y.shape[0] // n_blocks
    if m < 1:
        return np.zeros((0,) + y.shape[1:])
    return y[y.shape[0] - m * n_blocks:].reshape((n_blocks, m) + y.shape[1:]).mean(axis=1)
