"""A thick, slow inflow running onto the dry plane stays finite and positive.

Regression: the CFL rate of the inflow used |u| + c, but the front of a layer released
onto a dry bed moves at u + 2c (Ritter's dam-break solution), so second-order runs of thick
subcritical inflows went negative and then NaN.
"""

from __future__ import annotations

import math

import numpy as np

from pillarflow.steady import solve_steady
from pillarflow.transient.scenarios.lab import LabConfig, PrescribedInflow, run_lab


def test_thick_slow_inflow_onto_dry_bed_stays_finite():
    theta, chi, h = 29.5, 0.51, 22 * 450e-6  # Fr ≈ 0.04, near the model's arrest
    u = float(solve_steady(math.radians(theta), h, chi * 1e4).U_m_s)
    cfg = LabConfig(theta_deg=theta, chi_per_cm2=chi, gate_mm=5.0, reservoir_kg=0.5,
                    t_end_s=3.0, nx=50, order=2, inflow=PrescribedInflow(thickness_m=h,
                                                                         velocity_m_s=u),
                    snapshot_every_s=0.5)
    run = run_lab(cfg, progress=None)
    assert np.all(np.isfinite(run.dataset["mass_kg"].values))
    assert np.all(run.dataset["h_m"].values >= 0.0)
    assert run.summary["mass_balance_rel_error"] < 1e-10
