"""pillarflow: dry granular flows down rough inclines through forests of obstacles.

The public API is curated here; importing pillarflow does no I/O and sets up no logging.
Its names are loaded when first used (PEP 562): ``import pillarflow.errors`` (or the
``pillarflow`` command's ``--help``) does not import numba, SciPy or the steady model.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names below, for type checkers and IDEs
    from .errors import (
        ConvergenceError,
        DataFormatError,
        ParameterError,
        PillarflowError,
        PillarflowWarning,
    )
    from .params import (
        PAPER,
        Forest,
        Grains,
        ModelParams,
        MuI,
        PillarDrag,
        Setup,
        StoppingLaw,
    )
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

_WHERE = {
    **dict.fromkeys(("ConvergenceError", "DataFormatError", "ParameterError",
                     "PillarflowError", "PillarflowWarning"), ".errors"),
    **dict.fromkeys(("PAPER", "Forest", "Grains", "ModelParams", "MuI", "PillarDrag", "Setup",
                     "StoppingLaw"), ".params"),
    **dict.fromkeys(("Prediction", "SteadySolution", "arrest_thickness", "balance_residual",
                     "closed_form_q_tilde", "flux_ratio", "predict", "solve_steady"),
                    ".steady"),
}
"""Module of each public name."""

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
assert set(__all__) == set(_WHERE)


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module 'pillarflow' has no attribute {name!r}")
    value = getattr(importlib.import_module(where, __name__), name)
    globals()[name] = value  # once: later look-ups do not come here
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))
