"""Input checks shared by the parameter objects, the physics functions and the CLI.

Each check raises :class:`~pillarflow.errors.ParameterError` with a message that names
the parameter, the offending value and the valid range.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import ParameterError


def _show(value: Any) -> str:
    arr = np.asarray(value)
    if arr.ndim == 0:
        return repr(arr.item())
    return f"array of shape {arr.shape}"


def as_float_array(name: str, value: Any) -> np.ndarray:
    """Convert ``value`` to a float array, naming ``name`` if that is impossible."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} = {value!r} is not a number") from exc
    return arr


def check_range(
    name: str,
    value: Any,
    low: float = -math.inf,
    high: float = math.inf,
    *,
    low_inclusive: bool = False,
    high_inclusive: bool = False,
) -> np.ndarray:
    """Check that every element of ``value`` is finite and inside the given interval.

    Returns the value as a float array. The error message names the first bad element.
    """
    arr = as_float_array(name, value)
    finite = np.isfinite(arr)
    lo_ok = arr >= low if low_inclusive else arr > low
    hi_ok = arr <= high if high_inclusive else arr < high
    ok = finite & lo_ok & hi_ok
    if not np.all(ok):
        bad = arr[~ok] if arr.ndim else arr
        first = float(np.asarray(bad).ravel()[0])
        lo_sym = "<=" if low_inclusive else "<"
        hi_sym = "<=" if high_inclusive else "<"
        parts = []
        if math.isfinite(low):
            parts.append(f"{low:g} {lo_sym} ")
        parts.append(name)
        if math.isfinite(high):
            parts.append(f" {hi_sym} {high:g}")
        where = "" if arr.ndim == 0 else f" (in {_show(arr)})"
        reason = "is not finite" if not np.isfinite(first) else "is out of range"
        raise ParameterError(
            f"{name} = {first!r}{where} {reason}; valid range: {''.join(parts)}"
        )
    return arr


def check_positive(name: str, value: Any) -> np.ndarray:
    """Finite and strictly positive."""
    return check_range(name, value, 0.0)


def check_nonnegative(name: str, value: Any) -> np.ndarray:
    """Finite and zero or positive."""
    return check_range(name, value, 0.0, low_inclusive=True)


def scalar(name: str, value: Any) -> float:
    """A single finite float, or a ParameterError naming ``name``."""
    arr = as_float_array(name, value)
    if arr.ndim != 0:
        raise ParameterError(f"{name} must be a single number, got {_show(arr)}")
    return float(arr)
