"""A layer released at rest on the plane: the stopping runs of the virtual lab.

The solver (slope, friction law, forest, boundaries) is given; the initial state is a
layer of thickness ``h_m`` at rest (uniform, or any interior field); there is no supply.
Run it with the stopping rule ``arrest`` to find the deposit a draining layer leaves, or
for a short time with peak fields to see whether a layer starts to move at all.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..scenario import SolverScenario
from ..solver import Solver
from ..state import State


class ReleaseScenario(SolverScenario):
    """A layer of thickness ``h_m`` [m] (scalar or (ny, nx) field) released at rest."""

    name = "release"

    def __init__(self, solver: Solver, h_m: float | np.ndarray, *,
                 name: str = "release") -> None:
        super().__init__()
        self._solver = solver
        self.h_m = h_m
        self.name = name

    def build_solver(self) -> Solver:  # pragma: no cover - the solver is given
        assert self._solver is not None
        return self._solver

    def initial_state(self) -> State:
        return State.from_fields(self.grid, self.h_m)

    def identity(self) -> dict[str, Any]:
        doc = super().identity()
        doc["h_m"] = np.asarray(self.h_m, dtype=float).tolist()
        return doc
