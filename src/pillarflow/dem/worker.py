"""Entry point of a DEM run under MPI: ``mpiexec -np N python -m pillarflow.dem.worker DIR``.

``DIR/request.json`` holds ``{"config": ..., "control": ..., "units": ..., "resume": bool}``
(written by :func:`write_request`); every rank runs the same driver on one LAMMPS instance
over ``MPI_COMM_WORLD``; rank 0 writes ``DIR/result.json`` and the progress lines.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .._fs import atomic_write_text
from .inputs import DemConfig
from .runner import DemResult, DemRun, RunControl
from .units import ReducedUnits


def write_request(out_dir: Path, config: DemConfig, control: RunControl, units: ReducedUnits,
                  *, resume: bool, labels: dict | None = None) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "request.json"
    atomic_write_text(path, json.dumps({
        "config": config.to_dict(), "control": control.to_dict(), "resume": resume,
        "labels": dict(labels or {}),
        "units": {"grain_diameter_m": units.grain_diameter_m,
                  "rho_grain_kg_m3": units.rho_grain_kg_m3, "g_m_s2": units.g_m_s2}}))
    return path


def run_request(out_dir: Path) -> DemResult:
    """Run what ``out_dir/request.json`` asks for (on every rank)."""
    req = json.loads((out_dir / "request.json").read_text())
    run = DemRun(DemConfig.from_dict(req["config"]), RunControl(**req["control"]), out_dir,
                 units=ReducedUnits(**req["units"]), labels=req.get("labels"))
    try:
        if req["resume"]:
            run.resume()
        else:
            run.start()
        return run.run()
    finally:
        run.close()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m pillarflow.dem.worker RUN_DIR", file=sys.stderr)
        return 2
    run_request(Path(argv[0]))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
