"""The result of a terrain run: peak fields, time series, budgets and cost (frozen).

Every raster is a float64 array of shape ``(ny, nx)`` on the input grid (row 0 = north, as
the ESRI ASCII grid it came from). Thickness is measured normal to the bed. Speed is the
magnitude of the bed-tangent depth-averaged velocity. Pressure is ρ|u|² in kPa (the
AvaFrame/RAMMS peak-pressure convention). See ``docs/terrain.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, slots=True, kw_only=True)
class TerrainResult:
    """Outputs of :func:`pillarflow.terrain.run_terrain`.

    Attributes
    ----------
    cell_size_m : float
        Cell size dx = dy [m] (horizontal).
    density_kg_m3 : float
        Flow density ρ [kg/m³] used for pressures and energies.
    peak_thickness_m, peak_speed_m_s, peak_pressure_kPa : ndarray (ny, nx)
        Maxima over the run of h [m] (bed-normal), |u| [m/s], ρ|u|²/1000 [kPa]; 0 where the
        flow never came.
    travel_time_s : ndarray (ny, nx)
        First time [s] at which h exceeded ``arrival_thickness_m``; NaN where never.
    final_thickness_m : ndarray (ny, nx)
        h [m] at the end (deposit plus whatever still moves).
    final_speed_m_s : ndarray (ny, nx)
        |u| [m/s] at the end.
    time_s, kinetic_energy_J, volume_m3, volume_out_m3 : ndarray (n_records,)
        Time series: time, kinetic energy Σ ½ρ h|u|² A_bed, flowing volume Σ h A_bed on
        the grid, cumulative volume that left through the domain edge.
    volume_detrained_m3 : ndarray (n_records,)
        Cumulative volume detrained by the forest (0 without detrainment).
    energy_forest_J, energy_bed_J : float
        Kinetic energy removed by the forest drag (and detrainment) and by the basal
        friction over the run [J] (see ``docs/terrain.md``, energy bookkeeping).
    broken_stems_mask : ndarray (ny, nx) of bool
        Cells whose stems broke (always False without breakage).
    detrained_thickness_m : ndarray (ny, nx)
        Bed-normal thickness left in the forest by detrainment [m].
    released_volume_m3 : float
        Σ h0 A_bed of the release [m³].
    mass_balance_rel_error : float
        |V_grid + V_out + V_detrained − V_released| / V_released at the end.
    t_stop_s : float
        Simulated time at which the run stopped [s].
    stop_reason : str
        ``"kinetic_energy"`` (KE below ``ke_stop_fraction`` of its peak), ``"t_end"`` or
        ``"empty"`` (everything left the domain).
    n_steps : int
        Time steps taken.
    cell_updates : int
        Σ over steps of the cells updated (the active cells: the rows' wet column bounds
        widened by one cell; dry cells outside are skipped).
    wall_s : float
        Wall-clock time of the time loop [s] (without loading or compiling the kernel).
    cell_updates_per_s : float
        cell_updates / wall_s.
    snapshot_time_s : ndarray (n_snap,)
        Times of the snapshots [s].
    snapshot_thickness_m, snapshot_speed_m_s : ndarray (n_snap, ny, nx) float32
        h and |u| at those times.
    elevation_m : ndarray (ny, nx)
        The terrain the run used.
    cos_theta : ndarray (ny, nx)
        cos of the local slope angle (bed normal's vertical component).
    parameters : dict
        The run's parameters (law, drag, density, numerics).
    compile_s : float
        Time spent loading (or compiling) the kernel before the loop [s].
    """

    cell_size_m: float
    density_kg_m3: float
    peak_thickness_m: np.ndarray
    peak_speed_m_s: np.ndarray
    peak_pressure_kPa: np.ndarray
    travel_time_s: np.ndarray
    final_thickness_m: np.ndarray
    final_speed_m_s: np.ndarray
    time_s: np.ndarray
    kinetic_energy_J: np.ndarray
    volume_m3: np.ndarray
    volume_out_m3: np.ndarray
    volume_detrained_m3: np.ndarray
    energy_forest_J: float
    energy_bed_J: float
    broken_stems_mask: np.ndarray
    detrained_thickness_m: np.ndarray
    released_volume_m3: float
    mass_balance_rel_error: float
    t_stop_s: float
    stop_reason: str
    n_steps: int
    cell_updates: int
    wall_s: float
    cell_updates_per_s: float
    snapshot_time_s: np.ndarray
    snapshot_thickness_m: np.ndarray
    snapshot_speed_m_s: np.ndarray
    elevation_m: np.ndarray
    cos_theta: np.ndarray
    parameters: dict = field(default_factory=dict)
    compile_s: float = 0.0

    @property
    def max_speed_m_s(self) -> float:
        """Largest peak speed over the grid [m/s]."""
        return float(np.max(self.peak_speed_m_s))

    @property
    def max_thickness_m(self) -> float:
        """Largest peak thickness over the grid [m]."""
        return float(np.max(self.peak_thickness_m))

    @property
    def deposit_volume_m3(self) -> float:
        """Σ h A_bed of the final state on the grid [m³]."""
        a_bed = self.cell_size_m ** 2 / self.cos_theta
        return float(np.sum(self.final_thickness_m * a_bed))

    def affected_area_m2(self, pressure_threshold_kPa: float = 1.0) -> float:
        """Horizontal (map) area [m²] where the peak pressure exceeded the threshold."""
        return float(np.count_nonzero(self.peak_pressure_kPa > pressure_threshold_kPa)
                     * self.cell_size_m ** 2)
