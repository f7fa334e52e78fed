"""Outputs of transient runs: xarray Dataset → NetCDF, the scale record CSV, scale noise.

The scale CSV is the lab pipeline's format: header lines ``# key = value`` then the
columns ``time_s,mass_kg``. :func:`write_scale_csv` uses
``pillarflow.lab.write_scale_record`` when that module provides it, else writes the same
format itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from .._fs import atomic_path, atomic_write_text, check_writable
from .._validate import check_range, check_seed, scalar


@dataclass(frozen=True, slots=True, kw_only=True)
class ScaleNoise:
    """A noise model for the scale: seeded Gaussian noise plus rare spikes.

    Parameters
    ----------
    sigma_kg : float
        Standard deviation of the Gaussian reading noise [kg].
    spike_probability : float
        Probability per sample of a spike (a grain jet hitting the pan, a knock).
    spike_kg : float
        Amplitude of a spike [kg] (sign random).
    seed : int
        Seed of the random generator (runs are reproducible).
    """

    sigma_kg: float = 0.0
    spike_probability: float = 0.0
    spike_kg: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        check_range("noise_sigma_kg", scalar("sigma_kg", self.sigma_kg), 0.0,
                    low_inclusive=True)
        check_range("spike_probability", scalar("spike_probability", self.spike_probability),
                    0.0, 1.0, low_inclusive=True, high_inclusive=True)
        check_range("spike_kg", scalar("spike_kg", self.spike_kg), 0.0, low_inclusive=True)
        check_seed("seed", self.seed)

    def apply(self, mass_kg: np.ndarray) -> np.ndarray:
        """The noisy reading of the true masses ``mass_kg``."""
        rng = np.random.default_rng(self.seed)
        m = np.asarray(mass_kg, dtype=float)
        out = m + rng.normal(0.0, self.sigma_kg, m.shape) if self.sigma_kg > 0 else m.copy()
        if self.spike_probability > 0 and self.spike_kg > 0:
            hit = rng.random(m.shape) < self.spike_probability
            out = out + hit * rng.choice([-1.0, 1.0], m.shape) * self.spike_kg
        return out


def write_netcdf(ds: xr.Dataset, path: Path | str, *, force: bool = False) -> Path:
    """Write a Dataset to NetCDF-4 with the h5netcdf engine (refuses to overwrite).

    The file is written beside its target and renamed into place: a killed run leaves the
    previous file or the new one, never half of one.
    """
    path = check_writable(path, force, "out")
    with atomic_path(path, "out") as tmp:
        ds.to_netcdf(tmp, engine="h5netcdf")
    return path


def _format_value(v: Any) -> str:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else "nan"
    return str(v)


def write_scale_csv(path: Path | str, time_s: np.ndarray, mass_kg: np.ndarray,
                    metadata: dict[str, Any], *, force: bool = False) -> Path:
    """Write the scale record ``time_s,mass_kg`` with ``# key = value`` header lines."""
    try:  # the lab pipeline's writer, if present
        from ..lab import write_scale_record  # type: ignore[attr-defined]
    except ImportError:
        write_scale_record = None
    if write_scale_record is not None:
        write_scale_record(path, np.asarray(time_s), np.asarray(mass_kg), dict(metadata),
                           force=force)
        return Path(path)
    path = check_writable(path, force, "scale_csv")
    lines = [f"# {k} = {_format_value(v)}" for k, v in metadata.items()]
    lines.append("time_s,mass_kg")
    lines += [f"{t:.6f},{m:.9g}" for t, m in zip(np.asarray(time_s), np.asarray(mass_kg),
                                                  strict=True)]
    return atomic_write_text(path, "\n".join(lines) + "\n", what="scale_csv")
