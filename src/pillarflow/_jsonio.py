"""The one JSON encoder of pillarflow: NumPy values, paths and enums to plain Python.

Every ``to_dict``, every ``--json`` document and every JSON file the package writes goes
through :func:`to_plain`: NumPy scalars and arrays become Python numbers and lists, paths
and enums become text, and (for JSON, the default) non-finite floats become ``null``,
since strict JSON (RFC 8259) has no NaN or infinity.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from collections.abc import Mapping
from pathlib import PurePath
from typing import Any

import numpy as np


def to_plain(value: Any, *, finite: bool = True) -> Any:
    """Convert ``value`` recursively to plain Python (dict, list, str, int, float, bool, None).

    Parameters
    ----------
    value : any
        Mappings, sequences, NumPy arrays and scalars, paths, enums, dataclasses, numbers.
    finite : bool
        True (JSON): NaN and ±inf become ``None``. False: they stay floats (for in-memory
        records that still compute with them).
    """
    if value is None or type(value) is str:
        return value
    if isinstance(value, Mapping):
        return {str(k): to_plain(v, finite=finite) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [to_plain(v, finite=finite) for v in value]
    if isinstance(value, enum.Enum):
        return to_plain(value.value if not isinstance(value, enum.IntEnum)
                        else value.name.lower(), finite=finite)
    if isinstance(value, PurePath):
        return str(value)
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "US":
            return value.tolist()
        return to_plain(value.tolist(), finite=finite)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if (math.isfinite(v) or not finite) else None
    if isinstance(value, str):  # np.str_ and other str subclasses
        return str(value)
    if isinstance(value, np.generic):
        return to_plain(value.item(), finite=finite)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        if hasattr(value, "to_dict"):
            return to_plain(value.to_dict(), finite=finite)
        return to_plain(dataclasses.asdict(value), finite=finite)
    return value


def to_jsonable(value: Any) -> Any:
    """:func:`to_plain` for JSON (non-finite floats → ``None``)."""
    return to_plain(value, finite=True)


def dumps(doc: Any, *, indent: int | None = 2) -> str:
    """One strict JSON document (no NaN, no infinity) of ``doc``."""
    return json.dumps(to_jsonable(doc), indent=indent, allow_nan=False)


def write_json(path: Any, doc: Any, *, indent: int | None = 2) -> Any:
    """Write ``doc`` as strict JSON to ``path`` atomically (temporary file + rename)."""
    from ._fs import atomic_write_text

    return atomic_write_text(path, dumps(doc, indent=indent) + "\n")
