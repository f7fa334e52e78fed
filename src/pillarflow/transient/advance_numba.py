"""The controller's compiled time loop: many steps, bookkeeping and recording per call.

:func:`advance` runs the time loop of :class:`~pillarflow.transient.controller.Controller`
between two returns to Python: it chooses each time step (CFL, the inflow's front speed,
the next sample time), sets the supply's flux through the inflow face, calls the
scenario's compiled step kernel, books the mass that entered and left, keeps the peak
fields, records one row of the time series at every sample time and tests the stopping
rules there. It returns to Python only when a snapshot is due, the series buffer is full,
a given number of steps is done (progress, checkpoints), the end time is reached or a
stopping rule fired. Nothing is allocated; every number the loop carries between calls
lives in the ``book`` vector, so a run resumed from a checkpoint of ``book``, the state,
the series and the peaks continues bitwise as if it had not stopped.

The step kernel is passed as a first-class function (a function pointer of the signature
built from its arguments, :func:`advance_for`), so the loop is compiled once per argument
signature (cached on disk) and not once per friction law or scenario, and the kernel is
not inlined and optimised again.

Contract of a step kernel: ``kernel(*args) -> (f_in, f_out, rate)`` advances the state
array (one of ``args``) in place by the time step found in ``fp[slot_dt]`` (``fp`` is one
of ``args``), with the inflow flux per unit width ``fp[slot_q_in]`` [m²/s] and thickness
``fp[slot_h_in]`` [m] at the upslope face; ``f_in`` and ``f_out`` are the time-weighted
sums over the rows of the volume fluxes per unit width through the upslope and downslope
faces [m²/s] (the volumes are f dy dt), and ``rate`` is max((|u| + c)/dx + (|v| + c)/dy)
of the new state [1/s] (c = √(g cosθ h)).

The time-step rule is the solver's (:meth:`~pillarflow.transient.solver.Solver.stable_dt`)
::

    dt = min(cfl / r, dt_max, t_next - t),   r = max(rate, (q_in/h_in + 2 c_in)/dx
                                                    [+ c_in/dy in 2D])  while supplied,

(2 c_in: a front running onto a dry bed moves at u + 2c, Ritter), and the supply's flux
is cut to what is left: q = min(q_in, M_left / (ρ W dt)).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from numba import njit, types

from .._numba_cache import cache_option

_JIT = {"cache": cache_option(__file__), "error_model": "numpy"}

# -- book: every number the loop carries from call to call --------------------------------
B_T = 0  #: time [s]
B_RATE = 1  #: CFL rate of the current state [1/s]
B_SUPPLY_KG = 2  #: mass left in the supply [kg]
B_OUT_KG = 3  #: mass that left through the downslope face [kg]
B_IN_KG = 4  #: mass that entered through the upslope face [kg]
B_STEPS = 5  #: time steps taken
B_K_SAMPLE = 6  #: index of the next sample (its time is k dt_sample)
B_ROWS = 7  #: rows of the series written
B_KE_PEAK_J = 8  #: largest kinetic energy recorded [J]
B_STEADY_SINCE_S = 9  #: time since which the steady test holds (−1: it does not)
B_STOP = 10  #: stopping rule that ended the run (STOP_*)
B_WALL_S = 11  #: wall time spent [s] (kept by the controller)
B_K_SNAP = 12  #: index of the next snapshot (its time is k snapshot_every_s)
B_SNAPS = 13  #: snapshots written
N_BOOK = 14

# -- ctl: settings of the loop -------------------------------------------------------------
C_T_END = 0  #: end time [s]
C_DT_SAMPLE = 1  #: sampling interval of the series [s]
C_SNAP_EVERY = 2  #: interval of the snapshots [s] (0: none in the loop)
C_N_MAX = 3  #: steps allowed in this call
C_CFL = 4
C_DT_MAX = 5  #: largest time step [s]
C_DX = 6  #: cell size along x [m]
C_DY = 7  #: cell size along y [m]
C_GC = 8  #: g cos θ [m/s²]
C_H_DRY = 9  #: dry threshold [m]
C_Q_IN = 10  #: supply's volume flux per unit width [m²/s]
C_H_IN = 11  #: supply's inflow thickness [m]
C_RHO = 12  #: bulk density of the flowing material [kg/m³]
C_WIDTH = 13  #: width of the inflow face [m]
C_EMPTY_KG = 14  #: supply counted as empty below this mass [kg]
C_STEADY_PER_S = 15  #: steady test: relative change of q per second below this (0: off)
C_STEADY_FOR_S = 16  #: ... held for this long [s]
C_KE_FRACTION = 17  #: stop when KE ≤ this × its peak (0: off)
C_ARREST = 18  #: stop when every cell is at rest (1: on)
C_MIN_T = 19  #: no stopping rule fires before this time [s]
C_PEAKS = 20  #: keep the peak fields (1: on)
C_TWO_D = 21  #: 1 in 2D
C_SNAP_HOOK = 22  #: 1: return to Python after each snapshot (a hook adds fields)
N_CTL = 23

# -- columns of the series -----------------------------------------------------------------
S_TIME = 0
S_OUT_KG = 1
S_SUPPLY_KG = 2
S_PLANE_KG = 3
S_INFLOW_KG_S = 4
S_KE_J = 5
S_SPEED_MAX = 6
N_SERIES_FIXED = 7
SERIES_NAMES = ("time_s", "outflow_kg", "supply_kg", "plane_kg", "inflow_kg_s",
                "kinetic_energy_J", "speed_max_m_s")
"""Names of the fixed columns; the probes' mean thicknesses follow."""

# -- return codes and stopping rules -------------------------------------------------------
R_CHUNK, R_SNAPSHOT, R_FULL, R_DONE, R_STOP, R_NONFINITE = range(6)
"""Returns of the loop: steps of the call done, a snapshot taken (hook), a buffer full,
end time, stopping rule, non-finite state."""
STOP_NONE, STOP_STEADY, STOP_ARREST, STOP_KE_FRACTION = range(4)
STOP_NAMES = ("t_end", "steady", "arrest", "ke_fraction")

NG = 2


@njit(**_JIT)
def record_sample(q, book, ctl, series, area, probe_w, q_prev):
    """Write one row of the series at the current time; returns R_NONFINITE or 0.

    Plane mass ρ Σ h A, kinetic energy ½ ρ Σ |hu|²/h A, the largest speed, and each
    probe's weighted mean thickness Σ w h (weights of a probe sum to 1).
    """
    nyt, nxt = q.shape[1], q.shape[2]
    h_dry = ctl[C_H_DRY]
    rho = ctl[C_RHO]
    vol = 0.0
    ke2 = 0.0
    smax = 0.0
    for j in range(NG, nyt - NG):
        for i in range(NG, nxt - NG):
            h = q[0, j, i]
            a = area[j - NG, i - NG]
            vol += h * a
            if h > h_dry:
                m2 = q[1, j, i] * q[1, j, i] + q[2, j, i] * q[2, j, i]
                ke2 += m2 / h * a
                s = math.sqrt(m2) / h
                if s > smax:
                    smax = s
    row = int(book[B_ROWS])
    series[row, S_TIME] = book[B_T]
    series[row, S_OUT_KG] = book[B_OUT_KG]
    series[row, S_SUPPLY_KG] = book[B_SUPPLY_KG]
    plane = rho * vol
    series[row, S_PLANE_KG] = plane
    supplied = book[B_SUPPLY_KG] > ctl[C_EMPTY_KG] and ctl[C_Q_IN] > 0.0
    series[row, S_INFLOW_KG_S] = rho * ctl[C_Q_IN] * ctl[C_WIDTH] if supplied else 0.0
    ke = 0.5 * rho * ke2
    series[row, S_KE_J] = ke
    series[row, S_SPEED_MAX] = smax
    for k in range(probe_w.shape[0]):
        acc = 0.0
        for j in range(NG, nyt - NG):
            for i in range(NG, nxt - NG):
                acc += probe_w[k, j - NG, i - NG] * q[0, j, i]
        series[row, N_SERIES_FIXED + k] = acc
    book[B_ROWS] = row + 1
    if ke > book[B_KE_PEAK_J]:
        book[B_KE_PEAK_J] = ke
    if not (math.isfinite(plane) and math.isfinite(book[B_OUT_KG]) and math.isfinite(ke)):
        return R_NONFINITE
    return 0


@njit(**_JIT)
def _stopping_rule(q, book, ctl, series, q_prev):
    """The stopping rule that holds at the sample just recorded (STOP_NONE if none)."""
    row = int(book[B_ROWS]) - 1
    t = book[B_T]
    nyt, nxt = q.shape[1], q.shape[2]
    steady_on = ctl[C_STEADY_PER_S] > 0.0
    change = 0.0
    size = 0.0
    if steady_on:
        for c in range(3):
            for j in range(NG, nyt - NG):
                for i in range(NG, nxt - NG):
                    v = q[c, j, i]
                    change += abs(v - q_prev[c, j - NG, i - NG])
                    size += abs(v)
                    q_prev[c, j - NG, i - NG] = v
    if t < ctl[C_MIN_T]:
        return STOP_NONE
    supplied = book[B_SUPPLY_KG] > ctl[C_EMPTY_KG] and ctl[C_Q_IN] > 0.0
    if steady_on:
        rel = change / size / ctl[C_DT_SAMPLE] if size > 0.0 else 0.0
        if rel < ctl[C_STEADY_PER_S]:
            if book[B_STEADY_SINCE_S] < 0.0:
                book[B_STEADY_SINCE_S] = t
            if t - book[B_STEADY_SINCE_S] >= ctl[C_STEADY_FOR_S] * (1.0 - 1e-12):
                return STOP_STEADY
        else:
            book[B_STEADY_SINCE_S] = -1.0
    if supplied:
        return STOP_NONE
    if ctl[C_ARREST] > 0.0 and series[row, S_SPEED_MAX] == 0.0:
        moving = False
        for c in range(1, 3):
            for j in range(NG, nyt - NG):
                for i in range(NG, nxt - NG):
                    if q[c, j, i] != 0.0:
                        moving = True
        if not moving:
            return STOP_ARREST
    frac = ctl[C_KE_FRACTION]
    if frac > 0.0 and book[B_KE_PEAK_J] > 0.0 and series[row, S_KE_J] <= frac * book[
            B_KE_PEAK_J]:
        return STOP_KE_FRACTION
    return STOP_NONE


@njit(**_JIT)
def _update_peaks(q, peaks, h_dry):
    nyt, nxt = q.shape[1], q.shape[2]
    for j in range(NG, nyt - NG):
        for i in range(NG, nxt - NG):
            h = q[0, j, i]
            if h > peaks[0, j - NG, i - NG]:
                peaks[0, j - NG, i - NG] = h
            if h > h_dry:
                s = math.sqrt(q[1, j, i] * q[1, j, i] + q[2, j, i] * q[2, j, i]) / h
                if s > peaks[1, j - NG, i - NG]:
                    peaks[1, j - NG, i - NG] = s


@njit(**_JIT)
def take_snapshot(q, book, ctl, snap_t, snaps):
    """Write h, u, v of the interior into ``snaps[n]`` (u = hu/h where h > h_dry, else 0)
    and the time into ``snap_t[n]``, n = book[B_SNAPS]; the caller checks the capacity."""
    nyt, nxt = q.shape[1], q.shape[2]
    h_dry = ctl[C_H_DRY]
    k = int(book[B_SNAPS])
    for j in range(NG, nyt - NG):
        for i in range(NG, nxt - NG):
            h = q[0, j, i]
            snaps[k, 0, j - NG, i - NG] = h
            wet = h > h_dry
            snaps[k, 1, j - NG, i - NG] = q[1, j, i] / h if wet else 0.0
            snaps[k, 2, j - NG, i - NG] = q[2, j, i] / h if wet else 0.0
    snap_t[k] = book[B_T]
    book[B_SNAPS] = k + 1


def _advance(step, args, q, fp, slots, ctl, book, series, area, probe_w, peaks, q_prev,
             snap_t, snaps):
    """The time loop between two returns to Python (see the module docstring).

    Returns one of R_CHUNK, R_SNAPSHOT, R_FULL, R_DONE, R_STOP, R_NONFINITE.
    """
    t_end = ctl[C_T_END]
    dts = ctl[C_DT_SAMPLE]
    n_max = ctl[C_N_MAX]
    cfl = ctl[C_CFL]
    dt_max = ctl[C_DT_MAX]
    dx = ctl[C_DX]
    dy = ctl[C_DY]
    gc = ctl[C_GC]
    qv = ctl[C_Q_IN]
    h_in = ctl[C_H_IN]
    rho = ctl[C_RHO]
    width = ctl[C_WIDTH]
    empty = ctl[C_EMPTY_KG]
    two_d = ctl[C_TWO_D] > 0.0
    peaks_on = ctl[C_PEAKS] > 0.0
    h_dry = ctl[C_H_DRY]
    i_dt, i_qin, i_hin = slots[0], slots[1], slots[2]
    n = 0
    while True:
        t = book[B_T]
        rows = int(book[B_ROWS])
        if not t < t_end * (1 - 1e-14) and rows > 0 and series[rows - 1, S_TIME] == t:
            return R_DONE
        t_next = min(book[B_K_SAMPLE] * dts, t_end)
        if t < t_next * (1 - 1e-14):
            if n >= n_max:
                return R_CHUNK
            supply = book[B_SUPPLY_KG]
            full = supply > empty and qv > 0.0
            r = book[B_RATE]
            if full and h_in > 0.0:
                c = math.sqrt(gc * h_in)
                ri = (qv / h_in + 2.0 * c) / dx + (c / dy if two_d else 0.0)
                r = max(r, ri)
            dt = dt_max if r == 0 else min(cfl / r, dt_max)
            dt = min(dt, t_next - t)
            q_now = 0.0
            if full:
                q_now = min(qv, supply / (rho * width * dt))
            fp[i_dt] = dt
            fp[i_qin] = q_now
            fp[i_hin] = h_in
            f_in, f_out, rate = step(*args)
            book[B_T] = t + dt
            book[B_RATE] = rate
            v_in = f_in * dy * dt
            v_out = f_out * dy * dt
            book[B_SUPPLY_KG] = supply - rho * v_in
            book[B_OUT_KG] += rho * v_out
            book[B_IN_KG] += rho * v_in
            book[B_STEPS] += 1
            if peaks_on:
                _update_peaks(q, peaks, h_dry)
            n += 1
            continue
        # a sample is due (and a snapshot with it when its time has come)
        every = ctl[C_SNAP_EVERY]
        snap_due = every > 0.0 and t >= book[B_K_SNAP] * every * (1 - 1e-12)
        if book[B_ROWS] >= series.shape[0] or (snap_due and book[B_SNAPS] >= snaps.shape[0]):
            return R_FULL
        if record_sample(q, book, ctl, series, area, probe_w, q_prev) != 0:
            return R_NONFINITE
        book[B_K_SAMPLE] += 1
        stop = _stopping_rule(q, book, ctl, series, q_prev)
        if stop != STOP_NONE:
            book[B_STOP] = stop
            return R_STOP
        if not t < t_end * (1 - 1e-14):
            return R_DONE
        if snap_due:
            take_snapshot(q, book, ctl, snap_t, snaps)
            book[B_K_SNAP] += 1
            if ctl[C_SNAP_HOOK] > 0.0:
                return R_SNAPSHOT


python_loop = _advance
"""The loop run as Python (one kernel call from Python per step), same arithmetic."""


def _typeof(value: Any) -> types.Type:
    return numba.typeof(value)


@functools.cache
def _compiled(sig: Any) -> Callable[..., int]:
    # not cached on disk: the signature holds the step kernel's function type, which
    # numba's cache index does not find again in another process (each process would add
    # a new entry); the loop is small and compiles in about a second
    return njit(sig, cache=False, error_model="numpy")(_advance)


def _quick_key(kernel: Any, args: tuple) -> tuple:
    """A cheap key that determines the numba types of (kernel, args)."""
    out: list[Any] = [id(kernel)]
    for a in args:
        if isinstance(a, np.ndarray):
            out.append((a.dtype.str, a.ndim, a.flags.c_contiguous, a.flags.writeable))
        elif isinstance(a, (bool, int, float)):
            out.append(type(a))
        else:
            out.append(id(a))
    return tuple(out)


_BY_KEY: dict[tuple, Callable[..., int]] = {}


def advance_for(kernel: Any, args: tuple) -> Callable[..., int]:
    """The compiled loop for a step kernel and its arguments (compiled once per signature).

    A ``kernel`` that is not a numba dispatcher (a Python step, the NumPy oracle) gets the
    same loop run as Python.
    """
    if not isinstance(kernel, numba.core.registry.CPUDispatcher):
        return _advance
    key = _quick_key(kernel, args)
    found = _BY_KEY.get(key)
    if found is not None:
        return found
    arg_types = tuple(_typeof(a) for a in args)
    step_t = types.FunctionType(types.UniTuple(types.float64, 3)(*arg_types))
    f8 = types.Array(types.float64, 1, "C")
    f2 = types.Array(types.float64, 2, "C")
    f3 = types.Array(types.float64, 3, "C")
    f4 = types.Array(types.float64, 4, "C")
    sig = types.int64(step_t, types.Tuple(arg_types), f3, f8,
                      types.UniTuple(types.int64, 3), f8, f8, f2, f2, f3, f3, f3, f8, f4)
    loop = _compiled(sig)
    _BY_KEY[key] = loop
    return loop


def new_book() -> np.ndarray:
    """A fresh ``book`` (time 0, nothing booked, steady test not holding)."""
    b = np.zeros(N_BOOK)
    b[B_STEADY_SINCE_S] = -1.0
    return b


def new_ctl() -> np.ndarray:
    return np.zeros(N_CTL)
