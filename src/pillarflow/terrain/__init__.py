"""Avalanches (granular flows) over real terrain, with forests: the field-scale solver.

:func:`run_terrain` runs a case given as arrays and returns a :class:`TerrainResult`;
``docs/terrain.md`` gives the equations, numerics, conventions and sources.
"""

from .case import TerrainCase, read_case
from .forest import Breakage, Detrainment, ForestDrag
from .pipeline import run_case
from .result import TerrainResult
from .solver import run_terrain

__all__ = ["Breakage", "Detrainment", "ForestDrag", "TerrainCase", "TerrainResult",
           "read_case", "run_case", "run_terrain"]
# files in, files out (a case from rasters to products): TerrainCase, read_case, run_case
