"""Avalanches (granular flows) over real terrain, with forests: the field-scale solver.

:func:`run_terrain` runs a case given as arrays and returns a :class:`TerrainResult`;
``docs/terrain.md`` gives the equations, numerics, conventions and sources.
"""

from .forest import Breakage, Detrainment, ForestDrag
from .result import TerrainResult
from .solver import run_terrain

__all__ = ["Breakage", "Detrainment", "ForestDrag", "TerrainResult", "run_terrain"]
