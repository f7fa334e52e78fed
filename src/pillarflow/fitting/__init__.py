"""The paper's fits with honest uncertainties (arXiv:2303.01617, Secs. II–III).

Each fit is a thin wrapper over a physics function — :func:`pillarflow.physics.hstop`,
:func:`pillarflow.physics.tan_theta1_of_chi`, :func:`pillarflow.steady.solve_steady` — and
:func:`scipy.optimize.least_squares`; results are immutable, print a table, convert to a
dict, and give ``.params`` for :func:`pillarflow.predict`. See ``docs/fitting.md``.
"""

from .angles import FrictionAngles
from .flow import FLOW_PARAMETERS, Residuals, fit_flow, fit_flow_sequence
from .hstop import fit_hstop, fit_hstop_alpha, fit_hstop_per_density, fit_linear_law
from .io import FlowData, StoppingData, read_flow_csv, read_stopping_csv
from .results import Estimate, FitResult, StoppingFitResult
from .scaling import fit_scaling, pouliquen_abscissa
from .synthetic import synthetic_flow, synthetic_stopping

__all__ = [
    "FLOW_PARAMETERS",
    "Estimate",
    "FitResult",
    "FlowData",
    "FrictionAngles",
    "Residuals",
    "StoppingData",
    "StoppingFitResult",
    "fit_flow",
    "fit_flow_sequence",
    "fit_hstop",
    "fit_hstop_alpha",
    "fit_hstop_per_density",
    "fit_linear_law",
    "fit_scaling",
    "pouliquen_abscissa",
    "read_flow_csv",
    "read_stopping_csv",
    "synthetic_flow",
    "synthetic_stopping",
]
