"""Helpers shared by the sub-commands: JSON output, value ranges, safe file writing."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError


def to_jsonable(value: Any) -> Any:
    """Convert NumPy values, paths and non-finite floats (→ ``None``) for JSON."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, np.str_):
        return str(value)
    return value


def print_json(doc: Any) -> None:
    """Print one JSON document on stdout."""
    print(json.dumps(to_jsonable(doc), indent=2, allow_nan=False))


def parse_values(name: str, text: str) -> np.ndarray:
    """Parse a CLI value: a number, a comma list ``a,b,c`` or a range ``start:stop:num``.

    Raises :class:`ParameterError` naming the flag when the text is not one of these.
    """
    text = text.strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            start, stop, num = float(parts[0]), float(parts[1]), int(parts[2])
            if num < 1:
                raise ValueError
            return np.linspace(start, stop, num)
        return np.array([float(v) for v in text.split(",")], dtype=float)
    except ValueError:
        raise ParameterError(
            f"--{name.replace('_', '-')} = {text!r} is not a number, a list 'a,b,c' "
            "or a range 'start:stop:num' (num >= 1)"
        ) from None


def check_writable(path: Path, force: bool, what: str = "--out") -> Path:
    """Refuse to overwrite an existing file unless ``force`` (DESIGN §4)."""
    path = Path(path)
    if path.exists() and not force:
        raise ParameterError(f"{what} = {str(path)!r} exists; pass --force to overwrite it")
    return path


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true",
                        help="print one JSON document on stdout (logs go to stderr)")
