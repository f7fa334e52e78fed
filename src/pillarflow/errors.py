"""Exceptions raised by pillarflow.

Every error pillarflow raises on purpose derives from :class:`PillarflowError`, so a
script can catch them all at once; the CLI turns them into one line on stderr and exit
status 2. Each one also subclasses the built-in exception a Python user would catch for
the same fault (``ValueError`` for a bad value, ``TypeError`` for a value of the wrong
kind, ``OverflowError`` for a number beyond a float, ``MemoryError`` for a request larger
than the machine), so ``except ValueError`` keeps working.
"""

from __future__ import annotations


class PillarflowError(Exception):
    """Base class of every error pillarflow raises on purpose."""


class ParameterError(PillarflowError, ValueError):
    """A parameter is outside its valid range, of the wrong kind, or unknown."""


class ParameterTypeError(ParameterError, TypeError):
    """A parameter is of the wrong kind (text, bytes, bool, complex, masked, object)."""


class ParameterOverflowError(ParameterError, OverflowError):
    """A number given for a parameter does not fit in a float (``10**400``)."""


class RequestTooLargeError(ParameterError, MemoryError):
    """The memory or work a request needs exceeds the machine (the estimate is given)."""


class DataFormatError(PillarflowError, ValueError):
    """An input file or table is malformed (missing column, text in numbers, ...)."""


class OutputError(ParameterError, OSError):
    """An output path cannot be written (exists, no directory, read-only, disk full, ...)."""


class ConvergenceError(PillarflowError, RuntimeError):
    """A solver or fit did not converge."""


class PillarflowWarning(UserWarning):
    """Base class of pillarflow's warnings (data repaired, fit at a bound, ...)."""
