"""Launching DEM cells: one run in-process or under MPI, its directory, the campaign.

The library side of ``pillarflow dem run`` and ``dem calibrate --execute`` (the CLI module
only parses flags and prints): :func:`cell_point` turns the cell's parameters into a LAMMPS
configuration and a run control, :func:`execute` runs it on 1 rank in this process or on
several under ``mpiexec`` (:mod:`pillarflow.dem.worker`), :func:`prepare_run_dir` applies the
resume / force rules to the run directory, and :func:`resume_hint` says how to continue an
interrupted run.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import ParameterError, PillarflowError

#: the keys of :func:`cell_point` (the ``dem run`` flags' destinations)
CELL_KEYS = ("theta_deg", "h_over_d", "chi_per_cm2", "cells", "orientation_deg",
             "arrangement", "random_pillars", "grain_diameter_m", "pillar_diameter_m",
             "bare_cell_d", "seed", "friction", "rolling_friction", "restitution",
             "max_steps", "normal_stiffness")

#: the stiff reference contacts: k_n = 2·10⁵ m g/d with dt = 10⁻⁴ √(d/g), chunks of 1000 steps
REFERENCE_KN, REFERENCE_DT, REFERENCE_CHUNK = 2.0e5, 1.0e-4, 1000


def scaled_time_step(kn: float) -> float:
    """dt [√(d/g)] for a Hookean normal stiffness ``kn`` [m g/d], a fixed fraction of the
    contact time.

    The binary contact time of a linear spring, t_c = π √(m_eff/k_n) (damping lengthens
    it slightly), scales as k_n^(-1/2); the reference dt = 10⁻⁴ at k_n = 2·10⁵ is t_c/50
    for two grains of mass 1 (m_eff = 1/2), and dt = 10⁻⁴ √(2·10⁵/k_n) keeps that ratio.
    """
    from .._validate import check_range, scalar

    kn = float(check_range("normal_stiffness", scalar("normal_stiffness", kn), 0.0))
    return REFERENCE_DT * math.sqrt(REFERENCE_KN / kn)


def scaled_chunk_steps(dt: float) -> int:
    """Steps per chunk that keep a chunk 0.1 √(d/g) long (a multiple of 10): the
    steadiness rule (window of 200 chunks, sample of 100) then spans the same times."""
    return max(10, int(round(REFERENCE_CHUNK * REFERENCE_DT / dt / 10.0)) * 10)


def cell_point(*, theta_deg: float, h_over_d: float, chi_per_cm2: float, cells: int,
               orientation_deg: float, arrangement: str, random_pillars: int,
               grain_diameter_m: float, pillar_diameter_m: float, bare_cell_d: float,
               seed: int, friction: float, rolling_friction: float, restitution: float,
               max_steps: int, normal_stiffness: float = REFERENCE_KN
               ) -> tuple[Any, Any, Any]:
    """The LAMMPS cell configuration, run control and unit system of one DEM run.

    Parameters are those of ``pillarflow dem run`` (slope [deg], target h/d, density
    [cm⁻²], lattice cells per side, lattice orientation [deg], ``lattice`` or ``random``,
    pillars of a random arrangement, grain and pillar diameters [m], bare-cell side [d],
    seed, contact friction, rolling resistance, restitution, step limit, normal stiffness
    k_n [m g/d]). The settling stage is at most half the step limit.

    A softer k_n than the reference 2·10⁵ gets a time step scaled to its contact time
    (:func:`scaled_time_step`) and chunks, settling and checkpoints of the same duration in
    √(d/g) (:func:`scaled_chunk_steps`), so that the steadiness rule of ``docs/dem.md``
    judges the same time windows; ``max_steps`` stays a number of steps.
    """
    from .inputs import ContactModel
    from .runner import RunControl
    from .setup import cell_config

    dt = scaled_time_step(normal_stiffness)  # checks normal_stiffness first
    contact = ContactModel(friction=friction, rolling_friction=rolling_friction,
                           restitution=restitution, kn=normal_stiffness)
    chunk = scaled_chunk_steps(dt)
    ref = RunControl()
    scale = chunk / ref.chunk_steps
    cfg, units = cell_config(
        theta_deg=theta_deg, h_over_d=h_over_d, chi_per_cm2=chi_per_cm2, cells=cells,
        orientation_deg=orientation_deg, arrangement=arrangement,
        n_random_pillars=random_pillars, grain_diameter_m=grain_diameter_m,
        pillar_diameter_m=pillar_diameter_m, bare_cell_d=bare_cell_d, seed=seed,
        contact=contact, dt=dt)
    settle = int(round(ref.settle_steps * scale / chunk)) * chunk
    control = RunControl(max_steps=max_steps, chunk_steps=chunk,
                         settle_steps=min(settle, max_steps // 2 // chunk * chunk),
                         checkpoint_every=int(round(ref.checkpoint_every * scale / chunk))
                         * chunk)
    return cfg, control, units


def arrangement_labels(arrangement: str, orientation_deg: float) -> dict[str, Any]:
    """What a result records of its pillar arrangement (read by the calibration table)."""
    return {"arrangement": str(arrangement), "orientation_deg": float(orientation_deg)}


def default_run_dir(*, theta_deg: float, h_over_d: float, chi_per_cm2: float,
                    arrangement: str, seed: int) -> Path:
    """``dem_runs/theta<θ>_h<h/d>_chi<χ>_<arrangement>_seed<seed>``."""
    return Path("dem_runs") / (f"theta{theta_deg:g}_h{h_over_d:g}_chi{chi_per_cm2:g}_"
                               f"{arrangement}_seed{seed}")


def prepare_run_dir(out: Path, *, resume: bool, force: bool) -> None:
    """Refuse a used directory unless ``resume`` (continue) or ``force`` (start again).

    With ``force`` and no ``resume`` the directory's restart files are deleted, so the run
    starts from the beginning; nothing else in it is touched.
    """
    if out.exists() and any(out.iterdir()) and not (resume or force):
        raise ParameterError(f"--out = {str(out)!r} exists; pass --resume to continue it "
                             "or --force to start it again")
    if force and not resume and out.exists():
        for f in out.glob("restart.*"):
            f.unlink()


def execute(cfg: Any, control: Any, units: Any, out: Path, *, nprocs: int, resume: bool,
            labels: dict | None = None) -> dict:
    """Run one cell in-process (1 rank) or under ``mpiexec`` (several); return its result."""
    from ._lammps_loader import lammps_module

    lammps_module()  # clear error if the extra is missing
    if nprocs < 1:
        raise ParameterError(f"--np = {nprocs} must be >= 1")
    if nprocs == 1:
        from .runner import DemRun

        dem = DemRun(cfg, control, out, units=units, labels=labels)
        try:
            dem.resume() if resume else dem.start()
            return dem.run().to_dict()
        finally:
            dem.close()
    from .worker import write_request

    write_request(out, cfg, control, units, resume=resume, labels=labels)
    mpiexec = shutil.which("mpiexec", path=str(Path(sys.executable).parent)) or \
        shutil.which("mpiexec")
    if mpiexec is None:
        raise PillarflowError("--np > 1 needs mpiexec (pip install pillarflow[dem])")
    cmd = [mpiexec, "-np", str(nprocs), sys.executable, "-m", "pillarflow.dem.worker",
           str(out)]
    returncode = run_child(cmd, stdout=sys.stderr, env=dict(os.environ))
    if returncode != 0:
        raise PillarflowError(f"the MPI run failed (exit {returncode}): {' '.join(cmd)}")
    return json.loads((out / "result.json").read_text())


def run_child(cmd: Sequence[str], *, grace_s: float = 10.0, **popen_kw: Any) -> int:
    """Run ``cmd`` to its end and return its exit status; on Ctrl-C stop it and reap it.

    ``subprocess.run`` waits a quarter of a second for a child after a KeyboardInterrupt
    and then leaves it running (``ResourceWarning: subprocess ... is still running``, and
    ``mpiexec`` with its ranks outliving the command). Here the child gets SIGTERM
    (``mpiexec`` passes it to its ranks, which also had the terminal's SIGINT), ``grace_s``
    to end, then SIGKILL; it is waited for in every case, also on a second Ctrl-C.
    """
    proc = subprocess.Popen(list(cmd), **popen_kw)
    try:
        return proc.wait()
    except BaseException:
        try:
            if proc.poll() is None:
                proc.terminate()
                try:
                    proc.wait(timeout=grace_s)
                except subprocess.TimeoutExpired:
                    proc.kill()
        except KeyboardInterrupt:  # a second Ctrl-C: no more grace
            proc.kill()
        finally:
            while True:
                try:
                    proc.wait()
                    break
                except KeyboardInterrupt:
                    proc.kill()
        raise


def resume_hint(out: Path, argv: Sequence[str]) -> str:
    """What to tell after an interrupted run: its last checkpoint and the command to go on."""
    from .runner import latest_restart

    last = latest_restart(out) if out.exists() else None
    again = " ".join(shlex.quote(a) for a in ["pillarflow", *argv] if a != "--force")
    where = (f"the last checkpoint is {last.name}" if last is not None
             else "no checkpoint was written yet (the run starts again)")
    return (f"interrupted; {where}; continue with: {again}"
            f"{'' if '--resume' in argv else ' --resume'}")


def execute_campaign(points: Sequence[tuple[Any, dict[str, Any]]], campaign_dir: Path, *,
                     nprocs: int) -> list[Path]:
    """Run every planned cell without a result yet (resuming those with restarts).

    ``points`` holds (planned run, :func:`cell_point` keyword arguments) pairs; a planned run
    has ``name``, ``arrangement`` and ``orientation_deg``. Returns the run directories.
    """
    dirs = []
    for planned, kwargs in points:
        out = campaign_dir / planned.name
        if not (out / "result.json").exists():
            cfg, control, units = cell_point(**kwargs)
            resume = out.exists() and any(out.glob("restart.*"))
            execute(cfg, control, units, out, nprocs=nprocs, resume=resume,
                    labels=arrangement_labels(planned.arrangement, planned.orientation_deg))
        dirs.append(out)
    return dirs
