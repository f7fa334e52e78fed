"""Thin fronts meeting held material (issue 19): the cases of the issue's lab table.

Shared by ``test_held_fronts.py`` and runnable as a script that prints the table (so that
the same cases can be measured on an older commit)::

    NUMBA_NUM_THREADS=1 .venv/bin/python tests/verification/transient/held_front_cases.py

Every case is built through the public API of :mod:`pillarflow.transient` only. The speed
bound of a case is the frictionless fall along the whole plane, √(2 g L sinθ) (L the
length of the plane: no grain can have fallen further), which no friction law, pressure
or wall can exceed for material released at rest.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from pillarflow.transient import (
    Boundaries,
    ForestField,
    Grid,
    SchemeOptions,
    Solver,
    State,
    make_friction,
)

G = 9.81
THETA_DEG = 30.0
LENGTH_M = 0.5
H_DRY_M = 1e-9  # the solver's default dry threshold
CHI_HOLD_M2 = 3.0e4  # forest density that holds an 8 mm layer at 30 deg (beta chi D h = 0.72)
D_PILLAR_M = 2e-3
X_PILE_M = 0.15  # upslope edge of the pile of the 1D front case [m]
# ... except for coulomb_viscous, whose film term stops thin tips (its front crawls at
# 8 mm/s): two dry cells from the block, so that its front gets there too
X_PILE_SLOW_M = {"coulomb_viscous": 0.07}
PILE_TIP_M = 0.006  # the pile of the one-step tip test


def speed_bound_m_s(length_m: float = LENGTH_M, theta_deg: float = THETA_DEG) -> float:
    """Frictionless fall along the plane, √(2 g L sinθ) [m/s]."""
    return math.sqrt(2 * G * length_m * math.sin(math.radians(theta_deg)))


@dataclass
class Outcome:
    """What a run measured: the largest speed |u| over wet cells (h > h_dry) at the end of
    every step [m/s], the largest cross-slope |v| [m/s], the smallest CFL step [s] (the
    last step, cut to the end time, excluded), the volume that left at the foot over the
    initial volume, the relative mass-budget error (plane + outflow against the start),
    the largest |hu|, |hv| of a dry cell [m²/s], the steps, whether the state stayed
    finite, the largest h reached in the probe cells (next to the held material: the
    front did arrive there) [m], the step floor of :func:`dt_floor_s` [s] and the volume
    the initially held cells lost over the initial volume."""

    speed_max: float
    v_max: float
    dt_min: float
    out_frac: float
    budget_err: float
    dry_momentum_max: float
    n_steps: int
    finite: bool
    probe_h_max: float
    dt_floor: float
    held_loss_frac: float = 0.0


def _run(solver: Solver, state: State, t_end_s: float, probe: np.ndarray,
         held: np.ndarray | None = None, max_steps: int = 200_000) -> Outcome:
    h_dry = solver.scheme.h_dry_m
    v0 = state.volume_m3()
    out = 0.0
    smax = vmax = dry_m = 0.0
    dt_min = math.inf
    n = 0
    probe_h = 0.0
    h_held0 = float(np.sum(state.h_m[held])) if held is not None else 0.0
    while state.time_s < t_end_s * (1 - 1e-12):
        dt_cfl = solver.stable_dt(state)
        dt = min(dt_cfl, t_end_s - state.time_s)
        if dt == dt_cfl:
            dt_min = min(dt_min, dt)
        _, f_out = solver.step(state, dt)
        out += f_out
        h = state.h_m
        wet = h > h_dry
        hu, hv = state.hu_m2_s, state.hv_m2_s
        if np.any(wet):
            smax = max(smax, float(np.max(np.abs(hu[wet]) / h[wet])))
            vmax = max(vmax, float(np.max(np.abs(hv[wet]) / h[wet])))
        if np.any(~wet):
            dry_m = max(dry_m, float(np.max(np.hypot(hu[~wet], hv[~wet]))))
        probe_h = max(probe_h, float(np.max(h[probe], initial=0.0)))
        n += 1
        finite = bool(np.all(np.isfinite(state.q)))
        if n >= max_steps or not finite:
            break
    err = abs(state.volume_m3() + out - v0) / v0
    loss = 0.0
    if held is not None:
        loss = (h_held0 - float(np.sum(state.h_m[held]))) * solver.grid.cell_area_m2 / v0
    return Outcome(smax, vmax, dt_min, out / v0, err, dry_m, n, finite, probe_h,
                   dt_floor_s(solver, v0, speed_bound_m_s()), max(loss, 0.0))


def _solver(grid: Grid, law: str, order: int, forest: ForestField | None,
            backend: str = "numba") -> Solver:
    return Solver(grid, theta_rad=math.radians(THETA_DEG), friction=make_friction(law),
                  forest=forest, boundaries=Boundaries(x_lo="wall", x_hi="outflow"),
                  scheme=SchemeOptions(order=order, h_dry_m=H_DRY_M, backend=backend))


def front_onto_pile_1d(law: str, order: int, *, pile: bool = True, nx: int = 50,
                       t_end_s: float = 0.8, backend: str = "numba") -> Outcome:
    """A 10 mm block released at rest on x < 0.05 m runs onto an 8 mm pile on
    0.15 ≤ x ≤ 0.25 m (coulomb_viscous: 0.07–0.17 m) held by a dense forest there (1D,
    30°, the 0.5 m plane); the probe is the cell just upslope of the pile."""
    grid = Grid(nx=nx, length_m=LENGTH_M, width_m=0.37)
    x = grid.x_m
    h = np.where(x < 0.05, 0.010, 0.0)
    forest = None
    x_pile = X_PILE_SLOW_M.get(law, X_PILE_M)
    if pile:
        h = h + np.where((x >= x_pile) & (x <= x_pile + 0.1), 0.008, 0.0)
        forest = ForestField.region(grid, CHI_HOLD_M2, D_PILLAR_M,
                                    x_range_m=(x_pile, x_pile + 0.1))
    solver = _solver(grid, law, order, forest, backend)
    probe = np.zeros((1, nx), bool)
    probe[0, np.flatnonzero(x >= x_pile)[0] - 1] = True
    return _run(solver, State.from_fields(grid, h), t_end_s, probe)


def front_beside_strip_2d(law: str, order: int, *, strip: bool = True, nx: int = 40,
                          ny: int = 8, t_end_s: float = 0.6,
                          backend: str = "numba") -> Outcome:
    """2D: a 10 mm block on x < 0.05 m across the lower half of the width (y < 0.05 m)
    runs down beside an 8 mm strip on 0.1 ≤ x ≤ 0.4 m, y ≥ 0.05 m held by a forest on
    0.05 ≤ x ≤ 0.45 m, y ≥ 0.05 m; the probe is the row of cells beside the strip."""
    grid = Grid(nx=nx, ny=ny, length_m=LENGTH_M, width_m=0.1, dims=2)
    x, y = np.meshgrid(grid.x_m, grid.y_m)
    h = np.where((x < 0.05) & (y < 0.05), 0.010, 0.0)
    forest = None
    if strip:
        in_strip = (x >= 0.1) & (x <= 0.4) & (y >= 0.05)
        h = h + np.where(in_strip, 0.008, 0.0)
        # the forest reaches 5 cm past the strip's ends: strip material the front sets
        # moving stops in it (without that margin, material pushed out of the forest's end
        # runs down the bare 30° slope to the foot, a physical outflow, not this test's)
        forest = ForestField.region(grid, CHI_HOLD_M2, D_PILLAR_M, x_range_m=(0.05, 0.45),
                                    y_range_m=(0.05, 0.1))
    solver = _solver(grid, law, order, forest, backend)
    probe = (x >= 0.1) & (x <= 0.4) & (y < 0.05) & (y > 0.05 - grid.dy)
    held = (x >= 0.1) & (x <= 0.4) & (y >= 0.05) if strip else None
    return _run(solver, State.from_fields(grid, h), t_end_s, probe, held)


def dt_floor_s(solver: Solver, volume_m3: float, speed_m_s: float) -> float:
    """The CFL step of the solver with every speed at ``speed_m_s`` and the wave speed of
    the thickest layer the volume can make, all of it in one cell (h ≤ V/(dx dy), 1D:
    per unit width): cfl / ((s + √(g cosθ V/(dx dy))) (1/dx [+ 1/dy])) [s]. A run whose
    speeds stay below ``speed_m_s`` never takes a shorter step."""
    grid = solver.grid
    c = math.sqrt(G * math.cos(solver.theta_rad) * volume_m3 / grid.cell_area_m2)
    rate = (speed_m_s + c) * (1 / grid.dx + (1 / grid.dy if grid.dims == 2 else 0.0))
    return solver.scheme.cfl / rate


def second_release(law: str, order: int, *, dims: int = 1, theta_deg: float = 20.0,
                   backend: str = "numba") -> tuple[Solver, State, float, Outcome, bool]:
    """A 10 mm block released at rest on a closed plane at θ = 20° (below the static
    friction angle of every registered law, 22.2° for μ_s = tan θ1: it spreads and
    arrests); once every cell is at rest (at most 4 s), a 20 mm block is released two cells
    upslope of the deposit and runs onto it for 1 s. Returns the solver, the final state,
    the initial volume (both blocks), the second run's outcome, and whether the first
    release had arrested."""
    if dims == 1:
        grid = Grid(nx=50, length_m=LENGTH_M, width_m=0.37)
        x = grid.x_m[None, :]
        y = np.zeros_like(x)
    else:
        grid = Grid(nx=40, ny=10, length_m=LENGTH_M, width_m=0.125, dims=2)
        x, y = np.meshgrid(grid.x_m, grid.y_m)
    band = (y >= 0.025) & (y <= 0.1) if dims == 2 else np.ones_like(x, bool)
    h = np.where((x >= 0.2) & (x <= 0.25) & band, 0.010, 0.0)
    def solver_of(order: int) -> Solver:
        return Solver(grid, theta_rad=math.radians(theta_deg), friction=make_friction(law),
                      boundaries=Boundaries.closed(),
                      scheme=SchemeOptions(order=order, h_dry_m=H_DRY_M, backend=backend))

    # the deposit: the first release run to arrest at order 1 (at order 2 the μ(I) edge
    # creeps on for longer than the test may last)
    first = solver_of(1)
    state = State.from_fields(grid, h)
    arrested = False
    while state.time_s < 4.0:
        first.step(state, first.stable_dt(state))
        if not (np.any(state.hu_m2_s) or np.any(state.hv_m2_s)):
            arrested = True
            break
    wet_cols = np.flatnonzero(np.any(state.h_m > H_DRY_M, axis=0))
    x_up = grid.x_m[wet_cols[0]]
    gap = (x >= x_up - 2 * grid.dx) & (x < x_up) & band
    h2 = state.h_m + np.where((x >= x_up - 2 * grid.dx - 0.05) & (x < x_up - 2 * grid.dx)
                              & band, 0.020, 0.0)
    state = State.from_fields(grid, h2, time_s=0.0)
    v0 = state.volume_m3()
    solver = solver_of(order)
    out = _run(solver, state, 1.0, gap)
    return solver, state, v0, out, arrested


def tip_onto_pile_one_step(law: str, order: int, h_tip_m: float, *, u_tip_m_s: float = 1.0,
                           dims: int = 1, pile: bool = True, dt_s: float | None = None,
                           backend: str = "numba") -> tuple[float, float, np.ndarray]:
    """One step of: a thin tip (h_tip, moving at u_tip) in cell 3, a dry cell 4, a 6 mm
    pile at rest held by a forest in cells 5–9 (1D; in 2D every row the same; ``pile``
    False: no pile, no forest). Returns the velocity of cell 4 after the step (its hu/h, 0
    if it stayed dry), the step (the CFL step unless ``dt_s``) and the interior state."""
    nx = 12
    grid = (Grid(nx=nx, length_m=0.06, width_m=0.37) if dims == 1 else
            Grid(nx=nx, ny=3, length_m=0.06, width_m=0.015, dims=2))
    h = np.zeros((grid.ny, nx))
    u = np.zeros((grid.ny, nx))
    h[:, 3] = h_tip_m
    u[:, 3] = u_tip_m_s
    chi = np.zeros((grid.ny, nx))
    if pile:
        h[:, 5:10] = PILE_TIP_M
        chi[:, 5:10] = CHI_HOLD_M2
    forest = ForestField(chi, np.full((grid.ny, nx), D_PILLAR_M))
    solver = _solver(grid, law, order, forest, backend)
    state = State.from_fields(grid, h, u)
    dt = solver.stable_dt(state) if dt_s is None else dt_s
    solver.step(state, dt)
    h4 = state.h_m[:, 4]
    hu4 = state.hu_m2_s[:, 4]
    u4 = np.where(h4 > H_DRY_M, hu4 / np.where(h4 > 0, h4, 1.0), 0.0)
    return float(u4[grid.ny // 2]), dt, state.q[(slice(None), *grid.interior)].copy()


def main() -> None:
    from pillarflow.transient import FRICTION_LAWS

    laws = sys.argv[1:] or sorted(FRICTION_LAWS)
    print(f"bound sqrt(2 g L sin theta) = {speed_bound_m_s():.3f} m/s")
    for law in laws:
        for order in (1, 2):
            t0 = time.perf_counter()
            a = front_onto_pile_1d(law, order)
            b = front_onto_pile_1d(law, order, pile=False)
            c = front_beside_strip_2d(law, order)
            d = front_beside_strip_2d(law, order, strip=False)
            tips = [tip_onto_pile_one_step(law, order, ht)[0] for ht in (1e-5, 1e-6, 1e-7)]
            srel = [second_release(law, order, dims=k)[3] for k in (1, 2)]
            print(f"{law:18s} o{order} 1D pile: |u|max {a.speed_max:9.3g} dt_min {a.dt_min:8.2g}"
                  f" out {a.out_frac:8.2g} dry|hu| {a.dry_momentum_max:8.2g} probe h "
                  f"{a.probe_h_max:7.2g} fin {a.finite:d} | no pile "
                  f"{b.speed_max:6.3g} dt_min {b.dt_min:8.2g} || 2D strip: |u|max "
                  f"{c.speed_max:9.3g} |v|max {c.v_max:9.3g} dt_min {c.dt_min:8.2g} out "
                  f"{c.out_frac:8.2g} dry|hu| {c.dry_momentum_max:8.2g} probe h "
                  f"{c.probe_h_max:7.2g} fin {c.finite:d} | no strip "
                  f"{d.speed_max:6.3g} |v| {d.v_max:6.3g} out {d.out_frac:8.2g} || tip "
                  f"1e-5/6/7: {tips[0]:8.3g} {tips[1]:8.3g} {tips[2]:8.3g} || 2nd release 1D/2D "
                  f"|u| "
                  f"{srel[0].speed_max:8.3g} {srel[1].speed_max:8.3g} dt_min {srel[0].dt_min:8.2g}"
                  f" {srel[1].dt_min:8.2g} | floors 1D {a.dt_floor:.2g} 2D {c.dt_floor:.2g}"
                  f"  ({time.perf_counter() - t0:.1f} s)", flush=True)


if __name__ == "__main__":
    main()
