"""The record cache of ``pillarflow reproduce``: a record counts only with a valid seal.

Each cached scale record ``runs/<id>.csv`` is written atomically (temporary file renamed
into place) and then sealed: ``runs/<id>.csv.sha256`` holds the SHA-256 digest and the
size of the bytes written. A record is reused only if its seal exists and matches, so a
record cut by a killed run, or one edited or truncated afterwards (even at a line end),
is recomputed, with a :class:`CacheWarning`, instead of silently changing the fits.
"""

from __future__ import annotations

import contextlib
import hashlib
import warnings
from pathlib import Path

from .._fs import atomic_write_text
from ..errors import PillarflowWarning

SEAL_SUFFIX = ".sha256"


class CacheWarning(PillarflowWarning):
    """A cached record was damaged or unsealed and is recomputed."""


def seal_path(path: Path | str) -> Path:
    """The seal file of a record."""
    path = Path(path)
    return path.with_name(path.name + SEAL_SUFFIX)


def _digest(path: Path) -> tuple[str, int]:
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
            size += len(block)
    return h.hexdigest(), size


def seal(path: Path | str) -> Path:
    """Write the seal of a finished record (atomically); returns the record's path."""
    path = Path(path)
    digest, size = _digest(path)
    atomic_write_text(seal_path(path), f"{digest}  {size}  {path.name}\n", what="cache")
    return path


def is_valid(path: Path | str, *, warn: bool = True) -> bool:
    """True if ``path`` is a sealed record whose bytes match its seal.

    A record that exists but is unsealed or does not match is removed (with its seal) and
    reported by a :class:`CacheWarning`; a missing record is simply not valid.
    """
    path = Path(path)
    if not path.is_file() or path.is_symlink():
        return False
    reason = ""
    try:
        fields = seal_path(path).read_text(encoding="ascii").split()
        digest, size = _digest(path)
        if len(fields) < 2 or fields[0] != digest or fields[1] != str(size):
            reason = "its checksum does not match (cut or changed since it was written)"
    except FileNotFoundError:
        reason = "it has no seal (written by an interrupted run or an older version)"
    except (OSError, UnicodeDecodeError):
        reason = "its seal cannot be read"
    if not reason:
        return True
    if warn:
        warnings.warn(f"cached record {str(path)!r} is not used: {reason}; recomputing it",
                      CacheWarning, stacklevel=2)
    for p in (path, seal_path(path)):
        with contextlib.suppress(OSError):
            p.unlink()
    return False


def valid_records(paths: list[Path]) -> list[bool]:
    """:func:`is_valid` of each record, with one :class:`CacheWarning` for all bad ones."""
    bad: list[str] = []
    ok = []
    for p in paths:
        exists = Path(p).is_file()
        good = is_valid(p, warn=False)
        if exists and not good:
            bad.append(Path(p).name)
        ok.append(good)
    if bad:
        shown = ", ".join(bad[:3]) + (f" and {len(bad) - 3} more" if len(bad) > 3 else "")
        warnings.warn(f"{len(bad)} cached record(s) not used ({shown}): cut, changed or "
                      "unsealed since they were written; recomputing them", CacheWarning,
                      stacklevel=2)
    return ok
