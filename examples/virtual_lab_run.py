"""One virtual experiment through the gate, processed like a real scale record.

Run: python examples/virtual_lab_run.py [workdir]
"""

import sys
import tempfile
import warnings
from pathlib import Path

from pillarflow.lab import analyse_run, write_scale_record
from pillarflow.transient.output import ScaleNoise
from pillarflow.transient.scenarios.lab import LabConfig, run_lab, scale_metadata

work = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
cfg = LabConfig(theta_deg=30.0, chi_per_cm2=0.51, gate_mm=5.5, reservoir_kg=4.0, nx=50)
run = run_lab(cfg, progress=None)
mass = ScaleNoise(sigma_kg=5e-4, seed=1).apply(run.dataset["mass_kg"].values)
path = write_scale_record(work / "virtual_run.csv", run.dataset["time_s"].values, mass,
                          scale_metadata(run), force=True)
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    res = analyse_run(path)
print(f"solver plateau   {run.summary['Q_plateau_kg_s']:.4f} kg/s, "
      f"h/d = {run.summary['h_center_over_d']:.2f}")
print(f"pipeline <Q>     {res.Q_kg_s:.4f} ± {res.Q_std_kg_s:.1e} kg/s, Q~ = {res.Q_tilde:.2f}, "
      f"window {res.t_start_s:.1f}-{res.t_end_s:.1f} s, steady = {res.steady}")
print(f"scale record in {path}")
