"""Scale records: the CSV format of a lab run, its reader and its writer.

Format (one file per run)::

    # pillarflow scale record
    # theta_deg = 29.5
    # chi_per_cm2 = 0.51
    # gate_mm = 5.5
    # h_over_d = 10.2
    # run_id = chi051_t295_r1
    time_s,mass_kg
    0.00,0.1523
    0.02,0.1524
    ...

* Comment lines start with ``#``; those of the form ``# key = value`` carry metadata
  (numbers are converted to ``float``, anything else, and ``run_id``, is kept as text).
* The header names ``time_s`` and exactly one of ``mass_kg`` or ``mass_g`` (grams are
  converted to kilograms). Other columns are ignored, with a :class:`MetadataWarning`.
* Empty, ``nan`` or ``inf`` fields are dropouts: the row is dropped with a
  :class:`DataRepairWarning`. Text in a number is a :class:`DataFormatError` naming the file,
  the line and the column.
* Repeated time stamps are averaged and a few out-of-order stamps are sorted (each with a
  :class:`DataRepairWarning`); a time column that runs backwards (a reversed file, or a clock
  reset in the middle of a log) is a :class:`DataFormatError`.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._fs import atomic_write_text, check_writable, read_text
from ..errors import DataFormatError, ParameterError
from .warnings import DataRepairWarning, MetadataWarning, warn

TIME_COLUMN = "time_s"
MASS_COLUMNS = {"mass_kg": 1.0, "mass_g": 1e-3}
"""Accepted mass columns and their factor to kilograms."""

#: metadata keys with a meaning in the pipeline (others are kept as they are)
KNOWN_METADATA = ("theta_deg", "chi_per_cm2", "gate_mm", "h_over_d", "h_mm", "run_id")

#: fraction of backward time steps above which the time column is rejected, not sorted
MAX_BACKWARD_FRACTION = 0.05

#: largest |mass| a scale can read [kg] (10 000 t) and |time stamp| [s] (about 30 years)
MAX_SCALE_KG = 1e7
MAX_TIME_S = 1e9

#: Froude number above which a steady flow rate is not a dense granular flow down an
#: incline (the paper's flows have Fr < 2; dense inclined flows stay below about 10)
MAX_PLAUSIBLE_FROUDE = 20.0

_META_RE = re.compile(r"^#\s*([A-Za-z_][A-Za-z0-9_.\-]*)\s*[=:]\s*(.*?)\s*$")
_UNIT_SUFFIX_RE = re.compile(r"^([-+0-9.eE]+)\s*([A-Za-z]+)$")
_ALIASES = {
    "time": TIME_COLUMN, "t": TIME_COLUMN, "t_s": TIME_COLUMN, "time_sec": TIME_COLUMN,
    "times": TIME_COLUMN, "seconds": TIME_COLUMN, "time_ms": TIME_COLUMN,
    "mass": "mass_kg", "m": "mass_kg", "m_kg": "mass_kg", "m_g": "mass_g",
    "weight": "mass_kg", "mass_kgs": "mass_kg", "mass_gram": "mass_g", "mass_grams": "mass_g",
}


@dataclass(frozen=True, eq=False)
class ScaleRecord:
    """One scale record: the mass M(t) on the scale and the run's metadata.

    Attributes
    ----------
    time_s : ndarray
        Time stamps [s], strictly increasing after the reader's repairs.
    mass_kg : ndarray
        Mass on the scale [kg] (tare included).
    metadata : dict
        ``key -> value`` from the ``# key = value`` lines (floats where numeric).
    source : str
        The file read (``"<memory>"`` for a record built in code).
    warnings : tuple of str
        Every repair the reader made, as ``"WarningClass: message"``.
    """

    time_s: np.ndarray
    mass_kg: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)
    source: str = "<memory>"
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        t = np.asarray(self.time_s, dtype=float)
        m = np.asarray(self.mass_kg, dtype=float)
        if t.ndim != 1 or t.shape != m.shape:
            raise ParameterError(
                f"time_s and mass_kg must be 1-D arrays of the same length, got shapes "
                f"{t.shape} and {m.shape}"
            )
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "mass_kg", m)
        object.__setattr__(self, "metadata", dict(self.metadata))

    def __len__(self) -> int:
        return int(self.time_s.size)

    @property
    def duration_s(self) -> float:
        """Time between the first and the last sample [s]."""
        return float(self.time_s[-1] - self.time_s[0]) if len(self) else 0.0

    @property
    def run_id(self) -> str:
        """``run_id`` from the metadata, else the file name without its suffix."""
        rid = self.metadata.get("run_id")
        if rid is not None:
            return _format_value(rid)
        return Path(self.source).stem if self.source != "<memory>" else "run"


# ---------------------------------------------------------------------------------- writing


def _format_value(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def write_scale_record(
    path: str | Path,
    time_s: Any,
    mass_kg: Any,
    metadata: Mapping[str, Any] | None = None,
    force: bool = False,
) -> Path:
    """Write a scale record in the pillarflow CSV format (read back by :func:`read_scale_record`).

    Parameters
    ----------
    path : str or Path
        File to write; an existing file is refused unless ``force``.
    time_s, mass_kg : array_like
        Time stamps [s] and the mass on the scale [kg], same length, finite. Values are
        written with 17 significant digits (``repr``), so a read gives back the same floats.
    metadata : mapping, optional
        Written as ``# key = value`` lines. Keys must be identifiers (letters, digits, ``_``,
        ``.``, ``-``); values must fit on one line.
    force : bool
        Overwrite ``path`` if it exists.

    Returns
    -------
    Path
        The path written.
    """
    path = check_writable(path, force, "path")
    t = np.asarray(time_s, dtype=float)
    m = np.asarray(mass_kg, dtype=float)
    if t.ndim != 1 or t.shape != m.shape:
        raise ParameterError(
            f"time_s and mass_kg must be 1-D arrays of the same length, got shapes "
            f"{t.shape} and {m.shape}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(m))):
        raise ParameterError("time_s and mass_kg must be finite (NaN or inf found)")
    lines = ["# pillarflow scale record"]
    for key, value in (metadata or {}).items():
        key = str(key)
        text = _format_value(value)
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.\-]*", key):
            raise ParameterError(
                f"metadata key {key!r} is not valid; keys are letters, digits, '_', '.', '-' "
                "and start with a letter or '_'"
            )
        if "\n" in text or "\r" in text:
            raise ParameterError(f"metadata value of {key!r} = {text!r} spans several lines")
        lines.append(f"# {key} = {text}")
    lines.append(f"{TIME_COLUMN},mass_kg")
    lines.extend(f"{ti!r},{mi!r}" for ti, mi in zip(t.tolist(), m.tolist(), strict=True))
    return atomic_write_text(path, "\n".join(lines) + "\n", what="path")


# ---------------------------------------------------------------------------------- reading


#: metadata keys always kept as text
TEXT_METADATA = ("run_id", "operator", "date", "material", "notes")


def _parse_meta_value(text: str, key: str = "") -> Any:
    if key in TEXT_METADATA:
        return text
    try:
        value = float(text)
    except ValueError:
        return text
    return value


def _suggest(name: str, choices: tuple[str, ...]) -> str:
    key = name.strip().lower()
    if key in _ALIASES:
        return _ALIASES[key]
    close = difflib.get_close_matches(key, choices, n=1, cutoff=0.6)
    return close[0] if close else ""


def _header_error(src: str, lineno: int, header: list[str], problem: str) -> DataFormatError:
    hints = []
    for col in header:
        if col in (TIME_COLUMN, *MASS_COLUMNS):
            continue
        guess = _suggest(col, (TIME_COLUMN, *MASS_COLUMNS))
        if guess:
            extra = " (convert milliseconds to seconds)" if col.lower() == "time_ms" else ""
            if guess == "mass_kg" and col.lower() in ("mass", "m", "weight"):
                guess = "mass_kg' or 'mass_g"
            hints.append(f"column {col!r}: did you mean {guess!r}?{extra}")
    hint = ("; " + "; ".join(hints)) if hints else ""
    return DataFormatError(
        f"{src}:{lineno}: {problem}; header is {','.join(header)!r}; a scale record needs "
        f"the columns 'time_s' and one of 'mass_kg' or 'mass_g'{hint}"
    )


def _split(line: str, delimiter: str) -> list[str]:
    return [f.strip() for f in line.split(delimiter)]


def _parse_number(text: str, unit: str, src: str, lineno: int, column: str) -> float:
    """One field: a float, NaN for a dropout, or a DataFormatError naming the place."""
    low = text.strip().lower()
    if low in ("", "nan", "na", "n/a", "null", "none", "-", "inf", "+inf", "-inf",
               "infinity", "-infinity"):
        return math.nan
    try:
        return float(low)
    except ValueError:
        pass
    match = _UNIT_SUFFIX_RE.match(text.strip())
    if match:
        found = match.group(2)
        if found.lower() != unit.lower():
            raise DataFormatError(
                f"{src}:{lineno}: mixed units: column {column!r} (unit {unit!r}) holds "
                f"{text!r} in {found!r}; give every value in the column's unit"
            )
        try:
            return float(match.group(1))
        except ValueError:
            pass
    raise DataFormatError(
        f"{src}:{lineno}: column {column!r} holds {text!r}, which is not a number"
    )


def read_scale_record(path: str | Path) -> ScaleRecord:
    """Read a scale record (see the module docstring for the format).

    Parameters
    ----------
    path : str or Path
        A CSV file with ``time_s`` and ``mass_kg`` (or ``mass_g``) columns.

    Returns
    -------
    ScaleRecord
        Times strictly increasing, masses in kg, metadata, the source path and the list
        of repairs made (each also issued as a :class:`DataRepairWarning`).

    Raises
    ------
    DataFormatError
        Missing file, empty file, missing or misspelt columns (with a suggestion), both
        ``mass_kg`` and ``mass_g``, text in a number, rows with the wrong number of fields,
        mixed units, a time column running backwards, fewer than two valid samples.
    """
    path = Path(path)
    src = str(path)
    text = read_text(path, "scale record")
    notes: list[str] = []
    metadata: dict[str, Any] = {}
    header: list[str] | None = None
    header_line = 0
    delimiter = ","
    rows: list[tuple[int, list[str]]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            match = _META_RE.match(line)
            if match:
                key, value = match.group(1), match.group(2)
                if header is not None:
                    warn(MetadataWarning, f"{src}:{lineno}: metadata line after the header "
                         f"({key} = {value}) used", notes)
                if key in metadata and metadata[key] != _parse_meta_value(value, key):
                    raise DataFormatError(
                        f"{src}:{lineno}: metadata {key!r} given twice with different "
                        f"values ({metadata[key]!r} and {value!r})"
                    )
                parsed = _parse_meta_value(value, key)
                # nan is the writer's "not known" (reproduce's gate runs: h_over_d = nan);
                # an infinite condition is no measurement
                if isinstance(parsed, float) and math.isinf(parsed):
                    raise DataFormatError(f"{src}:{lineno}: metadata {key} = {value.strip()} "
                                          "is infinite; give its value, nan if it is not "
                                          "known, or leave the line out")
                metadata[key] = parsed
            continue
        if header is None:
            delimiter = next((d for d in (",", ";", "\t") if d in line), ",")
            header = _split(line, delimiter)
            header_line = lineno
            continue
        rows.append((lineno, _split(line, delimiter)))
    if header is None:
        raise DataFormatError(f"{src}: file is empty (no header line 'time_s,mass_kg')")
    columns = [c.strip() for c in header]
    lower = [c.lower() for c in columns]
    if TIME_COLUMN not in lower:
        raise _header_error(src, header_line, columns, "no 'time_s' column")
    mass_present = [c for c in MASS_COLUMNS if c in lower]
    if not mass_present:
        raise _header_error(src, header_line, columns, "no mass column")
    if len(mass_present) > 1:
        raise DataFormatError(
            f"{src}:{header_line}: both 'mass_kg' and 'mass_g' columns; keep exactly one "
            "(mass_g is converted to kg)"
        )
    if len(set(lower)) != len(lower):
        raise DataFormatError(f"{src}:{header_line}: repeated column names in {columns!r}")
    mass_col = mass_present[0]
    unit = mass_col.split("_", 1)[1]
    meta_unit = metadata.get("mass_unit")
    if meta_unit is not None and str(meta_unit).strip().lower() != unit:
        raise DataFormatError(
            f"{src}: mixed units: metadata says mass_unit = {meta_unit!r} but the column is "
            f"{mass_col!r}"
        )
    extra = [c for c in columns if c.lower() not in (TIME_COLUMN, mass_col)]
    if extra:
        warn(MetadataWarning, f"{src}: columns {extra!r} ignored", notes)
    it, im = lower.index(TIME_COLUMN), lower.index(mass_col)
    if not rows:
        raise DataFormatError(f"{src}: no data rows after the header (line {header_line})")
    n = len(columns)
    t = np.empty(len(rows))
    m = np.empty(len(rows))
    lines = np.empty(len(rows), dtype=int)
    for k, (lineno, fields) in enumerate(rows):
        if len(fields) != n:
            raise DataFormatError(
                f"{src}:{lineno}: {len(fields)} fields, expected {n} ({','.join(columns)}); "
                "is a decimal comma used?"
            )
        t[k] = _parse_number(fields[it], "s", src, lineno, TIME_COLUMN)
        m[k] = _parse_number(fields[im], unit, src, lineno, mass_col)
        lines[k] = lineno
    m = m * MASS_COLUMNS[mass_col]
    _check_magnitudes(src, t, m, lines)
    bad = ~(np.isfinite(t) & np.isfinite(m))
    if np.any(bad):
        first = ", ".join(str(v) for v in lines[bad][:5])
        more = " ..." if bad.sum() > 5 else ""
        warn(DataRepairWarning, f"{src}: dropped {int(bad.sum())} row(s) with a missing, NaN "
             f"or infinite value (lines {first}{more})", notes)
        t, m, lines = t[~bad], m[~bad], lines[~bad]
    if t.size < 2:
        raise DataFormatError(f"{src}: fewer than two valid samples ({t.size})")
    t, m = _repair_time(t, m, lines, src, notes)
    return ScaleRecord(time_s=t, mass_kg=m, metadata=metadata, source=src,
                       warnings=tuple(notes))


def _check_magnitudes(src: str, t: np.ndarray, m: np.ndarray, lines: np.ndarray) -> None:
    """Refuse masses or times no scale or clock gives (|m| > 1e7 kg, |t| > 1e9 s)."""
    for name, arr, limit, unit in (("mass", m, MAX_SCALE_KG, "kg"),
                                   ("time_s", t, MAX_TIME_S, "s")):
        with np.errstate(invalid="ignore"):
            bad = np.abs(arr) > limit
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise DataFormatError(
                f"{src}:{int(lines[k])}: {name} = {float(arr[k]):g} {unit} is beyond what a "
                f"scale record holds (|value| <= {limit:g} {unit}); check the column's unit")


def check_plausible_flow(src: str, q_kg_s: float, froude: float, h_m: float,
                         theta_deg: float, mass_column: str = "mass_kg",
                         notes: list[str] | None = None) -> None:
    """Warn when a measured flow rate is not a dense granular flow given the metadata.

    The Froude number Fr = U/√(g h cos θ) of the run's flow rate, thickness and slope is
    compared with :data:`MAX_PLAUSIBLE_FROUDE`; far above it, the likely cause is a mass
    column in grams under a ``mass_kg`` header (a factor 1000 in Q and in Fr).
    """
    if not (math.isfinite(froude) and froude > MAX_PLAUSIBLE_FROUDE):
        return
    warn(MetadataWarning,
         f"{src}: Q = {q_kg_s:.4g} kg/s with h = {h_m * 1e3:.3g} mm at {theta_deg:g} deg gives "
         f"Fr = {froude:.3g}, not a dense granular flow (Fr <= {MAX_PLAUSIBLE_FROUDE:g}); are "
         f"the masses in grams under a {mass_column!r} header? (name the column 'mass_g')",
         notes)


def _repair_time(t: np.ndarray, m: np.ndarray, lines: np.ndarray, src: str,
                 notes: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Sort a few out-of-order stamps and average repeated ones; reject a backward clock."""
    dt = np.diff(t)
    back = dt < 0
    if np.any(back):
        frac = back.mean()
        typical = float(np.median(np.abs(dt[dt != 0]))) if np.any(dt != 0) else 0.0
        jump = -dt.min()
        first = int(lines[1:][back][0])
        if frac > MAX_BACKWARD_FRACTION or t[-1] <= t[0] or (
            typical > 0 and jump > 50 * typical and jump > 0.1 * (t.max() - t.min())
        ):
            raise DataFormatError(
                f"{src}:{first}: time_s decreases ({int(back.sum())} backward step(s), "
                f"largest {jump:.4g} s); the time column must increase (a reversed file or "
                "a clock reset cannot be repaired)"
            )
        order = np.argsort(t, kind="stable")
        t, m = t[order], m[order]
        warn(DataRepairWarning, f"{src}: {int(back.sum())} out-of-order time stamp(s) sorted "
             f"(first at line {first})", notes)
    dup = np.diff(t) == 0
    if np.any(dup):
        uniq, inverse, counts = np.unique(t, return_inverse=True, return_counts=True)
        m = np.bincount(inverse, weights=m) / counts
        warn(DataRepairWarning, f"{src}: {int(dup.sum())} repeated time stamp(s); masses at "
             "the same time averaged", notes)
        t = uniq
    if t.size < 2:
        raise DataFormatError(f"{src}: fewer than two distinct time stamps")
    return t, m
