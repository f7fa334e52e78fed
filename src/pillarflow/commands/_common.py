"""Helpers shared by the sub-commands: strict numbers, value lists, JSON output, outputs."""

from __future__ import annotations

import argparse
import re

import numpy as np

from .._fs import check_outputs, check_writable, figure_path
from .._jsonio import dumps, to_jsonable
from .._validate import strict_float
from ..errors import ParameterError

__all__ = ["add_json_flag", "add_threads_flag", "check_outputs", "check_writable", "cli_float",
           "cli_int", "cli_nonnegative_int", "figure_path", "parse_values", "print_json",
           "strict_float", "threads_from", "to_jsonable"]

_INT_RE = re.compile(r"[+-]?[0-9]{1,18}")

#: the most points a value list or range may give one option
MAX_VALUES = 1_000_000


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
        from .._validate import human_bytes

        raise RequestTooLargeError(
            f"{flag} = {text!r} asks for {num} values: a table of at least {num:.3g} rows, "
            f"about {human_bytes(num * BYTES_PER_TABLE_ROW)}; at most {max_values} values "
            "per option")


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true",
                        help="print one JSON document on stdout (logs go to stderr)")


#: memory of one row of a CLI table: inputs, results, Python floats, CSV/JSON text [bytes]
BYTES_PER_TABLE_ROW = 2000


def value_grid(*axes: np.ndarray) -> list[np.ndarray]:
    """Every combination of the axes (``meshgrid``, ``ij``), refused if it cannot fit.

    Raises
    ------
    RequestTooLargeError
        With the number of rows and the memory estimate.
    """
    from .._validate import check_memory

    n = 1
    for a in axes:
        n *= int(np.size(a))
    check_memory(f"a table of {n:.3g} rows", n * BYTES_PER_TABLE_ROW,
                 hint="ask for fewer values per option")
    return np.meshgrid(*axes, indexing="ij")


def add_threads_flag(parser: argparse.ArgumentParser) -> None:
    """``--threads N``: the numba kernels' threads (default: the cores not busy now)."""
    parser.add_argument("--threads", type=int, default=None, metavar="N",
                        help="threads of the numba kernels, 1 <= N <= cores (default: the "
                        "cores not busy with other work now, NUMBA_NUM_THREADS if set; "
                        "reported as 'threads' in --json)")


def threads_from(args: argparse.Namespace, *, share: int = 1) -> int:
    """Apply ``--threads`` (or the default policy, divided among ``share`` processes) before
    any kernel runs; returns the count (see :mod:`pillarflow._threads`)."""
    from .._threads import apply_threads, check_threads, default_threads

    n = getattr(args, "threads", None)
    if n is None:
        return apply_threads(max(1, default_threads() // max(1, share)))
    return apply_threads(check_threads(n))
