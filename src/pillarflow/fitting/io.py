"""Input tables of the fits: stopping thicknesses and steady flow rates.

Two tidy tables, one row per measurement, units in the column names (DESIGN §4):

* stopping data — ``chi_per_cm2, theta_deg, hstop_over_d`` and optionally
  ``hstop_std_over_d`` (one standard deviation of h_stop/d);
* flow data — ``chi_per_cm2, theta_deg, h_over_d, Q_tilde`` and optionally
  ``Q_tilde_std`` (one standard deviation of Q̃), the table ``pillarflow process`` writes.

Extra columns (``n_repeats``, ``Q_kg_s``, ...) are allowed and ignored. A missing or
misspelt column, text in a number, NaN or an out-of-range value raises
:class:`~pillarflow.errors.DataFormatError` naming the column, the row and the value.
"""

from __future__ import annotations

import csv
import difflib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._fs import read_text
from .._validate import strict_float
from ..errors import DataFormatError

STOPPING_COLUMNS = ("chi_per_cm2", "theta_deg", "hstop_over_d")
STOPPING_OPTIONAL = ("hstop_std_over_d",)
FLOW_COLUMNS = ("chi_per_cm2", "theta_deg", "h_over_d", "Q_tilde")
FLOW_OPTIONAL = ("Q_tilde_std",)

# column -> (low, high, low inclusive); checks applied on construction
_RANGES: dict[str, tuple[float, float, bool]] = {
    "chi_per_cm2": (0.0, np.inf, True),
    "theta_deg": (0.0, 90.0, False),
    "hstop_over_d": (0.0, 1e6, False),
    # a standard deviation below 1e-9 of a dimensionless O(1..100) value is no measurement
    # (and 1/sigma^2 of 1e-300 overflows the weights)
    "hstop_std_over_d": (1e-9, 1e6, True),
    "h_over_d": (0.0, 1e7, False),
    "Q_tilde": (0.0, 1e12, False),
    "Q_tilde_std": (1e-9, 1e12, True),
}


def _column(name: str, values: Any, source: str) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise DataFormatError(f"{source}: column {name!r} is not numeric: {exc}") from None
    low, high, low_incl = _RANGES[name]
    bad_nan = ~np.isfinite(arr)
    if np.any(bad_nan):
        row = int(np.flatnonzero(bad_nan)[0])
        raise DataFormatError(
            f"{source}: column {name!r} row {row + 1} is {float(arr[row])!r}; "
            "every value must be a finite number")
    ok = (arr >= low if low_incl else arr > low) & (arr < high)
    if not np.all(ok):
        row = int(np.flatnonzero(~ok)[0])
        lo = "<=" if low_incl else "<"
        rng = f"{low:g} {lo} {name}" + (f" < {high:g}" if np.isfinite(high) else "")
        raise DataFormatError(
            f"{source}: column {name!r} row {row + 1} = {float(arr[row])!r} is out of range; "
            f"valid range: {rng}")
    return arr


def _build(columns: Mapping[str, Any], required: tuple[str, ...], optional: tuple[str, ...],
           source: str) -> dict[str, np.ndarray | None]:
    missing = [c for c in required if c not in columns]
    if missing:
        hints = []
        for m in missing:
            close = difflib.get_close_matches(m, list(columns), n=1)
            hints.append(f"{m!r}" + (f" (found {close[0]!r}: misspelt?)" if close else ""))
        raise DataFormatError(
            f"{source}: missing column(s) {', '.join(hints)}; required columns: "
            f"{', '.join(required)} (optional: {', '.join(optional)})")
    out: dict[str, np.ndarray | None] = {c: _column(c, columns[c], source) for c in required}
    for c in optional:
        out[c] = _column(c, columns[c], source) if c in columns else None
    sizes = {c: a.size for c, a in out.items() if a is not None}
    if len(set(sizes.values())) > 1:
        raise DataFormatError(f"{source}: columns have different lengths {sizes}")
    if next(iter(sizes.values())) == 0:
        raise DataFormatError(f"{source}: the table has no rows")
    return out


def _frozen(arr: np.ndarray | None) -> np.ndarray | None:
    if arr is not None:
        arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True)
class StoppingData:
    """Stopping thicknesses h_stop(θ, χ) (paper Fig. 2); read-only arrays of one length.

    Attributes
    ----------
    chi_per_cm2 : ndarray
        Pillar density χ [cm⁻²].
    theta_deg : ndarray
        Slope θ [deg].
    hstop_over_d : ndarray
        Stopping thickness h_stop/d (> 0).
    hstop_std_over_d : ndarray or None
        Its standard deviation (then the fits are weighted by 1/σ).
    """

    chi_per_cm2: np.ndarray
    theta_deg: np.ndarray
    hstop_over_d: np.ndarray
    hstop_std_over_d: np.ndarray | None = None

    @classmethod
    def from_columns(cls, columns: Mapping[str, Any], source: str = "stopping data"
                     ) -> StoppingData:
        """Validate and build from a mapping of column name → values (dict, DataFrame)."""
        c = _build(columns, STOPPING_COLUMNS, STOPPING_OPTIONAL, source)
        return cls(*(_frozen(c[k]) for k in STOPPING_COLUMNS + STOPPING_OPTIONAL))

    def __len__(self) -> int:
        return int(self.theta_deg.size)

    @property
    def densities(self) -> np.ndarray:
        """The distinct pillar densities χ [cm⁻²], sorted."""
        return np.unique(self.chi_per_cm2)

    def take(self, rows: np.ndarray) -> StoppingData:
        """The rows ``rows`` (an index array, repetition allowed)."""
        std = None if self.hstop_std_over_d is None else self.hstop_std_over_d[rows]
        return StoppingData(self.chi_per_cm2[rows], self.theta_deg[rows],
                            self.hstop_over_d[rows], std)


@dataclass(frozen=True, slots=True)
class FlowData:
    """Steady flow rates Q̃(θ, h, χ) (paper Figs. 3b, 4, 6); read-only arrays.

    Attributes
    ----------
    chi_per_cm2, theta_deg, h_over_d : ndarray
        Pillar density [cm⁻²], slope [deg], thickness h/d.
    Q_tilde : ndarray
        Normalised flow rate Q̃ = ⟨Q⟩/(ρ W g^{1/2} d^{3/2}) (> 0).
    Q_tilde_std : ndarray or None
        Its standard deviation (then the fits are weighted by 1/σ).
    """

    chi_per_cm2: np.ndarray
    theta_deg: np.ndarray
    h_over_d: np.ndarray
    Q_tilde: np.ndarray
    Q_tilde_std: np.ndarray | None = None

    @classmethod
    def from_columns(cls, columns: Mapping[str, Any], source: str = "flow data") -> FlowData:
        """Validate and build from a mapping of column name → values (dict, DataFrame)."""
        c = _build(columns, FLOW_COLUMNS, FLOW_OPTIONAL, source)
        return cls(*(_frozen(c[k]) for k in FLOW_COLUMNS + FLOW_OPTIONAL))

    def __len__(self) -> int:
        return int(self.theta_deg.size)

    @property
    def densities(self) -> np.ndarray:
        """The distinct pillar densities χ [cm⁻²], sorted."""
        return np.unique(self.chi_per_cm2)

    def take(self, rows: np.ndarray) -> FlowData:
        """The rows ``rows`` (an index array, repetition allowed)."""
        std = None if self.Q_tilde_std is None else self.Q_tilde_std[rows]
        return FlowData(self.chi_per_cm2[rows], self.theta_deg[rows], self.h_over_d[rows],
                        self.Q_tilde[rows], std)


def _read_csv(path: str | Path) -> tuple[dict[str, list[str]], str]:
    path = Path(path)
    source = str(path)
    text = read_text(path, "table")
    rows = list(csv.reader(line for line in text.splitlines() if line.strip()
                           and not line.lstrip().startswith("#")))
    if not rows:
        raise DataFormatError(f"{source}: the file is empty (expected a header row)")
    header = [h.strip() for h in rows[0]]
    cols: dict[str, list[str]] = {h: [] for h in header}
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise DataFormatError(
                f"{source}: line {i} has {len(row)} fields, the header has {len(header)}")
        for h, v in zip(header, row, strict=True):
            cols[h].append(v.strip())
    return cols, source


_MISSING = ("nan", "")


def _numeric(cols: dict[str, list[str]], wanted: tuple[str, ...], source: str
             ) -> dict[str, np.ndarray]:
    out = {}
    for name in wanted:
        if name not in cols:
            continue
        values = []
        for i, text in enumerate(cols[name]):
            try:
                values.append(strict_float(text) if text.lower() not in _MISSING
                              else float("nan"))
            except ValueError:
                raise DataFormatError(
                    f"{source}: column {name!r} row {i + 1} = {text!r} is not a number"
                ) from None
        out[name] = np.array(values, dtype=float)
    return out


def read_stopping_csv(path: str | Path) -> StoppingData:
    """Read a stopping table (columns ``chi_per_cm2, theta_deg, hstop_over_d``
    [, ``hstop_std_over_d``]) from a CSV file."""
    cols, source = _read_csv(path)
    wanted = STOPPING_COLUMNS + STOPPING_OPTIONAL
    num = _numeric(cols, wanted, source)
    missing = {c: cols[c] for c in cols if c not in num}
    return StoppingData.from_columns({**missing, **num}, source)


def read_flow_csv(path: str | Path) -> FlowData:
    """Read a flow table (columns ``chi_per_cm2, theta_deg, h_over_d, Q_tilde``
    [, ``Q_tilde_std``]) from a CSV file."""
    cols, source = _read_csv(path)
    wanted = FLOW_COLUMNS + FLOW_OPTIONAL
    num = _numeric(cols, wanted, source)
    missing = {c: cols[c] for c in cols if c not in num}
    return FlowData.from_columns({**missing, **num}, source)
