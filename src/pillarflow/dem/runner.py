"""Drive one DEM cell on LAMMPS: fill, flow until steady, sample, checkpoint, resume.

The run advances in chunks of ``chunk_steps`` steps (one ``run`` command each, no set-up
between chunks). After each chunk the driver reads the chunk averages of ``fix avg``
(Σ m vₓ, kinetic energy, forces on the base and on every pillar) and the packing and
velocity profiles of ``fix prof``. The flow is declared steady when, over the last
``window_chunks`` chunks, the mean acceleration (least-squares slope of Σ m vₓ / M) is below
``accel_tol`` g cos θ and both the flux (Σ m vₓ) and the kinetic energy pass the windowed
slope test of :func:`~pillarflow.dem.analysis.windowed_slope_test` (or the layer has
arrested); the driver then samples ``sample_chunks`` more chunks and averages over them,
provided the sample passes the same tests (else the run goes on, unsteady).
Checkpoints are LAMMPS restart files (``write_restart``) plus a small JSON of the driver's
history, written at chunk boundaries; ``resume`` continues from the latest one.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._fs import atomic_write_text
from .._jsonio import to_plain
from ..errors import ParameterError, PillarflowError
from ._lammps_loader import new_lammps
from .analysis import (
    bagnold_fit,
    block_means,
    block_stderr,
    momentum_budget,
    thickness_from_profile,
    windowed_slope_test,
)
from .inputs import (
    BIN_WIDTH,
    DemConfig,
    SystemData,
    averaged_quantities,
    build_system,
    data_text,
    deck_text,
    dynamics_commands,
    system_commands,
    tilt_commands,
)
from .units import RHO_GRAIN_REDUCED, ReducedUnits

LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR, LMP_TYPE_ARRAY = 0, 1, 2


@dataclass(frozen=True, slots=True, kw_only=True)
class RunControl:
    """How long to run and when to call the flow steady (steps are LAMMPS steps).

    Parameters
    ----------
    settle_steps : int
        Steps of preparation under normal gravity with viscous damping before the tilt
        (not part of the flow record; 0 with ``gravity = 0``).
    chunk_steps : int
        Steps per chunk (the averaging and decision interval; multiple of 10).
    window_chunks : int
        Length of the steadiness window in chunks.
    rel_tol : float
        Relative drift tolerated over the window (flux and kinetic energy).
    accel_tol : float
        Largest mean acceleration of the layer over the window (least-squares slope of the
        chunk-averaged momentum over the mass) relative to g cos θ: the error it leaves
        on the basal friction coefficient μ_b = tan θ − a/(g cos θ). A slowly accelerating
        flow (above the DEM's θ2) passes short drift tests between its fluctuations; this
        test, over a window of 20 √(d/g) by default, does not let it.
    min_chunks : int
        No steadiness is declared before this many chunks (the initial collapse).
    sample_chunks : int
        Chunks averaged once the flow is steady.
    max_steps : int
        Hard limit; a run that reaches it before its sample is complete is reported with
        ``steady = False`` (``stop_reason = "max_steps"``), averaged over what it has: the
        started sample, else the last window.
    checkpoint_every : int
        Steps between restart files (0: only at the end).
    u_arrest : float
        Mean velocity [√(gd)] below which the layer counts as arrested (steady).
    """

    settle_steps: int = 60_000
    chunk_steps: int = 1000
    window_chunks: int = 200
    rel_tol: float = 0.03
    accel_tol: float = 0.005
    min_chunks: int = 100
    sample_chunks: int = 100
    max_steps: int = 3_000_000
    checkpoint_every: int = 100_000
    u_arrest: float = 1e-3
    progress_every: int = 10

    def __post_init__(self) -> None:
        for name in ("settle_steps", "chunk_steps", "window_chunks", "min_chunks", "sample_chunks",
                     "max_steps", "checkpoint_every", "progress_every"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ParameterError(f"{name} = {v!r} must be an integer >= 0")
        if self.chunk_steps < 10 or self.chunk_steps % 10:
            raise ParameterError(f"chunk_steps = {self.chunk_steps} must be a multiple of 10")
        if not 0.0 < self.accel_tol:
            raise ParameterError(f"accel_tol = {self.accel_tol!r} must be > 0")
        if self.window_chunks < 3:
            raise ParameterError(f"window_chunks = {self.window_chunks} must be >= 3")
        if self.settle_steps % self.chunk_steps:
            raise ParameterError(f"settle_steps = {self.settle_steps} must be a multiple of "
                                 f"chunk_steps = {self.chunk_steps}")
        if self.checkpoint_every % self.chunk_steps:
            raise ParameterError(f"checkpoint_every = {self.checkpoint_every} must be a "
                                 f"multiple of chunk_steps = {self.chunk_steps}")

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__slots__}


@dataclass
class History:
    """Per-chunk record kept by the driver (saved with every checkpoint)."""

    step: list[int] = field(default_factory=list)
    avg: list[list[float]] = field(default_factory=list)       # fix avg, per chunk
    p_end: list[float] = field(default_factory=list)            # Σ m vx at chunk end
    rho: list[list[float]] = field(default_factory=list)        # density/mass per bin
    vx: list[list[float]] = field(default_factory=list)         # vx per bin
    p_start: float = 0.0
    step_start: int = 0
    steady_at: int | None = None                                # chunk index
    tilted: bool = False
    lammps_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> History:
        return cls(**doc)


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class DemRun:
    """One DEM cell on one LAMMPS instance (which may span several MPI ranks).

    Parameters
    ----------
    config : DemConfig
    control : RunControl
    out_dir : path
        Run directory: ``config.json``, ``cell.data``, ``in.lmp``, restart files,
        ``result.json``.
    progress : callable or None
        Receives one line of progress text (default: stderr on rank 0; None: silent).
    """

    def __init__(self, config: DemConfig, control: RunControl, out_dir: str | Path, *,
                 progress: Callable[[str], None] | None = _stderr,
                 units: ReducedUnits | None = None,
                 labels: dict[str, Any] | None = None) -> None:
        self.config = config
        self.units = units or ReducedUnits()
        self.control = control
        self.out_dir = Path(out_dir)
        self.system: SystemData = build_system(config)
        self.names = averaged_quantities(self.system)
        self.history = History()
        self.lmp: Any = None
        self._progress = progress
        self.rank = 0
        self.nprocs = 1
        self._n_bins = 0
        #: descriptive labels copied into the result (e.g. arrangement, orientation_deg)
        self.labels = dict(labels or {})
        #: set by :meth:`run`: the sample was completed ("steady"/"arrested") or the run
        #: hit ``max_steps`` first ("max_steps")
        self.stop_reason: str | None = None
        self._wall0 = time.perf_counter()
        self._steps0 = 0

    # ---------------------------------------------------------------- set-up
    def _open(self) -> None:
        self.lmp = new_lammps()
        self.rank = int(self.lmp.extract_setting("world_rank"))
        self.nprocs = int(self.lmp.extract_setting("world_size"))
        if self.rank != 0:
            self._progress = None

    def _commands(self, text: str) -> None:
        for line in text.splitlines():
            if line and not line.startswith("#"):
                self.lmp.command(line)

    def start(self) -> None:
        """Write the run directory and create the system from the data file."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        data = self.out_dir / "cell.data"
        deck = deck_text(self.config, self.system, str(data),
                         chunk_steps=self.control.chunk_steps)
        self._open()
        if self.rank == 0:
            atomic_write_text(data, data_text(self.system), what="data file")
            atomic_write_text(self.out_dir / "in.lmp", deck, what="deck")
            atomic_write_text(self.out_dir / "config.json", json.dumps(
                {"config": self.config.to_dict(), "control": self.control.to_dict()}, indent=1),
                what="config")
        # LAMMPS reads data files on rank 0 only, which has just written it
        self._commands(deck)
        self._after_setup()

    def resume(self) -> None:
        """Re-open the latest checkpoint of ``out_dir`` (configuration must match)."""
        restart = latest_restart(self.out_dir)
        if restart is None:
            raise PillarflowError(f"--resume: no restart file in {str(self.out_dir)!r}")
        stored = json.loads((self.out_dir / "config.json").read_text())
        if stored["config"] != json.loads(json.dumps(self.config.to_dict())):
            raise ParameterError(
                f"--resume: the run in {str(self.out_dir)!r} has a different configuration; "
                "use the same flags as the original run, or another --out")
        if stored.get("continued_from"):
            self.labels.setdefault("continued_from", stored["continued_from"])
        state = json.loads(state_path(restart).read_text())
        self.history = History.from_dict(state)
        deck = deck_text(self.config, self.system, str(self.out_dir / "cell.data"),
                         chunk_steps=self.control.chunk_steps, restart_file=str(restart),
                         tilted=self.history.tilted)
        self._open()
        self._commands(deck)
        self._after_setup()
        self._say(f"resumed from {restart.name} at step {self.steps}")

    def continue_from(self, restart: Path, *, donor: str = "") -> None:
        """Start this run from another run's checkpoint (continuation), not from rest.

        ``restart`` is a restart file of a run of the same cell — same layout, grains,
        contacts and seed (:meth:`DemConfig.to_dict` equal but for ``theta_deg``), so that
        the atoms and pillar groups match — typically the final, steady state of a run at
        a nearby slope. The grains keep their positions, velocities and contact history;
        gravity is set to this run's slope, the step counter restarts at 0 and the chunk
        record is empty, so the steadiness rule judges this run as it would one from rest
        (``min_chunks``, the window, the sample); no settling stage. ``donor`` is recorded
        in the result (``continued_from``).
        """
        restart = Path(restart)
        if not restart.exists():
            raise PillarflowError(f"continuation: no restart file {str(restart)!r}")
        self.out_dir.mkdir(parents=True, exist_ok=True)
        data = str(self.out_dir / "cell.data")
        body = (system_commands(self.config, self.system, data, restart_file=str(restart))
                + ["reset_timestep 0"]
                + dynamics_commands(self.config, self.system,
                                    chunk_steps=self.control.chunk_steps, tilted=True))
        deck = "\n".join([f"# continuation of {donor or restart} at theta = "
                          f"{self.config.theta_deg:g} deg", *body]) + "\n"
        self._open()
        if self.rank == 0:
            atomic_write_text(self.out_dir / "in.lmp", deck, what="deck")
            atomic_write_text(self.out_dir / "config.json", json.dumps(
                {"config": self.config.to_dict(), "control": self.control.to_dict(),
                 "continued_from": str(donor or restart)}, indent=1), what="config")
        self._commands(deck)
        self._after_setup()
        self.history = History(tilted=True, step_start=self.steps,
                               p_start=self._thermo("c_mvx"))
        self.labels.setdefault("continued_from", str(donor or restart))
        self._say(f"continuing from {restart} at {self.config.theta_deg:g} deg")

    def _after_setup(self) -> None:
        self.lmp.command("run 0 post no")  # set-up; fills the chunk count
        self._n_bins = int(self.lmp.extract_compute("bins", LMP_STYLE_GLOBAL, 0) or 0)

    def settle(self) -> None:
        """Let the layer settle under normal gravity, then tilt (no-op once tilted)."""
        if self.history.tilted:
            return
        c = self.control
        t0 = time.perf_counter()
        if c.settle_steps and self.config.gravity > 0:
            k = 0
            while self.steps < c.settle_steps:
                self.lmp.command(f"run {c.chunk_steps} pre no post no")
                k += 1
                if c.progress_every and k % c.progress_every == 0:
                    self._say(f"{self._progress_head()}: settling under normal gravity")
                if self.control.checkpoint_every and \
                        self.steps % self.control.checkpoint_every == 0:
                    self.checkpoint()
            self._say(f"step {self.steps}: settled; tilting to {self.config.theta_deg:g} deg")
        self._commands("\n".join(tilt_commands(self.config)))
        self.lmp.command("run 0 post no")
        self.history.lammps_s += time.perf_counter() - t0
        self.history.tilted = True
        self.history.step_start = self.steps
        self.history.p_start = self._thermo("c_mvx")

    def _thermo(self, key: str) -> float:
        return float(self.lmp.last_thermo()[key])

    # ---------------------------------------------------------------- loop
    @property
    def steps(self) -> int:
        return int(self.lmp.extract_global("ntimestep")) if self.lmp is not None else 0

    def _say(self, msg: str) -> None:
        if self._progress is not None:
            self._progress(msg)

    def _progress_head(self) -> str:
        """``step N / max M (p %), ETA ...``: the ETA assumes the run goes to ``max_steps``
        at the speed measured since this process started (an upper bound: a steady run
        stops earlier)."""
        n, top = self.steps, self.control.max_steps
        done = n - self._steps0
        wall = time.perf_counter() - self._wall0
        head = f"step {n} / max {top} ({100.0 * n / top:.0f} %)"
        if done > 0 and wall > 0:
            eta = (top - n) * wall / done
            head += f", ≤ {_duration(eta)} left at {done / wall:.3g} steps/s"
        return head

    def run_chunk(self) -> None:
        """Advance one chunk and record its averages."""
        n = self.control.chunk_steps
        t0 = time.perf_counter()
        self.lmp.command(f"run {n} pre no post no")
        self.history.lammps_s += time.perf_counter() - t0
        lmp = self.lmp
        h = self.history
        h.step.append(self.steps)
        h.avg.append([lmp.extract_fix("avg", LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR, i)
                      for i in range(len(self.names))])
        h.p_end.append(self._thermo("c_mvx"))
        nb = self._n_bins
        h.rho.append([lmp.extract_fix("prof", LMP_STYLE_GLOBAL, LMP_TYPE_ARRAY, i, 2)
                      for i in range(nb)])
        h.vx.append([lmp.extract_fix("prof", LMP_STYLE_GLOBAL, LMP_TYPE_ARRAY, i, 3)
                     for i in range(nb)])

    def _chunks(self) -> int:
        return len(self.history.step)

    def check_steady(self) -> bool:
        """Is the flow steady over the last ``window_chunks`` chunks? (see the module doc)"""
        c = self.control
        k = self._chunks()
        if k < max(c.min_chunks, c.window_chunks):
            return False
        return self.window_steady(k - c.window_chunks, k)

    def window_steady(self, lo: int, hi: int) -> bool:
        """Acceleration, flux-drift and kinetic-energy-drift tests over chunks [lo, hi)."""
        c = self.control
        t = np.asarray(self.history.step[lo:hi], dtype=float) * self.config.dt
        avg = np.asarray(self.history.avg[lo:hi])
        mass = self.system.free_mass
        u = avg[:, 0] / mass
        ke = avg[:, 1]
        if abs(float(u.mean())) < c.u_arrest:
            return True
        floor_ke = 0.5 * mass * c.u_arrest**2
        # residual acceleration: least-squares slope of the momentum over the window
        tc = t - t.mean()
        accel = float(tc @ (u - u.mean())) / float(tc @ tc)
        g = self.config.gravity if self.config.gravity > 0 else 1.0
        if abs(accel) > c.accel_tol * g * math.cos(self.config.theta_rad):
            return False
        return (windowed_slope_test(t, u, rel_tol=c.rel_tol, abs_floor=c.u_arrest).steady
                and windowed_slope_test(t, ke, rel_tol=c.rel_tol, abs_floor=floor_ke).steady)

    def checkpoint(self) -> Path:
        """Write ``restart.<step>`` and its driver state ``restart.<step>.json``.

        The state is written (atomically) after the restart file, so a restart without its
        state is never taken by :func:`latest_restart`; older checkpoints than the last
        :data:`KEEP_RESTARTS` are removed.
        """
        path = self.out_dir / f"restart.{self.steps:010d}"
        self.lmp.command(f"write_restart {path}")
        if self.rank == 0:
            state = state_path(path)
            tmp = state.with_name(state.name + ".tmp")
            tmp.write_text(json.dumps(self.history.to_dict()))
            tmp.replace(state)
            for old in restart_files(self.out_dir)[:-KEEP_RESTARTS]:
                old.unlink(missing_ok=True)
                state_path(old).unlink(missing_ok=True)
        return path

    def run(self) -> DemResult:
        """Run chunks until steady + sampled, or ``max_steps``; return the result."""
        c = self.control
        wall0 = time.perf_counter()
        self._wall0, self._steps0 = wall0, self.steps
        lammps0 = self.history.lammps_s
        self._say(f"step {self.steps} / max {c.max_steps}: {self.system.n_free} grains, "
                  f"{len(self.system.pillar_ids)} pillar(s); progress every "
                  f"{c.progress_every} chunks of {c.chunk_steps} steps")
        self.settle()
        done = False
        while not done and self.steps + c.chunk_steps <= c.max_steps:
            self.run_chunk()
            k = self._chunks()
            if self.history.steady_at is None and self.check_steady():
                self.history.steady_at = k
                self._say(f"step {self.steps}: steady; sampling {c.sample_chunks} chunks")
            if self.history.steady_at is not None and k - self.history.steady_at >= \
                    c.sample_chunks:
                # the sample itself must pass the tests (a slow drift can pass one window)
                if c.sample_chunks < 3 or self.window_steady(self.history.steady_at, k):
                    done = True
                else:
                    self._say(f"step {self.steps}: the sample drifted; not steady yet")
                    self.history.steady_at = None
            if c.progress_every and k % c.progress_every == 0:
                u = self.history.avg[-1][0] / self.system.free_mass
                self._say(f"{self._progress_head()}: U = {u:.4g} sqrt(gd), "
                          f"KE = {self.history.avg[-1][1]:.4g} mgd, "
                          f"{'sampling' if self.history.steady_at else 'flowing'}")
            if c.checkpoint_every and self.steps % c.checkpoint_every == 0 and not done:
                self.checkpoint()
        if done:
            u = self.history.avg[-1][0] / self.system.free_mass if self.history.avg else 0.0
            self.stop_reason = "arrested" if abs(u) < c.u_arrest else "steady"
        else:
            self.stop_reason = "max_steps"
            self._say(f"step {self.steps}: reached --max-steps before a complete steady "
                      "sample: reported with steady = false")
        if self.control.checkpoint_every:
            self.checkpoint()
        wall = time.perf_counter() - wall0
        result = self.result(wall_s=wall, lammps_s=self.history.lammps_s - lammps0)
        if self.rank == 0:
            atomic_write_text(self.out_dir / "result.json", json.dumps(result.to_dict(),
                                                                      indent=1), what="result")
        return result

    def close(self) -> None:
        if self.lmp is not None:
            self.lmp.close()
            self.lmp = None

    # ---------------------------------------------------------------- results
    def sample_window(self) -> slice:
        """Chunks averaged for the result: after steadiness, else the last window."""
        k = self._chunks()
        if self.history.steady_at is not None and self.history.steady_at < k:
            return slice(self.history.steady_at, k)
        return slice(max(0, k - self.control.window_chunks), k)

    def result(self, *, wall_s: float, lammps_s: float,
               units: ReducedUnits | None = None) -> DemResult:
        return measure(self, wall_s=wall_s, lammps_s=lammps_s, units=units or self.units)

    def positions(self) -> np.ndarray:
        """Positions of all atoms sorted by atom id (rank 0 of a 1-rank run)."""
        x = np.array(self.lmp.numpy.extract_atom("x"))[: self.lmp.extract_global("nlocal")]
        ids = np.array(self.lmp.numpy.extract_atom("id"))[: x.shape[0]]
        return x[np.argsort(ids)].copy()


def steady_label(stop_reason: str | None) -> bool:
    """The ``steady`` flag of a result: True only for a run whose whole sample was taken
    and passed the steadiness tests (``"steady"``, or ``"arrested"`` for a layer that
    stopped); False for ``"max_steps"`` (the run hit its step limit first) or unknown."""
    return stop_reason in ("steady", "arrested")


def _duration(seconds: float) -> str:
    """``1 h 05 min``, ``12 min``, ``40 s``."""
    s = max(0.0, seconds)
    if s >= 3600:
        return f"{int(s // 3600)} h {int(s % 3600 // 60):02d} min"
    if s >= 120:
        return f"{s / 60:.0f} min"
    return f"{s:.0f} s"


#: blocks of the sample whose scatter gives the standard errors of a result's means
STDERR_BLOCKS = 10

#: checkpoints kept in a run directory (the newest ones)
KEEP_RESTARTS = 2


def state_path(restart: Path) -> Path:
    """The driver-state file ``restart.<step>.json`` of a restart file."""
    return restart.with_name(restart.name + ".json")


def restart_files(out_dir: Path) -> list[Path]:
    """Restart files ``restart.<step>`` of a run directory, oldest first."""
    return sorted(p for p in Path(out_dir).glob("restart.*")
                  if p.name.split(".", 1)[1].isdigit())


def latest_restart(out_dir: Path) -> Path | None:
    """The restart file with the highest step that has its driver state next to it."""
    files = [p for p in restart_files(out_dir) if state_path(p).exists()]
    return files[-1] if files else None


@dataclass(frozen=True)
class DemResult:
    """Steady measurements of one DEM run, in SI and reduced units (see :meth:`to_dict`)."""

    values: dict[str, Any]

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    def to_dict(self) -> dict[str, Any]:
        return dict(self.values)


def measure(run: DemRun, *, wall_s: float, lammps_s: float, units: ReducedUnits) -> DemResult:
    """Average the sample window of ``run`` into a :class:`DemResult`."""
    cfg, sysd, h = run.config, run.system, run.history
    lay = cfg.layout
    win = run.sample_window()
    avg = np.asarray(h.avg[win])
    mean = dict(zip(run.names, avg.mean(axis=0), strict=True))
    mass = sysd.free_mass
    area = lay.lx * lay.ly
    u = mean["mvx"] / mass
    # packing profile: density/mass of a bin uses the whole cell area; pillars take a part
    zlo = cfg.base_roughness if cfg.rough_base else 0.0
    nb = len(h.rho[-1]) if h.rho else 0
    width = BIN_WIDTH
    z = zlo + (np.arange(nb) + 0.5) * width
    rho = np.asarray(h.rho[win]).mean(axis=0) if nb else np.zeros(0)
    vx = np.asarray(h.vx[win]).mean(axis=0) if nb else np.zeros(0)
    phi_z = rho / RHO_GRAIN_REDUCED * area / lay.free_area
    z_bed = (cfg.base_roughness / 2 + cfg.base_diameter / 2) if cfg.rough_base else 0.0
    thick, phi_bulk = thickness_from_profile(z, phi_z, volume_per_area=sysd.free_volume
                                             / lay.free_area, z_bed=z_bed)
    theta = cfg.theta_rad
    g = cfg.gravity if cfg.gravity > 0 else 1.0
    fr = u / math.sqrt(g * thick * math.cos(theta))
    q_tilde = u * thick / math.sqrt(g)
    n_p = len(sysd.pillar_ids)
    f_each = [float(mean[f"p{k}_fx"]) for k in range(n_p)]
    pillar_sum = float(np.sum(f_each)) if n_p else 0.0
    steps_win = (h.step[win.stop - 1] - (h.step[win.start - 1] if win.start > 0
                                         else h.step_start))
    p0 = h.p_end[win.start - 1] if win.start > 0 else h.p_start
    rate = (h.p_end[win.stop - 1] - p0) / (steps_win * cfg.dt) if steps_win else 0.0
    budget = momentum_budget(mass=mass, theta_rad=theta, gravity=cfg.gravity, area=area,
                             base_fx=float(mean["base_fx"]), pillar_fx=pillar_sum,
                             momentum_rate=rate)
    u_s, bag_rms = bagnold_fit(z - z_bed, vx, h=thick)
    # reduced → SI (d, m = ρ_g π d³/6, g of ``units``)
    rho_bulk = phi_bulk * units.rho_grain_kg_m3
    f_pillar_si = pillar_sum / n_p * units.force_n if n_p else math.nan
    h_si = thick * units.length_m
    u_si = u * units.velocity_m_s
    d_p_si = lay.diameter * units.length_m
    f_norm = (pillar_sum / n_p / (phi_bulk * RHO_GRAIN_REDUCED * g * thick**2 * lay.diameter
                                  * math.cos(theta)) if n_p else math.nan)
    # statistical errors of the sample means: scatter of STDERR_BLOCKS block means
    # (analysis.block_stderr); blocks of 1 sqrt(d/g) for a sample of 100 chunks
    u_err = block_stderr(avg[:, 0] / mass, STDERR_BLOCKS)
    pillar_cols = [run.names.index(f"p{k}_fx") for k in range(n_p)]
    f_series = avg[:, pillar_cols].sum(axis=1) if n_p else np.zeros(avg.shape[0])
    f_err = block_stderr(f_series / n_p, STDERR_BLOCKS) if n_p else math.nan
    drive = budget["driving_stress"]
    share_series = f_series / area / drive if drive else np.full(avg.shape[0], math.nan)
    share_err = block_stderr(share_series, STDERR_BLOCKS)
    h_blocks = [thickness_from_profile(z, rb / RHO_GRAIN_REDUCED * area / lay.free_area,
                                       volume_per_area=sysd.free_volume / lay.free_area,
                                       z_bed=z_bed)[0]
                for rb in block_means(np.asarray(h.rho[win]), STDERR_BLOCKS)] if nb else []
    h_err = (float(np.std(h_blocks, ddof=1) / math.sqrt(len(h_blocks)))
             if len(h_blocks) >= 2 else math.nan)
    n_atoms_free = sysd.n_free
    steps_run = h.step[-1] if h.step else 0  # settling included, as in lammps_s
    values = {
        "Q_tilde": q_tilde, "U_m_s": u_si, "h_over_d": thick, "Fr": fr, "phi": phi_bulk,
        "F_pillar_N": f_pillar_si,
        "momentum_balance_rel_error": budget["rel_error"],
        # steady only when the whole sample was taken and passed the tests (module doc);
        # a run stopped by max_steps is not steady, whatever it had started
        "steady": steady_label(run.stop_reason),
        "stop_reason": run.stop_reason,
        "sample_chunks_planned": run.control.sample_chunks,
        "steps": int(h.step[-1]) if h.step else 0,
        "wall_s": wall_s,
        "theta_deg": cfg.theta_deg, "chi_per_cm2": lay.chi / units.length_m**2 / 1e4,
        "n_pillars": n_p, "n_grains": n_atoms_free, "cell_x_over_d": lay.lx,
        "cell_y_over_d": lay.ly, "pillar_diameter_m": d_p_si, "seed": cfg.seed,
        "arrested": bool(abs(u) < run.control.u_arrest),
        "F_pillar_each_N": [f * units.force_n for f in f_each],
        "F_pillar_normalised": f_norm,
        "drag_fh_equivalent_N": rho_bulk * units.g_m_s2 * h_si**2 * d_p_si * math.cos(theta),
        "basal_shear_stress_Pa": budget["basal_stress"] * units.stress_pa,
        "driving_stress_Pa": budget["driving_stress"] * units.stress_pa,
        "forest_stress_Pa": budget["forest_stress"] * units.stress_pa,
        "momentum_balance_rel_error_with_inertia": budget["rel_error_with_inertia"],
        "sample_chunks": win.stop - win.start, "sample_steps": steps_win,
        "U_reduced": u, "u_surface_over_U": (u_s / u if u else math.nan),
        "bagnold_u_surface_over_U_expected": 5.0 / 3.0, "bagnold_rms_rel": bag_rms,
        "profile_z_over_d": (z - z_bed).tolist(), "profile_phi": phi_z.tolist(),
        "profile_vx_over_sqrt_gd": vx.tolist(),
        "stderr_blocks": STDERR_BLOCKS, "U_reduced_stderr": u_err,
        "U_m_s_stderr": u_err * units.velocity_m_s, "h_over_d_stderr": h_err,
        "F_pillar_N_stderr": f_err * units.force_n if n_p else math.nan,
        "F_pillar_normalised_stderr": (f_norm * f_err / (pillar_sum / n_p)
                                       if n_p and pillar_sum else math.nan),
        "forest_share": (pillar_sum / area / drive) if drive else math.nan,
        "forest_share_stderr": share_err,
        "lammps_s": lammps_s, "driver_share": (1 - lammps_s / wall_s) if wall_s > 0 else None,
        "atom_steps_per_s": (n_atoms_free * steps_run / h.lammps_s if h.lammps_s else None),
        "nprocs": run.nprocs,
        "contact": cfg.to_dict()["contact"],
        **run.labels,
    }
    return DemResult({k: to_plain(v, finite=False) for k, v in values.items()})
