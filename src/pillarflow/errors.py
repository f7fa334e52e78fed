"""Exceptions raised by pillarflow.

Every error pillarflow raises on purpose derives from :class:`PillarflowError`, so a
script can catch them all at once; the CLI turns them into one line on stderr and exit
status 2.
"""

from __future__ import annotations


class PillarflowError(Exception):
    """Base class of every error pillarflow raises on purpose."""


class ParameterError(PillarflowError, ValueError):
    """A parameter is outside its valid range, of the wrong kind, or unknown."""


class DataFormatError(PillarflowError, ValueError):
    """An input file or table is malformed (missing column, text in numbers, ...)."""


class ConvergenceError(PillarflowError, RuntimeError):
    """A solver or fit did not converge."""


class PillarflowWarning(UserWarning):
    """Base class of pillarflow's warnings (data repaired, fit at a bound, ...)."""
