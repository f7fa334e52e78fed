"""Grain-scale DEM of a periodic forest cell on LAMMPS (optional extra ``pillarflow[dem]``).

Importing this package does not load LAMMPS; :mod:`pillarflow.dem._lammps_loader` does that
on the first run. Modules: :mod:`.units` (reduced ↔ SI), :mod:`.geometry` (lattice and
random pillars, base, packing), :mod:`.inputs` (configuration, data file and input deck),
:mod:`.runner` (fill, flow to steady, sample, checkpoint, resume), :mod:`.analysis`,
:mod:`.calibrate` (β, C_d from several runs; μ(I) check), :mod:`.setup` (SI → cell),
:mod:`.worker` (entry point under ``mpiexec``).
"""

from .geometry import PillarLayout, bare_layout, random_pillars, square_lattice
from .inputs import GLASS_BEADS, ContactModel, DemConfig, NormalModel
from .units import ReducedUnits

__all__ = ["GLASS_BEADS", "ContactModel", "DemConfig", "NormalModel", "PillarLayout",
           "ReducedUnits", "bare_layout", "random_pillars", "square_lattice"]
