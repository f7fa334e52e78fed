"""Input checks shared by the parameter objects, the physics functions and the CLI.

Each check raises an error of :mod:`pillarflow.errors` whose message names the parameter,
the offending value (formatted as a plain number, never ``np.float64(...)``) and the valid
range. Values are taken only as real numbers: text, bytes, booleans, complex numbers and
masked arrays are refused (:class:`~pillarflow.errors.ParameterTypeError`) rather than
silently converted, and an integer beyond a float is a
:class:`~pillarflow.errors.ParameterOverflowError`.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from typing import Any

import numpy as np

from .errors import (
    ParameterError,
    ParameterOverflowError,
    ParameterTypeError,
    RequestTooLargeError,
)

#: share of the machine's available memory one request may take
MEMORY_SHARE = 0.5

_FLOAT_RE = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?")


def strict_float(text: str) -> float:
    """A finite decimal number written the plain way (``29.5``, ``-1e-3``, ``.5``).

    Python's ``float`` also accepts ``29_5`` (as 295), ``nan``, ``inf``, ``1e999`` (as inf)
    and other spellings; none of these is a value a user means in a CLI option or a table
    cell, so all are refused.

    Raises
    ------
    ValueError
        The text is not such a number, or is too large for a float.
    """
    t = text.strip()
    if not _FLOAT_RE.fullmatch(t):
        raise ValueError(f"{text!r} is not a number")
    v = float(t)
    if not math.isfinite(v):
        raise ValueError(f"{text!r} is too large for a float (|x| < 1.8e308)")
    return v


def fmt(value: Any) -> str:
    """A value for a message: plain Python repr of numbers (``-1.93``, not ``np.float64``)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        if value.ndim == 0:
            return fmt(value.item())
        return f"array of shape {value.shape}"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return repr(value)


def _show(value: Any) -> str:
    return fmt(np.asarray(value)) if not isinstance(value, np.generic) else fmt(value)


def _reject_kind(name: str, value: Any) -> None:
    if value is None:
        raise ParameterTypeError(f"{name} = None is not a number")
    if isinstance(value, (str, bytes, bytearray, np.str_, np.bytes_)):
        raise ParameterTypeError(f"{name} = {value!r} is text, not a number; pass a float")
    if isinstance(value, (bool, np.bool_)):
        raise ParameterTypeError(f"{name} = {value!r} is a boolean, not a number")
    if isinstance(value, (complex, np.complexfloating)):
        raise ParameterTypeError(f"{name} = {fmt(value)} is complex; pass a real number")
    if isinstance(value, np.ma.MaskedArray) and np.ma.is_masked(value):
        raise ParameterTypeError(f"{name} is a masked array with masked values; fill or drop "
                                 "them first")


def as_float_array(name: str, value: Any) -> np.ndarray:
    """Convert ``value`` (a real number or an array of them) to a float array.

    Raises
    ------
    ParameterTypeError
        Text, bytes, booleans, complex numbers, masked values, or anything not a number.
    ParameterOverflowError
        A number too large for a float (``10**400``).
    """
    _reject_kind(name, value)
    if isinstance(value, np.ma.MaskedArray):
        value = np.ma.getdata(value)
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged lists
        raise ParameterTypeError(f"{name} = {value!r:.60} is not a number or a regular "
                                 f"array of numbers ({type(exc).__name__})") from None
    except OverflowError:
        raise ParameterOverflowError(f"{name} holds a number too large for a float; valid "
                                     "magnitudes are below 1.8e308") from None
    kind = raw.dtype.kind
    if kind == "b":
        raise ParameterTypeError(f"{name} holds booleans, not numbers")
    if kind == "c":
        raise ParameterTypeError(f"{name} holds complex numbers; pass real numbers")
    if kind in "USVMm":
        raise ParameterTypeError(f"{name} = {value!r:.60} is not a number (dtype "
                                 f"{raw.dtype}); pass floats")
    if kind == "O":
        for item in raw.ravel()[:1000]:
            _reject_kind(name, item)
    try:
        return np.asarray(raw, dtype=float)
    except OverflowError:
        raise ParameterOverflowError(f"{name} holds a number too large for a float; valid "
                                     "magnitudes are below 1.8e308") from None
    except (TypeError, ValueError):
        raise ParameterTypeError(f"{name} = {value!r:.60} is not a number") from None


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
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(arr)
        lo_ok = arr >= low if low_inclusive else arr > low
        hi_ok = arr <= high if high_inclusive else arr < high
    ok = finite & lo_ok & hi_ok
    if not np.all(ok):
        bad = arr[~ok] if arr.ndim else arr
        first = float(np.asarray(bad).ravel()[0])
        raise ParameterError(
            f"{name} = {fmt(first)}{_where(arr)} "
            f"{'is not finite' if not math.isfinite(first) else 'is out of range'}; "
            f"valid range: {range_text(name, low, high, low_inclusive, high_inclusive)}"
        )
    return arr


def _where(arr: np.ndarray) -> str:
    return "" if arr.ndim == 0 else f" (in {_show(arr)})"


def range_text(name: str, low: float, high: float, low_inclusive: bool = False,
               high_inclusive: bool = False) -> str:
    """``0 < name <= 90`` style text of an interval."""
    parts = []
    if math.isfinite(low):
        parts.append(f"{low:g} {'<=' if low_inclusive else '<'} ")
    parts.append(name)
    if math.isfinite(high):
        parts.append(f" {'<=' if high_inclusive else '<'} {high:g}")
    return "".join(parts)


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


def check_int(name: str, value: Any, low: int = 0, high: int | None = None) -> int:
    """An integer (not a bool, not a float) with ``low <= value <= high``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ParameterTypeError(f"{name} = {fmt(value)} is not an integer")
    v = int(value)
    if v < low or (high is not None and v > high):
        top = f" <= {high}" if high is not None else ""
        raise ParameterError(f"{name} = {v} is out of range; valid range: {low} <= {name}{top}")
    return v


def check_seed(name: str, value: Any) -> int | None:
    """A random seed: None or an integer 0 <= seed < 2**63 (NumPy's SeedSequence)."""
    if value is None:
        return None
    return check_int(name, value, 0, 2**63 - 1)


def available_memory_bytes() -> int:
    """Memory this process may still use [bytes]: MemAvailable of /proc/meminfo, else RAM."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8 * 2**30


def human_bytes(n: float) -> str:
    """``1.2 GiB`` style size."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"


def check_memory(what: str, n_bytes: float, *, hint: str = "") -> None:
    """Refuse a request whose estimated memory exceeds a share of the machine's.

    Raises
    ------
    RequestTooLargeError
        With the estimate and the memory available in the message.
    """
    limit = MEMORY_SHARE * available_memory_bytes()
    if not math.isfinite(n_bytes) or n_bytes > limit:
        shown = human_bytes(n_bytes) if math.isfinite(n_bytes) else "unbounded memory"
        raise RequestTooLargeError(
            f"{what} needs about {shown}; this machine has {human_bytes(limit)} for one "
            f"request{'; ' + hint if hint else ''}")


def check_work(what: str, n_units: float, limit: float, unit: str, *, hint: str = "") -> None:
    """Refuse a request of more than ``limit`` work units (steps, fits, samples)."""
    if not math.isfinite(n_units) or n_units > limit:
        shown = f"{n_units:.3g}" if math.isfinite(n_units) else "unbounded"
        raise RequestTooLargeError(
            f"{what} needs {shown} {unit}, more than the {limit:.3g} one run may take"
            f"{'; ' + hint if hint else ''}")


def broadcast_checked(named: Sequence[tuple[str, np.ndarray]], *, bytes_per_element: float,
                      what: str) -> tuple[int, ...]:
    """The broadcast shape of named arrays, checked for compatibility and memory.

    Raises
    ------
    ParameterError
        The shapes do not broadcast (the names and shapes are given).
    RequestTooLargeError
        The broadcast result would not fit in memory (the estimate is given).
    """
    try:
        shape = np.broadcast_shapes(*(np.shape(a) for _, a in named))
    except ValueError:
        shapes = ", ".join(f"{n} {np.shape(a)}" for n, a in named)
        raise ParameterError(f"shapes do not broadcast together: {shapes}") from None
    n = math.prod(shape)
    check_memory(f"{what} over {n:.3g} points (shape {shape})", n * bytes_per_element)
    return shape
