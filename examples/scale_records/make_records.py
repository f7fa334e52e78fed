"""Write the sample scale records of this folder (run once; the CSV files are committed).

Run: python examples/scale_records/make_records.py [--force]

Each record is one run of pillarflow's virtual lab (the transient solver with the paper's
parameters, :func:`pillarflow.transient.scenarios.lab.run_lab`) read by a virtual scale:
sampled at 20 Hz, with Gaussian reading noise of 0.5 g, a few spikes, and rounded to the
0.1 g of a lab balance. The thickness in the metadata is the solver's mid-plane h rounded to
the paper's 0.1 mm laser-sheet accuracy (arXiv:2303.01617, Sec. II.A). The files are in the
lab format ``pillarflow process`` reads: ``# key = value`` metadata, then ``time_s`` and
``mass_kg`` (or ``mass_g``).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np

from pillarflow.published import GRAIN_DIAMETER_M, H_ACCURACY_M
from pillarflow.transient.output import ScaleNoise
from pillarflow.transient.scenarios.lab import LabConfig, run_lab

HERE = Path(__file__).resolve().parent
SAMPLE_HZ = 20.0
#: (file stem, slope [deg], density [cm^-2], gate [mm], noise seed, mass column)
RUNS = (
    ("chi0.51_th29.5_H5.5_a", 29.5, 0.51, 5.5, 11, "mass_kg"),
    ("chi0.51_th29.5_H5.5_b", 29.5, 0.51, 5.5, 12, "mass_kg"),
    ("chi0.00_th29.5_H4.5", 29.5, 0.0, 4.5, 13, "mass_g"),
    ("chi0.51_th28.0_H5.5", 28.0, 0.51, 5.5, 14, "mass_g"),
)


def write(stem: str, theta: float, chi: float, gate: float, seed: int, column: str,
          force: bool) -> Path:
    path = HERE / f"{stem}.csv"
    if path.exists() and not force:
        raise SystemExit(f"{path} exists; pass --force to write it again")
    cfg = LabConfig(theta_deg=theta, chi_per_cm2=chi, gate_mm=gate, reservoir_kg=6.0,
                    t_end_s=40.0, nx=60, sample_hz=SAMPLE_HZ, run_id=stem)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run = run_lab(cfg, progress=None)
    t = run.dataset["time_s"].values
    noise = ScaleNoise(sigma_kg=5e-4, seed=seed, spike_probability=2e-3, spike_kg=0.02)
    mass = np.round(noise.apply(run.dataset["mass_kg"].values), 4)  # 0.1 g balance
    h_mm = float(run.summary["h_center_over_d"]) * GRAIN_DIAMETER_M.value * 1e3
    if not np.isfinite(h_mm):  # no plateau: the mid-plane thickness over the second half
        h_c = run.dataset["h_center_m"].values
        h_mm = float(np.median(h_c[h_c.size // 2:])) * 1e3
    h_mm = round(h_mm / (H_ACCURACY_M.value * 1e3)) * H_ACCURACY_M.value * 1e3
    meta = {"run_id": stem, "theta_deg": theta, "chi_per_cm2": chi, "gate_mm": gate,
            "h_mm": f"{h_mm:.1f}", "source": "pillarflow virtual lab (examples/scale_records/"
            "make_records.py)", "balance_resolution_g": 0.1}
    lines = [f"# {k} = {v}" for k, v in meta.items()]
    lines.append(f"time_s,{column}")
    scale = 1e3 if column == "mass_g" else 1.0
    digits = 1 if column == "mass_g" else 4
    lines += [f"{a:.2f},{b * scale:.{digits}f}" for a, b in zip(t, mass, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


if __name__ == "__main__":
    force = "--force" in sys.argv[1:]
    for spec in RUNS:
        print(write(*spec, force=force))
