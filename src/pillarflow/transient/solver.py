"""The transient depth-averaged solver: configuration, time step, step, advance.

Savage–Hutter-type equations in slope-aligned coordinates (x down-slope, y across),
earth-pressure coefficient 1 (isotropic, hydrostatic normal stress):

.. math::
    \\partial_t h + \\partial_x(hu) + \\partial_y(hv) = 0

    \\partial_t(hu) + \\partial_x(hu^2 + \\tfrac12 g\\cos\\theta h^2) + \\partial_y(huv)
      = g h\\sin\\theta - \\frac{u}{|\\mathbf u|}\\,\\tau

    \\partial_t(hv) + \\partial_x(huv) + \\partial_y(hv^2 + \\tfrac12 g\\cos\\theta h^2)
      = - \\frac{v}{|\\mathbf u|}\\,\\tau

with τ = g cosθ h μ_b + χ(β g h² D cosθ + C_d h D |u|²) (basal friction law + the forest
drag of the paper's Eq. 6, per unit area over ρ). The scheme is described in
:mod:`~pillarflow.transient.numerics_numba`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .._enums import parse_enum
from .._validate import check_range, scalar
from ..errors import ConvergenceError, ParameterError
from ..params import PAPER, ModelParams
from . import numerics_numba as nb
from . import numerics_numpy as npy
from .boundaries import BC, Boundaries, fill_field_ghosts
from .friction import FrictionLaw
from .grid import Grid
from .sources import ForestField
from .state import State

if TYPE_CHECKING:
    from .scenario import CompiledStep


class Limiter(enum.IntEnum):
    """Slope limiters of the MUSCL reconstruction."""

    MINMOD = 0
    MC = 1

    @classmethod
    def parse(cls, name: str | Limiter) -> Limiter:
        return parse_enum(cls, name, "limiter")


class Backend(str, enum.Enum):
    """Implementations of the scheme: the numba kernels or the NumPy oracle."""

    NUMBA = "numba"
    NUMPY = "numpy"

    @classmethod
    def parse(cls, name: str | Backend) -> Backend:
        return parse_enum(cls, name, "backend")


@dataclass(frozen=True, slots=True, kw_only=True)
class SchemeOptions:
    """Numerical options.

    Parameters
    ----------
    order : int
        1 (piecewise constant, forward Euler) or 2 (MUSCL + SSP-RK2).
    limiter : Limiter or str
        ``minmod`` (default) or ``mc``.
    cfl : float
        Courant number, 0 < cfl ≤ 0.5 (dt = cfl / max((|u|+c)/dx + (|v|+c)/dy)).
    h_dry_m : float
        Dry threshold [m]: cells thinner than this have zero velocity.
    dt_max_s : float
        Largest time step [s] (used when everything is at rest).
    backend : Backend or str
        ``numba`` (default) or ``numpy`` (the oracle; slow).
    """

    order: int = 2
    limiter: Limiter = Limiter.MINMOD
    cfl: float = 0.4
    h_dry_m: float = 1e-9
    dt_max_s: float = 0.01
    backend: Backend = Backend.NUMBA

    def __post_init__(self) -> None:
        if self.order not in (1, 2):
            raise ParameterError(f"order = {self.order!r}; valid choices: 1, 2")
        object.__setattr__(self, "limiter", Limiter.parse(self.limiter))
        object.__setattr__(self, "backend", Backend.parse(self.backend))
        check_range("cfl", scalar("cfl", self.cfl), 0.0, 0.5, high_inclusive=True)
        check_range("h_dry_m", scalar("h_dry_m", self.h_dry_m), 0.0)
        check_range("dt_max_s", scalar("dt_max_s", self.dt_max_s), 0.0)


@dataclass(slots=True)
class Solver:
    """The depth-averaged solver on a grid, for a slope, friction law and forest.

    Parameters
    ----------
    grid : Grid
    theta_rad : float
        Slope θ [rad], 0 ≤ θ < π/2.
    friction : FrictionLaw
        One of :mod:`pillarflow.transient.friction`.
    params : ModelParams
        g, β, C_d (and the defaults of the laws) are taken from here.
    forest : ForestField, optional
        χ and D fields (default: no pillars).
    boundaries : Boundaries
    scheme : SchemeOptions
    """

    grid: Grid
    theta_rad: float
    friction: FrictionLaw
    params: ModelParams = PAPER
    forest: ForestField | None = None
    boundaries: Boundaries = field(default_factory=Boundaries)
    scheme: SchemeOptions = field(default_factory=SchemeOptions)
    _chi: np.ndarray = field(init=False, repr=False)
    _dfield: np.ndarray = field(init=False, repr=False)
    _chid: np.ndarray = field(init=False, repr=False)
    _work: dict = field(init=False, repr=False)
    _lawp: np.ndarray = field(init=False, repr=False)
    _codes: np.ndarray = field(init=False, repr=False)
    _fpar: np.ndarray = field(init=False, repr=False)
    _rate_key: tuple | None = field(init=False, repr=False, default=None)
    _rate: float = field(init=False, repr=False, default=0.0)
    _entry: Callable | None = field(init=False, repr=False, default=None)
    _last_raw: tuple = field(init=False, repr=False, default=(0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        check_range("theta_deg", math.degrees(scalar("theta_rad", self.theta_rad)), 0.0, 90.0,
                    low_inclusive=True)
        g = self.grid
        if self.forest is None:
            self.forest = ForestField(np.zeros((g.ny, g.nx)),
                                      np.full((g.ny, g.nx), self.params.drag.pillar_diameter_m))
        for name in ("chi_m2", "pillar_diameter_m"):
            arr = getattr(self.forest, name)
            if np.shape(arr) != (g.ny, g.nx):
                raise ParameterError(f"forest.{name} has shape {np.shape(arr)}; "
                                     f"expected (ny, nx) = {(g.ny, g.nx)}")
        self._codes = self.boundaries.codes()
        self._chi = g.field(self.forest.chi_m2)
        self._dfield = g.field(self.forest.pillar_diameter_m)
        fill_field_ghosts(self._chi, self._codes, g.dims)
        fill_field_ghosts(self._dfield, self._codes, g.dims)
        self._chid = self._chi * self._dfield
        self._work = nb.kernel_arrays(g.shape)
        self._lawp = np.ascontiguousarray(self.friction.kernel_params(), dtype=float)
        self._fpar = np.zeros(nb.N_FPAR)
        gr = self.params.setup.g_m_s2
        self._fpar[[nb.F_DX, nb.F_DY, nb.F_G, nb.F_GC, nb.F_GSIN, nb.F_HDRY, nb.F_BETA,
                    nb.F_CD]] = (g.dx, g.dy, gr, gr * math.cos(self.theta_rad),
                                 gr * math.sin(self.theta_rad), self.scheme.h_dry_m,
                                 self.params.drag.beta, self.params.drag.cd)

    @property
    def g(self) -> float:
        return self.params.setup.g_m_s2

    def stable_dt(self, state: State, *, inflow_h_m: float = 0.0,
                  inflow_q_m2_s: float = 0.0) -> float:
        """CFL time step [s] for the state (and the inflow state, if any).

        The rate max((|u|+c)/dx + (|v|+c)/dy) of a state that the numba backend has just
        stepped comes from the step itself (the kernel computes it while writing the new
        state); a state changed otherwise (a new state, a new time, other arrays) gets it
        recomputed. After editing ``state.q`` in place by hand without changing
        ``state.time_s``, call :meth:`forget_rate`.
        """
        gc = self.g * math.cos(self.theta_rad)
        g = self.grid
        if self._rate_key is not None and self._rate_key == self._key(state):
            rate = self._rate
        else:
            rate = nb.max_rate(state.q, g.dx, g.dy, gc, self.scheme.h_dry_m, g.dims == 2)
        if inflow_q_m2_s > 0 and inflow_h_m > 0:
            c = math.sqrt(gc * inflow_h_m)
            # the inflow may run onto a dry bed, whose front moves at u + 2c (Ritter)
            rate = max(rate, (inflow_q_m2_s / inflow_h_m + 2.0 * c) / g.dx
                       + (c / g.dy if g.dims == 2 else 0.0))
        if rate == 0:
            return self.scheme.dt_max_s
        return min(self.scheme.cfl / rate, self.scheme.dt_max_s)

    @staticmethod
    def _key(state: State) -> tuple:
        return (id(state), id(state.q), state.q.ctypes.data, state.time_s)

    def forget_rate(self) -> None:
        """Drop the CFL rate kept from the last step (see :meth:`stable_dt`)."""
        self._rate_key = None

    def _kernel_call(self, q: np.ndarray) -> tuple[Callable[..., tuple[float, float, float]],
                                                    tuple]:
        """The numba step kernel and its arguments for the state array ``q``: one step is
        ``kernel(*args)``, with dt and the inflow in ``self._fpar`` (as :meth:`step` does)."""
        w = self._work
        s = self.scheme
        return nb.step, (q, w["q1"], w["prim"], w["inert"], w["rows"], self._chid,
                         self._fpar, self._codes, s.order, int(s.limiter), self.grid.dims == 2,
                         *self.friction.KERNELS, self._lawp)

    def compiled_step(self, state: State) -> CompiledStep:
        """This solver's step bound to ``state``, for the run controller's compiled loop.

        See :class:`~pillarflow.transient.scenario.CompiledStep`. The numba backend gives
        its step kernel (called inside the compiled loop); the NumPy backend gives a Python
        step with the same contract (the controller then runs the same loop in Python).
        """
        from .scenario import CompiledStep

        g = self.grid
        s = self.scheme
        gc = self.g * math.cos(self.theta_rad)
        if self._rate_key is not None and self._rate_key == self._key(state):
            rate0 = self._rate
        else:
            rate0 = float(nb.max_rate(state.q, g.dx, g.dy, gc, s.h_dry_m, g.dims == 2))
        hint = 0
        if type(self).step is not _SOLVER_STEP:
            # step() is replaced (a subclass, or a test that wraps it to kill a run): the
            # loop runs in Python through it, one step per call, with its raw fluxes
            fp = np.zeros(nb.N_FPAR)
            hint = 1

            def kernel(q: np.ndarray, fp: np.ndarray) -> tuple[float, float, float]:
                self.step(state, fp[nb.F_DT], inflow_q_m2_s=fp[nb.F_QIN],
                          inflow_h_m=fp[nb.F_HIN])
                return self._last_raw

            args = (state.q, fp)
        elif s.backend is Backend.NUMBA:
            kernel, args = self._kernel_call(state.q)
            fp = self._fpar
        else:
            fp = np.zeros(nb.N_FPAR)

            def kernel(q: np.ndarray, fp: np.ndarray) -> tuple[float, float, float]:
                f_lo, f_hi = npy.ssp_step(
                    q, self._chi, self._dfield, fp[nb.F_DT], g.dx, g.dy, self.g,
                    self.theta_rad, s.h_dry_m, s.order, int(s.limiter), g.dims == 2,
                    self._codes, fp[nb.F_QIN], fp[nb.F_HIN], self.friction,
                    self.params.drag.beta, self.params.drag.cd)
                return f_lo, f_hi, float(nb.max_rate(q, g.dx, g.dy, gc, s.h_dry_m,
                                                     g.dims == 2))

            args = (state.q, fp)
        self._rate_key = None  # the controller's loop steps the state from here on
        return CompiledStep(kernel=kernel, args=args, q=state.q, fp=fp, slot_dt=nb.F_DT,
                            slot_q_in=nb.F_QIN, slot_h_in=nb.F_HIN, dx_m=g.dx, dy_m=g.dy,
                            two_d=g.dims == 2, cfl=s.cfl, dt_max_s=s.dt_max_s,
                            h_dry_m=s.h_dry_m, g_cos_m_s2=gc, initial_rate=rate0,
                            max_steps_per_call=hint)

    def step(self, state: State, dt: float, *, inflow_q_m2_s: float = 0.0,
             inflow_h_m: float = 0.0) -> tuple[float, float]:
        """Advance ``state`` in place by ``dt``.

        ``inflow_q_m2_s`` is the volume flux per unit width [m²/s] through the upslope face
        (with an ``inflow`` boundary there), entering with thickness ``inflow_h_m``.
        Returns the volumes [m³] that crossed the upslope face (inwards) and the downslope
        face (outwards) during the step.
        """
        if inflow_q_m2_s > 0:
            if self.boundaries.x_lo is not BC.INFLOW:
                raise ParameterError("inflow_q_m2_s > 0 needs boundaries.x_lo = inflow")
            check_range("inflow_h_m", inflow_h_m, 0.0)
        g = self.grid
        s = self.scheme
        self._rate_key = None
        if s.backend is Backend.NUMBA:
            fp = self._fpar
            fp[nb.F_DT] = dt
            fp[nb.F_QIN] = inflow_q_m2_s
            fp[nb.F_HIN] = inflow_h_m
            kernel, args = self._kernel_call(state.q)
            q = state.q
            if q.dtype == np.float64 and q.flags.c_contiguous and q.flags.writeable:
                # the kernel's compiled entry point: no per-call type dispatch
                if self._entry is None:
                    self._entry = nb.step_entry(*args)
                kernel = self._entry
            f_lo, f_hi, rate = kernel(*args)
            state.time_s += dt
            self._rate = rate
            self._rate_key = self._key(state)
            self._last_raw = (f_lo, f_hi, rate)
            return f_lo * g.dy * dt, f_hi * g.dy * dt
        f_lo, f_hi = npy.ssp_step(
            state.q, self._chi, self._dfield, dt, g.dx, g.dy, self.g, self.theta_rad,
            s.h_dry_m, s.order, int(s.limiter), g.dims == 2, self._codes, inflow_q_m2_s,
            inflow_h_m, self.friction, self.params.drag.beta, self.params.drag.cd)
        state.time_s += dt
        self._last_raw = (f_lo, f_hi, float(nb.max_rate(
            state.q, g.dx, g.dy, self.g * math.cos(self.theta_rad), s.h_dry_m, g.dims == 2)))
        return f_lo * g.dy * dt, f_hi * g.dy * dt

    def advance(self, state: State, t_end_s: float, *,
                callback: Callable[[State, float], None] | None = None,
                max_steps: int = 10_000_000) -> int:
        """Advance a state without inflow until ``t_end_s``; returns the number of steps.

        ``callback(state, dt)`` is called after each step.
        """
        n = 0
        while state.time_s < t_end_s * (1 - 1e-15):
            dt = min(self.stable_dt(state), t_end_s - state.time_s)
            self.step(state, dt)
            n += 1
            if callback is not None:
                callback(state, dt)
            if n >= max_steps:
                raise ConvergenceError(f"max_steps = {max_steps} reached at t = "
                                       f"{state.time_s} s before t_end_s = {t_end_s}")
        return n


_SOLVER_STEP = Solver.step
