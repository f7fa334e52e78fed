"""pillarflow: dry granular flows down rough inclines through forests of obstacles.

The public API is curated here; importing pillarflow does no I/O and sets up no logging.
"""

from .errors import (
    ConvergenceError,
    DataFormatError,
    ParameterError,
    PillarflowError,
    PillarflowWarning,
)
from .params import PAPER, Forest, Grains, ModelParams, MuI, PillarDrag, Setup, StoppingLaw
from .steady import (
    Prediction,
    SteadySolution,
    arrest_thickness,
    balance_residual,
    closed_form_q_tilde,
    flux_ratio,
    predict,
    solve_steady,
)

__version__ = "0.1.0"

__all__ = [
    "PAPER",
    "ConvergenceError",
    "DataFormatError",
    "Forest",
    "Grains",
    "ModelParams",
    "MuI",
    "ParameterError",
    "PillarDrag",
    "PillarflowError",
    "PillarflowWarning",
    "Prediction",
    "Setup",
    "SteadySolution",
    "StoppingLaw",
    "arrest_thickness",
    "balance_residual",
    "closed_form_q_tilde",
    "flux_ratio",
    "predict",
    "solve_steady",
]
