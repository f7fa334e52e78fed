"""Locate and load LAMMPS lazily (never at ``import pillarflow``).

The ``lammps`` wheel's ``liblammps.so`` needs ``libmpi.so.12`` from the ``mpich`` wheel but
does not find it by itself: the MPI library must be loaded with ``RTLD_GLOBAL`` before the
first ``lammps.lammps()``. This module does that once, and turns a missing installation
into one clear :class:`~pillarflow.errors.PillarflowError`.
"""

from __future__ import annotations

import ctypes
import importlib
import importlib.metadata
import sys
from pathlib import Path
from typing import Any

from ..errors import PillarflowError

INSTALL_HINT = "the DEM needs LAMMPS and MPI: pip install pillarflow[dem]"

_MPI_HANDLE: ctypes.CDLL | None = None


def find_libmpi() -> Path | None:
    """Path of the ``mpich`` wheel's ``libmpi.so.12`` (or ``sys.prefix/lib``), else None."""
    candidates: list[Path] = []
    try:
        files = importlib.metadata.files("mpich") or []
    except importlib.metadata.PackageNotFoundError:
        files = []
    for f in files:
        if Path(str(f)).name == "libmpi.so.12":
            candidates.append(Path(str(f.locate())).resolve())
    candidates.append(Path(sys.prefix) / "lib" / "libmpi.so.12")
    for path in candidates:
        if path.exists():
            return path
    return None


def preload_mpi() -> None:
    """Load ``libmpi.so.12`` with RTLD_GLOBAL once (a no-op if already done or absent)."""
    global _MPI_HANDLE
    if _MPI_HANDLE is not None:
        return
    path = find_libmpi()
    if path is not None:
        _MPI_HANDLE = ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)


def lammps_module() -> Any:
    """The ``lammps`` Python module, with MPI preloaded; raises PillarflowError if absent."""
    try:
        spec = importlib.util.find_spec("lammps")
    except (ImportError, ValueError):
        spec = None
    if spec is None:
        raise PillarflowError(INSTALL_HINT)
    preload_mpi()
    return importlib.import_module("lammps")


def new_lammps(*, log_path: str | None = None, screen: bool = False,
               comm: Any = None) -> Any:
    """A fresh ``lammps.lammps`` instance (quiet unless ``screen``)."""
    mod = lammps_module()
    cmdargs = ["-nocite", "-log", log_path or "none"]
    if not screen:
        cmdargs += ["-screen", "none"]
    try:
        if comm is not None:
            return mod.lammps(cmdargs=cmdargs, comm=comm)
        return mod.lammps(cmdargs=cmdargs)
    except OSError as exc:  # liblammps.so could not be loaded
        raise PillarflowError(f"could not load LAMMPS ({exc}); {INSTALL_HINT}") from exc


def available() -> bool:
    """True when LAMMPS can be loaded (used by tests and the CLI)."""
    try:
        lmp = new_lammps()
    except PillarflowError:
        return False
    lmp.close()
    return True
