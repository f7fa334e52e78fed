"""Helpers shared by the sub-commands: strict numbers, value lists, JSON output, outputs."""

from __future__ import annotations

import argparse
import math
import re

import numpy as np

from .._fs import check_outputs, check_writable, figure_path
from .._jsonio import dumps, to_jsonable
from ..errors import ParameterError

__all__ = ["add_json_flag", "check_outputs", "check_writable", "cli_float", "cli_int",
           "cli_nonnegative_int", "figure_path", "parse_values", "print_json", "strict_float",
           "to_jsonable"]

_FLOAT_RE = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")
_INT_RE = re.compile(r"[+-]?\d{1,18}")

#: the most points a value list or range may give one option
MAX_VALUES = 1_000_000


def strict_float(text: str) -> float:
    """A finite decimal number written the plain way (``29.5``, ``-1e-3``, ``.5``).

    Python's ``float`` also accepts ``29_5`` (as 295), ``nan``, ``inf``, ``1e999`` (as inf)
    and surrounding blanks; none of these is a value a user means, so all are refused.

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


def cli_float(text: str) -> float:
    """argparse ``type=`` for every float option (see :func:`strict_float`)."""
    try:
        return strict_float(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{exc}; give a finite decimal number") from None


def cli_int(text: str) -> int:
    """argparse ``type=`` for every integer option: digits only, at most 18 of them."""
    if not _INT_RE.fullmatch(text.strip()):
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer")
    return int(text.strip())


def cli_nonnegative_int(text: str) -> int:
    """argparse ``type=`` for counts and seeds: an integer >= 0."""
    v = cli_int(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text!r} is negative; valid range: >= 0")
    return v


def print_json(doc: object) -> None:
    """Print one strict JSON document on stdout."""
    print(dumps(doc, indent=2))


def parse_values(name: str, text: str, *, max_values: int = MAX_VALUES) -> np.ndarray:
    """Parse a CLI value: a number, a comma list ``a,b,c`` or a range ``start:stop:num``.

    Numbers are read by :func:`strict_float`; a range has ``1 <= num <= max_values``.

    Raises
    ------
    ParameterError
        Naming the flag, when the text is not one of these forms.
    RequestTooLargeError
        When the list or range holds more than ``max_values`` values.
    """
    flag = f"--{name.replace('_', '-')}"
    text = text.strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop = strict_float(parts[0]), strict_float(parts[1])
            num = int(parts[2]) if _INT_RE.fullmatch(parts[2].strip()) else -1
            if num < 1:
                raise ValueError
            _check_count(flag, text, num, max_values)
            return np.linspace(start, stop, num)
        items = text.split(",")
        _check_count(flag, text[:40], len(items), max_values)
        return np.array([strict_float(v) for v in items], dtype=float)
    except ValueError as exc:
        if isinstance(exc, ParameterError):
            raise
        raise ParameterError(
            f"{flag} = {text[:60]!r} is not a finite number, a list 'a,b,c' "
            "or a range 'start:stop:num' (num >= 1)"
        ) from None


def _check_count(flag: str, text: str, num: int, max_values: int) -> None:
    from ..errors import RequestTooLargeError

    if num > max_values:
        raise RequestTooLargeError(f"{flag} = {text!r} asks for {num} values; at most "
                                   f"{max_values} per option")


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true",
                        help="print one JSON document on stdout (logs go to stderr)")
