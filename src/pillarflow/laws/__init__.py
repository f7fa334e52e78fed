"""Friction laws, each declared once in its own module and registered by name.

See :mod:`pillarflow.laws.registry` and ``docs/architecture.md`` ("Friction-law registry").
"""

from .registry import (
    FROM_MODEL,
    FrictionLawBase,
    LawKernels,
    Param,
    format_law_spec,
    get_law,
    law_names,
    make_law,
    parse_law_spec,
    register_law,
)

__all__ = ["FROM_MODEL", "FrictionLawBase", "LawKernels", "Param", "format_law_spec",
           "get_law", "law_names", "make_law", "parse_law_spec", "register_law"]
