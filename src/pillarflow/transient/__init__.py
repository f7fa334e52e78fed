"""Transient depth-averaged solver of shallow granular flows through forests.

Savage–Hutter-type equations in slope-aligned coordinates, conservative finite volumes
(HLL, MUSCL + SSP-RK2), implicit friction that stops a flow but never reverses it, and
exact rest below the yield threshold. See ``docs/transient.md``.
"""

from .boundaries import BC, Boundaries
from .friction import (
    FRICTION_LAWS,
    CoulombFriction,
    FrictionLaw,
    FrictionName,
    MuIFriction,
    PouliquenForterreFriction,
    VoellmyFriction,
    make_friction,
)
from .grid import Grid
from .solver import Backend, Limiter, SchemeOptions, Solver
from .sources import ForestField
from .state import State

__all__ = [
    "BC",
    "FRICTION_LAWS",
    "Backend",
    "Boundaries",
    "CoulombFriction",
    "ForestField",
    "FrictionLaw",
    "FrictionName",
    "Grid",
    "Limiter",
    "MuIFriction",
    "PouliquenForterreFriction",
    "SchemeOptions",
    "Solver",
    "State",
    "VoellmyFriction",
    "make_friction",
]
