"""The run controller: the one time loop of every transient run, its outputs and its stops.

A :class:`~pillarflow.transient.scenario.Scenario` supplies the grid, the initial state,
the compiled step (boundaries, sources, friction inside), the supply that feeds the
inflow face and the probes; the :class:`Controller` runs it (the Controller/Solver split
of PyClaw, Ketcheson et al., SIAM J. Sci. Comput. 34, C210 (2012)):

* the time loop, compiled (:mod:`~pillarflow.transient.advance_numba`): many steps per
  call, the mass booked in and out, the time series recorded at ``sample_every_s`` and the
  peak fields kept inside compiled code; Python only takes the snapshots, prints progress
  and writes checkpoints between calls;
* outputs (:class:`OutputPlan`): the series (time, mass out, supply left, mass on the
  plane, inflow, kinetic energy, largest speed, each probe's mean thickness), snapshots of
  h, u, v (and any fields a hook adds), peak fields (max h and max speed per cell);
* stopping rules (:class:`StopRules`): the end time, a steady state (relative change of q
  per second below a tolerance for a while), arrest (every cell at rest, no supply), and
  the kinetic energy down to a fraction of its peak (no supply);
* checkpoints every ``checkpoint_every_s`` of wall time (atomic ``.npz``) and resume: a
  resumed run continues bitwise as if it had not stopped;
* progress on stderr from the first second.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from .._fs import atomic_path, open_npz
from .._validate import check_range, scalar
from ..errors import ConvergenceError, ParameterError
from . import advance_numba as adv
from .scenario import CompiledStep, Scenario, Supply
from .state import State


@dataclass(frozen=True, slots=True, kw_only=True)
class StopRules:
    """When a run ends: at ``t_end_s`` or when the first enabled rule holds at a sample.

    Parameters
    ----------
    t_end_s : float
        End time [s].
    steady_rel_change_per_s : float
        Steady state: stop when Σ|q(t) − q(t − Δ)| / Σ|q(t)| / Δ over one sampling interval
        Δ stays below this [1/s] for ``steady_for_s`` seconds (0: off).
    steady_for_s : float
        How long the steady test must hold [s].
    arrest : bool
        Stop when every cell is at rest (all momenta exactly 0) and no supply is feeding.
    ke_fraction : float
        Stop when the kinetic energy has fallen to this fraction of its peak and no supply
        is feeding (0: off).
    min_time_s : float
        No rule but the end time fires before this time [s].
    max_steps : int
        A run that needs more steps fails (:class:`~pillarflow.errors.ConvergenceError`).
    """

    t_end_s: float
    steady_rel_change_per_s: float = 0.0
    steady_for_s: float = 1.0
    arrest: bool = False
    ke_fraction: float = 0.0
    min_time_s: float = 0.0
    max_steps: int = 100_000_000

    def __post_init__(self) -> None:
        check_range("t_end_s", scalar("t_end_s", self.t_end_s), 0.0, low_inclusive=True)
        check_range("steady_rel_change_per_s", scalar(
            "steady_rel_change_per_s", self.steady_rel_change_per_s), 0.0, low_inclusive=True)
        check_range("steady_for_s", scalar("steady_for_s", self.steady_for_s), 0.0,
                    low_inclusive=True)
        check_range("ke_fraction", scalar("ke_fraction", self.ke_fraction), 0.0, 1.0,
                    low_inclusive=True)
        check_range("min_time_s", scalar("min_time_s", self.min_time_s), 0.0,
                    low_inclusive=True)
        if int(self.max_steps) < 1:
            raise ParameterError(f"max_steps = {self.max_steps!r}; valid range: >= 1")


@dataclass(frozen=True, slots=True, kw_only=True)
class OutputPlan:
    """What the controller records.

    Parameters
    ----------
    sample_every_s : float
        Interval of the time series [s] (the stopping rules are tested there too).
    snapshot_every_s : float or None
        Interval of the field snapshots [s] (None: only the first and the last).
    peak_fields : bool
        Keep max h [m] and max speed [m/s] of every cell over the run (every step).
    snapshot_hook : callable, optional
        ``hook(state) -> {name: array (ny, nx)}``: extra fields stored with each snapshot.
    """

    sample_every_s: float = 0.02
    snapshot_every_s: float | None = 1.0
    peak_fields: bool = False
    snapshot_hook: Callable[[State], dict[str, np.ndarray]] | None = None

    def __post_init__(self) -> None:
        check_range("sample_every_s", scalar("sample_every_s", self.sample_every_s), 0.0)
        if self.snapshot_every_s is not None:
            check_range("snapshot_every_s", scalar("snapshot_every_s",
                                                   self.snapshot_every_s), 0.0)


@dataclass(slots=True)
class RunRecord:
    """What a controlled run produced.

    ``series`` holds the columns of :data:`~pillarflow.transient.advance_numba.
    SERIES_NAMES` (``time_s``, ``outflow_kg``, ``supply_kg``, ``plane_kg``,
    ``inflow_kg_s``, ``kinetic_energy_J``, ``speed_max_m_s``) and ``probe_<name>_m`` for
    each probe; ``snapshots`` the fields ``h_m``, ``u_m_s``, ``v_m_s`` (and the hook's)
    of shape (n_snapshots, ny, nx) at ``snapshot_time_s``; ``peaks`` (``h_max_m``,
    ``speed_max_m_s``, shape (ny, nx)) when asked for. ``stop_reason`` is ``t_end``,
    ``steady``, ``arrest`` or ``ke_fraction``.
    """

    series: dict[str, np.ndarray]
    snapshot_time_s: np.ndarray
    snapshots: dict[str, np.ndarray]
    peaks: dict[str, np.ndarray] | None
    state: State
    n_steps: int
    wall_s: float
    stop_reason: str
    stop_time_s: float
    supply_kg: float
    inflow_kg: float
    outflow_kg: float


@dataclass(slots=True)
class _Buffers:
    """The arrays the compiled loop writes into (grown by the controller when full)."""

    series: np.ndarray  # (rows, columns)
    snap_t: np.ndarray  # (n,)
    snaps: np.ndarray  # (n, 3, ny, nx): h, u, v
    hook_fields: dict[str, list[np.ndarray]] = field(default_factory=dict)

    def grow(self, book: np.ndarray) -> None:
        if book[adv.B_ROWS] >= self.series.shape[0]:
            self.series = np.concatenate([self.series, np.zeros_like(self.series)])
        if book[adv.B_SNAPS] >= self.snaps.shape[0]:
            n = max(2, self.snaps.shape[0])
            self.snaps = np.concatenate([self.snaps, np.zeros((n, *self.snaps.shape[1:]))])
            self.snap_t = np.concatenate([self.snap_t, np.zeros(n)])


class Controller:
    """Runs a scenario: the time loop, outputs, checkpoints, progress, stopping rules.

    Parameters
    ----------
    scenario : Scenario
    stop : StopRules
    outputs : OutputPlan
    checkpoint_path : path, optional
        Where to write the run's state every ``checkpoint_every_s`` of wall time (an
        ``.npz``, written atomically); removed when the run completes.
    checkpoint_every_s : float
    resume : bool
        Continue from ``checkpoint_path`` if it exists; it must have been written for the
        same scenario identity, stopping rules and outputs.
    progress : text stream or None
        Progress lines (default stderr), the first one at once.
    progress_every_s : float
        Wall seconds between progress lines.

    Examples
    --------
    >>> rec = Controller(scenario, StopRules(t_end_s=10.0), OutputPlan()).run()  # doctest: +SKIP
    """

    #: wall time one compiled call aims at [s] (progress and checkpoints come between calls)
    CALL_S = 0.25
    #: run the loop compiled (False: the same loop as Python, one kernel call per step;
    #: for benchmarks and tests)
    COMPILED = True

    def __init__(self, scenario: Scenario, stop: StopRules, outputs: OutputPlan | None = None,
                 *, checkpoint_path: Path | str | None = None,
                 checkpoint_every_s: float = 60.0, resume: bool = False,
                 progress: TextIO | None = sys.stderr, progress_every_s: float = 2.0) -> None:
        self.scenario = scenario
        self.stop = stop
        self.outputs = outputs or OutputPlan()
        self.checkpoint_path = Path(checkpoint_path) if checkpoint_path is not None else None
        self.checkpoint_every_s = float(checkpoint_every_s)
        self.resume = bool(resume)
        self.progress = progress
        self.progress_every_s = float(progress_every_s)

    # -- setup -------------------------------------------------------------------------
    def identity_json(self) -> str:
        """What a checkpoint must match: the scenario's identity, the rules and outputs."""
        o = self.outputs
        doc = {"scenario": self.scenario.identity(),
               "stop": {k: getattr(self.stop, k) for k in self.stop.__dataclass_fields__},
               "outputs": {"sample_every_s": o.sample_every_s,
                           "snapshot_every_s": o.snapshot_every_s,
                           "peak_fields": o.peak_fields}}
        return json.dumps(doc, sort_keys=True, default=str)

    def _ctl(self, cs: CompiledStep, supply: Supply | None, rho: float) -> np.ndarray:
        ctl = adv.new_ctl()
        s, o = self.stop, self.outputs
        ctl[adv.C_T_END] = s.t_end_s
        ctl[adv.C_DT_SAMPLE] = o.sample_every_s
        ctl[adv.C_SNAP_EVERY] = o.snapshot_every_s or 0.0
        ctl[adv.C_SNAP_HOOK] = 1.0 if o.snapshot_hook is not None else 0.0
        ctl[adv.C_CFL] = cs.cfl
        ctl[adv.C_DT_MAX] = cs.dt_max_s
        ctl[adv.C_DX] = cs.dx_m
        ctl[adv.C_DY] = cs.dy_m
        ctl[adv.C_GC] = cs.g_cos_m_s2
        ctl[adv.C_H_DRY] = cs.h_dry_m
        ctl[adv.C_RHO] = rho
        if supply is not None:
            ctl[adv.C_Q_IN] = supply.q_m2_s
            ctl[adv.C_H_IN] = supply.h_m
            ctl[adv.C_WIDTH] = supply.width_m
            ctl[adv.C_EMPTY_KG] = 1e-12 * max(supply.mass_kg, 1e-300)
        ctl[adv.C_STEADY_PER_S] = s.steady_rel_change_per_s
        ctl[adv.C_STEADY_FOR_S] = s.steady_for_s
        ctl[adv.C_KE_FRACTION] = s.ke_fraction
        ctl[adv.C_ARREST] = 1.0 if s.arrest else 0.0
        ctl[adv.C_MIN_T] = s.min_time_s
        ctl[adv.C_PEAKS] = 1.0 if o.peak_fields else 0.0
        ctl[adv.C_TWO_D] = 1.0 if cs.two_d else 0.0
        return ctl

    # -- the run -----------------------------------------------------------------------
    def run(self) -> RunRecord:
        """Run the scenario to its end or first stopping rule; returns the record."""
        sc = self.scenario
        o = self.outputs
        grid = sc.grid
        state = sc.initial_state()
        supply = sc.supply()
        rho = float(sc.rho_kg_m3) if supply is None else float(supply.rho_kg_m3)
        probes = dict(sc.probes())
        probe_w = np.ascontiguousarray(
            np.array([np.asarray(w, dtype=float) for w in probes.values()]).reshape(
                len(probes), grid.ny, grid.nx))
        area = np.ascontiguousarray(np.asarray(sc.cell_area_m2(), dtype=float).reshape(
            grid.ny, grid.nx))
        n_cols = adv.N_SERIES_FIXED + len(probes)
        t_end = self.stop.t_end_s
        every = o.snapshot_every_s
        rows = int(min(t_end / o.sample_every_s, 1e7)) + 2
        n_snap = int(min(t_end / every, 1e4)) + 2 if every is not None else 2
        buf = _Buffers(np.zeros((rows, n_cols)), np.zeros(n_snap),
                       np.zeros((n_snap, 3, grid.ny, grid.nx)))
        peaks = np.zeros((2, grid.ny, grid.nx))
        q_prev = np.ascontiguousarray(state.q[(slice(None), *grid.interior)])
        book = adv.new_book()
        book[adv.B_SUPPLY_KG] = supply.mass_kg if supply is not None else 0.0
        ident = self.identity_json()
        ckpt = self.checkpoint_path
        if self.resume and ckpt is not None and ckpt.exists():
            buf = self._load(ckpt, ident, state, book, buf, peaks, q_prev)
        cs = sc.compiled_step(state)
        if book[adv.B_K_SAMPLE] == 0:
            book[adv.B_RATE] = cs.initial_rate
        ctl = self._ctl(cs, supply, rho)
        loop = adv.advance_for(cs.kernel, cs.args) if self.COMPILED else adv.python_loop
        slots = (int(cs.slot_dt), int(cs.slot_q_in), int(cs.slot_h_in))
        if book[adv.B_K_SAMPLE] == 0:
            if adv.record_sample(state.q, book, ctl, buf.series, area, probe_w, q_prev) != 0:
                self._nonfinite(state)
            self._snapshot(state, book, ctl, buf)
            book[adv.B_K_SAMPLE] = book[adv.B_K_SNAP] = 1.0
        wall0 = time.perf_counter() - book[adv.B_WALL_S]
        last_ckpt = time.perf_counter()
        self._say(f"{sc.name}: t = {state.time_s:.3f} / {t_end:.3f} s, "
                  f"{grid.nx} x {grid.ny} cells")
        last_msg = time.perf_counter()
        # the first call: about CALL_S at 4 M cell-updates/s, then from the measured speed
        n_call = float(max(16.0, min(1e6, self.CALL_S * 4e6 / grid.n_cells)))
        while True:
            left = self.stop.max_steps - book[adv.B_STEPS]
            if left <= 0:
                raise ConvergenceError(
                    f"{sc.name}: max_steps = {self.stop.max_steps} reached at t = "
                    f"{book[adv.B_T]:.6g} s before t_end_s = {t_end}")
            ctl[adv.C_N_MAX] = min(n_call, left)
            if cs.max_steps_per_call > 0:
                ctl[adv.C_N_MAX] = min(ctl[adv.C_N_MAX], cs.max_steps_per_call)
            steps0 = book[adv.B_STEPS]
            t_call = time.perf_counter()
            code = self._call(loop, cs, slots, ctl, book, buf.series, area, probe_w, peaks,
                              q_prev, buf.snap_t, buf.snaps)
            state.time_s = float(book[adv.B_T])
            now = time.perf_counter()
            done = book[adv.B_STEPS] - steps0
            if code == adv.R_CHUNK and now > t_call:
                n_call = float(min(max(16.0, self.CALL_S * done / (now - t_call)), 1e8))
            if code == adv.R_NONFINITE:
                self._nonfinite(state)
            if code == adv.R_FULL:
                buf.grow(book)
                continue
            if code == adv.R_SNAPSHOT:
                self._hook(state, buf)
            if code in (adv.R_DONE, adv.R_STOP):
                break
            if self.progress is not None and now - last_msg > self.progress_every_s:
                self._say(self._progress_line(book, supply))
                last_msg = now
            if ckpt is not None and now - last_ckpt > self.checkpoint_every_s:
                book[adv.B_WALL_S] = now - wall0
                self._save(ckpt, ident, state, book, buf, peaks, q_prev)
                last_ckpt = now
        n = int(book[adv.B_SNAPS])
        if n == 0 or state.time_s > buf.snap_t[n - 1]:
            self._snapshot(state, book, ctl, buf)
        wall = time.perf_counter() - wall0
        book[adv.B_WALL_S] = wall
        rows = int(book[adv.B_ROWS])
        names = (*adv.SERIES_NAMES, *(f"probe_{k}_m" for k in probes))
        out = {k: buf.series[:rows, i].copy() for i, k in enumerate(names)}
        n = int(book[adv.B_SNAPS])
        snapshots = {k: buf.snaps[:n, i].copy() for i, k in enumerate(("h_m", "u_m_s",
                                                                        "v_m_s"))}
        snapshots.update({k: np.asarray(v, dtype=float) for k, v in buf.hook_fields.items()})
        reason = adv.STOP_NAMES[int(book[adv.B_STOP])]
        if ckpt is not None and ckpt.exists():
            ckpt.unlink()
        self._say(f"{sc.name}: done at t = {state.time_s:.3f} s ({reason}), "
                  f"{int(book[adv.B_STEPS])} steps, {wall:.2f} s")
        return RunRecord(
            series=out, snapshot_time_s=buf.snap_t[:n].copy(), snapshots=snapshots,
            peaks=({"h_max_m": peaks[0].copy(), "speed_max_m_s": peaks[1].copy()}
                   if o.peak_fields else None),
            state=state, n_steps=int(book[adv.B_STEPS]), wall_s=wall, stop_reason=reason,
            stop_time_s=float(book[adv.B_T]), supply_kg=float(book[adv.B_SUPPLY_KG]),
            inflow_kg=float(book[adv.B_IN_KG]), outflow_kg=float(book[adv.B_OUT_KG]))

    def _snapshot(self, state: State, book: np.ndarray, ctl: np.ndarray,
                  buf: _Buffers) -> None:
        if book[adv.B_SNAPS] >= buf.snaps.shape[0]:
            buf.grow(book)
        adv.take_snapshot(state.q, book, ctl, buf.snap_t, buf.snaps)
        self._hook(state, buf)

    def _hook(self, state: State, buf: _Buffers) -> None:
        hook = self.outputs.snapshot_hook
        if hook is not None:
            for k, a in hook(state).items():
                buf.hook_fields.setdefault(k, []).append(np.array(a, dtype=float))

    @staticmethod
    def _call(loop: Callable[..., int], cs: CompiledStep, slots: tuple[int, int, int],
              ctl: np.ndarray, book: np.ndarray, series: np.ndarray, area: np.ndarray,
              probe_w: np.ndarray, peaks: np.ndarray, q_prev: np.ndarray,
              snap_t: np.ndarray, snaps: np.ndarray) -> int:
        """One compiled call of the time loop (a seam for tests that kill a run)."""
        return int(loop(cs.kernel, cs.args, cs.q, cs.fp, slots, ctl, book, series, area,
                        probe_w, peaks, q_prev, snap_t, snaps))

    # -- helpers -----------------------------------------------------------------------
    def _say(self, text: str) -> None:
        if self.progress is not None:
            print(text, file=self.progress, flush=True)

    def _progress_line(self, book: np.ndarray, supply: Supply | None) -> str:
        line = (f"{self.scenario.name}: t = {book[adv.B_T]:8.3f} / {self.stop.t_end_s:.3f} s"
                f"   out = {book[adv.B_OUT_KG]:.4f} kg")
        if supply is not None:
            line += f"   supply = {book[adv.B_SUPPLY_KG]:.4f} kg"
        return line + f"   steps = {int(book[adv.B_STEPS])}"

    def _nonfinite(self, state: State) -> None:
        raise ConvergenceError(
            f"{self.scenario.name}: the solution became non-finite at t = "
            f"{state.time_s:.4g} s; valid range: a smaller cfl or order = 1")

    @staticmethod
    def _save(path: Path, ident: str, state: State, book: np.ndarray, buf: _Buffers,
              peaks: np.ndarray, q_prev: np.ndarray) -> None:
        rows = int(book[adv.B_ROWS])
        n = int(book[adv.B_SNAPS])
        hook = {f"hook_{k}": np.asarray(v, dtype=float) for k, v in buf.hook_fields.items()}
        with atomic_path(path, "checkpoint") as tmp, open(tmp, "wb") as fh:
            np.savez(fh, q=state.q, book=book, series=buf.series[:rows], peaks=peaks,
                     q_prev=q_prev, identity=np.array(ident), snap_t=buf.snap_t[:n],
                     snaps=buf.snaps[:n], hook_names=np.array(list(buf.hook_fields),
                                                               dtype=str), **hook)

    def _load(self, path: Path, ident: str, state: State, book: np.ndarray, buf: _Buffers,
              peaks: np.ndarray, q_prev: np.ndarray) -> _Buffers:
        with open_npz(path, "checkpoint") as data:  # damaged: one DataFormatError
            if str(data["identity"]) != ident or data["q"].shape != state.q.shape:
                raise ParameterError(f"checkpoint {str(path)!r} was written for another "
                                     "configuration; remove it or drop --resume")
            state.q[...] = data["q"]
            book[...] = data["book"]
            state.time_s = float(book[adv.B_T])
            peaks[...] = data["peaks"]
            q_prev[...] = data["q_prev"]
            for old, new in ((data["series"], buf.series), (data["snaps"], buf.snaps),
                             (data["snap_t"], buf.snap_t)):
                if old.shape[0] > new.shape[0]:
                    raise ParameterError(f"checkpoint {str(path)!r} holds more records "
                                         "than its configuration allows; remove it")
                new[:old.shape[0]] = old
            buf.hook_fields = {str(k): list(data[f"hook_{k}"]) for k in data["hook_names"]}
        self._say(f"resumed from {path} at t = {state.time_s:.3f} s")
        return buf


__all__ = ["Controller", "OutputPlan", "RunRecord", "StopRules"]


def describe(record: RunRecord) -> dict[str, Any]:
    """JSON-ready numbers of a record (steps, wall time, stop reason and time, masses)."""
    return {"n_steps": record.n_steps, "wall_s": record.wall_s,
            "stop_reason": record.stop_reason, "stop_time_s": record.stop_time_s,
            "supply_left_kg": record.supply_kg, "inflow_kg": record.inflow_kg,
            "outflow_kg": record.outflow_kg}
