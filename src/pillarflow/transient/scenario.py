"""Scenarios: what a run is made of (grid, initial state, step, supply, probes), no time loop.

A scenario supplies the parts of a run; the :class:`~pillarflow.transient.controller.
Controller` owns the one time loop, the outputs, the checkpoints, the progress and the
stopping rules (the Controller/Solver split of PyClaw: Ketcheson et al., "PyClaw:
Accessible, Extensible, Scalable Tools for Wave Propagation Problems", SIAM J. Sci.
Comput. 34, C210 (2012)). Any object with the members of :class:`Scenario` is one; most
scenarios derive from :class:`SolverScenario`, which builds the compiled step from a
:class:`~pillarflow.transient.solver.Solver` (grid, boundaries, forest sources, friction
law, scheme). A scenario with a step of its own (another geometry, other source terms)
returns its own :class:`CompiledStep` from :meth:`Scenario.compiled_step`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from .._validate import check_range, scalar
from .grid import Grid
from .solver import Solver
from .state import State


@dataclass(frozen=True, slots=True)
class CompiledStep:
    """A step kernel and its bound arguments, as the controller's compiled loop calls it.

    ``kernel(*args) -> (f_in, f_out, rate)`` advances ``q`` (one of ``args``) in place by
    ``fp[slot_dt]`` seconds with the inflow flux per unit width ``fp[slot_q_in]`` [m²/s]
    of thickness ``fp[slot_h_in]`` [m]; ``f_in``/``f_out`` are the row sums of the volume
    fluxes per unit width through the upslope and downslope faces [m²/s]; ``rate`` is the
    CFL rate max((|u|+c)/dx + (|v|+c)/dy) of the new state [1/s]. See
    :mod:`pillarflow.transient.advance_numba` for the full contract.

    Attributes
    ----------
    kernel : numba dispatcher or callable
        A numba ``@njit`` function runs inside the compiled loop; any other callable
        (the NumPy oracle) runs the same loop in Python.
    args : tuple
        The kernel's arguments; ``q`` and ``fp`` are among them (the same objects).
    q : ndarray, shape (3, ny + 4, nx + 4)
        The state the kernel advances (h, hu, hv with two ghost layers) [m, m²/s, m²/s].
    fp : ndarray
        The kernel's float parameters; the loop writes the three slots before each call.
    slot_dt, slot_q_in, slot_h_in : int
        Slots of ``fp`` for dt [s], inflow flux per width [m²/s] and thickness [m].
    dx_m, dy_m : float
        Cell sizes [m] (the volumes through faces are f dy dt).
    two_d : bool
    cfl : float
        Courant number of the time-step rule.
    dt_max_s : float
        Largest time step [s].
    h_dry_m : float
        Dry threshold [m].
    g_cos_m_s2 : float
        g cos θ [m/s²], for the wave speed c = √(g cosθ h) of the inflow.
    initial_rate : float
        CFL rate of the initial state [1/s].
    max_steps_per_call : int
        Most steps the controller lets one call of the loop take (0: no limit; a Python
        step that must return to Python often, e.g. for checkpoints, sets 1).
    """

    kernel: Any
    args: tuple
    q: np.ndarray
    fp: np.ndarray
    slot_dt: int
    slot_q_in: int
    slot_h_in: int
    dx_m: float
    dy_m: float
    two_d: bool
    cfl: float
    dt_max_s: float
    h_dry_m: float
    g_cos_m_s2: float
    initial_rate: float
    max_steps_per_call: int = 0


@dataclass(frozen=True, slots=True, kw_only=True)
class Supply:
    """A reservoir that feeds the upslope (inflow) face at a constant flux while it lasts.

    The volume flux per unit width ``q_m2_s`` enters over the width ``width_m`` with
    thickness ``h_m`` until ``mass_kg`` has entered; the last step takes only what is left
    (q = min(q, M_left / (ρ W dt))). ``rho_kg_m3`` converts volumes to masses.
    """

    q_m2_s: float
    h_m: float
    mass_kg: float
    rho_kg_m3: float
    width_m: float

    def __post_init__(self) -> None:
        check_range("supply_q_m2_s", scalar("q_m2_s", self.q_m2_s), 0.0, low_inclusive=True)
        check_range("supply_h_m", scalar("h_m", self.h_m), 0.0, low_inclusive=True)
        check_range("supply_mass_kg", scalar("mass_kg", self.mass_kg), 0.0,
                    low_inclusive=True)
        check_range("rho_kg_m3", scalar("rho_kg_m3", self.rho_kg_m3), 0.0)
        check_range("width_m", scalar("width_m", self.width_m), 0.0)

    @property
    def mass_flux_kg_s(self) -> float:
        """ρ q W [kg/s] while the supply lasts."""
        return self.rho_kg_m3 * self.q_m2_s * self.width_m


@runtime_checkable
class Scenario(Protocol):
    """What the controller needs from a scenario. No time loop: the controller owns it.

    Members
    -------
    name : str
        Short name for progress lines and messages.
    grid : Grid
    rho_kg_m3 : float
        Bulk density that turns volumes into the masses of the record [kg/m³].
    """

    name: str

    @property
    def grid(self) -> Grid: ...

    @property
    def rho_kg_m3(self) -> float: ...

    def initial_state(self) -> State:
        """The state at t = 0 (a new object; the controller advances it in place)."""
        ...

    def compiled_step(self, state: State) -> CompiledStep:
        """The step kernel bound to ``state.q`` (see :class:`CompiledStep`)."""
        ...

    def supply(self) -> Supply | None:
        """The reservoir that feeds the inflow face, or None."""
        ...

    def probes(self) -> Mapping[str, np.ndarray]:
        """Thickness probes: name → weights (ny, nx) summing to 1 (the mean h recorded)."""
        ...

    def cell_area_m2(self) -> np.ndarray:
        """Area of each cell (ny, nx) [m²] for masses and energies."""
        ...

    def identity(self) -> dict[str, Any]:
        """A JSON-ready description; a checkpoint is resumed only for the same one."""
        ...


class SolverScenario:
    """Base of the scenarios whose step is the transient :class:`Solver`'s.

    Subclasses set ``name``, build the solver in :meth:`build_solver` and override
    :meth:`initial_state`, :meth:`supply`, :meth:`probes` and :meth:`identity` as they
    need (defaults: a dry plane, no supply, no probe, the solver's description).
    """

    name = "scenario"

    def __init__(self) -> None:
        self._solver: Solver | None = None

    def build_solver(self) -> Solver:
        """The scenario's transient :class:`Solver`: a subclass defines it."""
        raise TypeError(f"scenario {type(self).__name__} does not define build_solver(); a "
                        "SolverScenario subclass must (see docs/architecture.md)")

    @property
    def solver(self) -> Solver:
        if self._solver is None:
            self._solver = self.build_solver()
        return self._solver

    @property
    def grid(self) -> Grid:
        return self.solver.grid

    @property
    def rho_kg_m3(self) -> float:
        return float(self.solver.params.grains.rho_bulk_kg_m3)

    def initial_state(self) -> State:
        return State.from_fields(self.grid, 0.0)

    def compiled_step(self, state: State) -> CompiledStep:
        return self.solver.compiled_step(state)

    def supply(self) -> Supply | None:
        return None

    def probes(self) -> Mapping[str, np.ndarray]:
        return {}

    def cell_area_m2(self) -> np.ndarray:
        g = self.grid
        return np.full((g.ny, g.nx), g.cell_area_m2)

    def identity(self) -> dict[str, Any]:
        s = self.solver
        return {"scenario": self.name, "grid": [s.grid.nx, s.grid.ny, s.grid.length_m,
                                                s.grid.width_m, s.grid.dims],
                "theta_rad": s.theta_rad, "friction": repr(s.friction)}


def mask_probe(mask: np.ndarray) -> np.ndarray:
    """Weights of a probe that averages h over the cells of a boolean mask (ny, nx)."""
    m = np.asarray(mask, dtype=bool)
    n = int(m.sum())
    return m / n if n else np.zeros(m.shape)
