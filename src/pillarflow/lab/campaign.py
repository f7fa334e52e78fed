"""Campaigns: runs grouped by conditions, and the tidy table the fitting step reads.

Repeats are runs with the same nominal conditions: slope θ, pillar density χ and either the
gate aperture H (when every run of the campaign gives ``gate_mm``) or the thickness h/d.
Values are "the same" within the stated tolerances :data:`GROUP_TOLERANCES` (θ ±0.05°,
χ ±0.5 % relative, H ±0.05 mm, h/d ±0.25 ≈ the 0.1 mm thickness reading for d = 0.45 mm):
runs are clustered on each condition in turn (sorted values, a new cluster where the gap to
the previous value exceeds the tolerance). A group reports the nominal θ and χ: the median
run's value over the whole cluster of that density (and of that density and slope for θ),
not a float mean such as 0.5099999999999999, so all groups of one density share one χ
exactly. Only steady runs enter a group. Per group:

* ``Q_kg_s`` is the mean of the runs' ⟨Q⟩;
* ``Q_std_kg_s`` is the **standard error of that mean**: the larger of the between-run
  estimate s/√n (s the sample standard deviation, ddof = 1) and the within-run one
  √(Σ σ_i²)/n (for n = 1, the run's own error);
* ``Q_spread_kg_s`` is s itself (the dispersion the paper quotes), NaN for n = 1;
* ``h_over_d``, ``h_mm`` are the means of the runs' measured thicknesses; U, Fr, I_b are
  recomputed from the group means;
* ``n_repeats`` (steady runs averaged) and ``n_runs`` are integers.

Tidy table columns (:data:`TIDY_COLUMNS`): ``chi_per_cm2, theta_deg, h_over_d, Q_tilde,
Q_tilde_std, n_repeats`` then ``Q_kg_s, Q_std_kg_s, Q_spread_kg_s, h_mm, gate_mm, U_m_s, Fr,
I_b, n_runs, run_ids``.
"""

from __future__ import annotations

import csv
import difflib
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._fs import atomic_write, check_writable
from .._jsonio import to_plain
from ..errors import DataFormatError, ParameterError
from ..params import PAPER, ModelParams
from .derived import derived_quantities, q_tilde_scale_kg_s
from .runs import RunResult, analyse_run
from .warnings import NoPlateauWarning, warn

REQUIRED_COLUMNS = ("chi_per_cm2", "theta_deg", "h_over_d", "Q_tilde", "Q_tilde_std",
                    "n_repeats")
TIDY_COLUMNS = REQUIRED_COLUMNS + ("Q_kg_s", "Q_std_kg_s", "Q_spread_kg_s", "h_mm", "gate_mm",
                                   "U_m_s", "Fr", "I_b", "n_runs", "run_ids")
TEXT_COLUMNS = ("run_ids", "run_id", "file", "state", "reason")
INT_COLUMNS = ("n_repeats", "n_runs")

GROUP_TOLERANCES: dict[str, tuple[float, str]] = {
    "theta_deg": (0.05, "absolute"),
    "chi_per_cm2": (0.005, "relative"),
    "gate_mm": (0.05, "absolute"),
    "h_over_d": (0.25, "absolute"),
}
"""Tolerance within which two runs' conditions are the same (module docstring)."""


@dataclass(frozen=True)
class GroupResult:
    """Repeat-averaged values of one set of conditions (see the module docstring)."""

    theta_deg: float
    chi_per_cm2: float
    h_over_d: float
    h_mm: float
    gate_mm: float
    n_repeats: int
    n_runs: int
    Q_kg_s: float
    Q_std_kg_s: float
    Q_spread_kg_s: float
    Q_tilde: float
    Q_tilde_std: float
    U_m_s: float
    Fr: float
    I_b: float
    run_ids: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        out["run_ids"] = list(self.run_ids)
        return out


class CampaignTable:
    """A small column table: ``table["Q_tilde"]`` is a NumPy array, ``len(table)`` the rows.

    Iterating gives the column names (like a DataFrame); :meth:`rows` gives dicts.
    """

    def __init__(self, columns: dict[str, Sequence[Any]]):
        lengths = {len(v) for v in columns.values()}
        if len(lengths) > 1:
            raise ParameterError(f"columns of unequal lengths {sorted(lengths)}")
        self._cols = {k: (np.asarray(v, dtype=object) if k in TEXT_COLUMNS
                          else _int_or_float(k, v)) for k, v in columns.items()}
        self._n = lengths.pop() if lengths else 0

    @property
    def columns(self) -> list[str]:
        return list(self._cols)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self._cols[name]
        except KeyError:
            close = difflib.get_close_matches(name, self._cols, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise KeyError(f"no column {name!r}{hint} (columns: {', '.join(self._cols)})") \
                from None

    def __contains__(self, name: object) -> bool:
        return name in self._cols

    def __iter__(self) -> Iterator[str]:
        return iter(self._cols)

    def __len__(self) -> int:
        return self._n

    def __repr__(self) -> str:
        return f"CampaignTable({self._n} rows; columns {', '.join(self._cols)})"

    def rows(self) -> list[dict[str, Any]]:
        return [{k: _plain(v[i]) for k, v in self._cols.items()} for i in range(self._n)]

    def to_dict(self) -> dict[str, list[Any]]:
        return {k: [_plain(x) for x in v] for k, v in self._cols.items()}

    def to_pandas(self) -> Any:
        """A :class:`pandas.DataFrame` (pandas is optional and imported here)."""
        import pandas as pd

        return pd.DataFrame(self.to_dict())

    def to_csv(self, path: str | Path, force: bool = False) -> Path:
        """Write as CSV (17 significant digits, ``nan`` for missing); refuses to overwrite."""
        path = check_writable(path, force, "path")
        with atomic_write(path, newline="", what="path") as fh:
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(self.columns)
            for row in self.rows():
                writer.writerow([_cell(row[c]) for c in self.columns])
        return path


def _plain(v: Any) -> Any:
    return to_plain(v, finite=False)


def _int_or_float(name: str, values: Sequence[Any]) -> np.ndarray:
    """Integer columns (:data:`INT_COLUMNS`) stay integers when every value is whole."""
    arr = np.asarray(values, dtype=float)
    if name in INT_COLUMNS and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)):
        return arr.astype(np.int64)
    return arr


def _cell(v: Any) -> str:
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return str(int(v)) if v.is_integer() and abs(v) < 1e15 else repr(v)
    return str(v)


def _clusters(values: np.ndarray, name: str) -> np.ndarray:
    """Cluster labels of ``values`` within the tolerance of ``name`` (single linkage)."""
    tol, kind = GROUP_TOLERANCES[name]
    labels = np.full(values.size, -1, dtype=np.intp)
    finite = np.flatnonzero(np.isfinite(values))
    order = finite[np.argsort(values[finite], kind="stable")]
    label = -1
    prev = math.nan
    for i in order:
        v = float(values[i])
        gap = tol * max(abs(prev), abs(v)) if kind == "relative" else tol
        if not (abs(v - prev) <= gap + 1e-12):
            label += 1
        labels[i] = label
        prev = v
    # NaN values (a condition not given) form their own cluster
    labels[~np.isfinite(values)] = label + 1
    return labels


def _group_index(runs: Sequence[RunResult], by_gate: bool
                 ) -> list[tuple[list[int], dict[str, float]]]:
    """Indices of the runs in each group of equal nominal conditions (the tolerances),
    with the nominal χ and θ of the group.

    The nominal value of a condition is taken over the whole cluster it was found in (all
    runs of that density, then all runs of that density and slope), so every group of one
    density reports the same χ and every group of one (χ, θ) the same θ.
    """
    if not runs:
        return []
    groups: list[tuple[list[int], dict[str, float]]] = [(list(range(len(runs))), {})]
    for name in ("chi_per_cm2", "theta_deg", "gate_mm" if by_gate else "h_over_d"):
        nxt: list[tuple[list[int], dict[str, float]]] = []
        for members, nominal in groups:
            vals = np.array([getattr(runs[i], name) for i in members], dtype=float)
            lab = _clusters(vals, name)
            for k in np.unique(lab):
                sub = [m for m, lk in zip(members, lab, strict=True) if lk == k]
                nom = dict(nominal)
                nom[name] = _nominal(float(getattr(runs[i], name)) for i in sub)
                nxt.append((sub, nom))
        groups = nxt
    return groups


def _nominal(values: Iterable[float]) -> float:
    """The nominal value of a group's condition: the median run's value (an actual value)."""
    arr = np.sort(np.asarray([v for v in values if math.isfinite(v)], dtype=float))
    return float(arr[(arr.size - 1) // 2]) if arr.size else math.nan


def _nanmean(x: Iterable[float]) -> float:
    arr = np.asarray(list(x), dtype=float)
    arr = arr[np.isfinite(arr)]
    return float(arr.mean()) if arr.size else math.nan


class Campaign:
    """A set of analysed runs, grouped into repeats of the same conditions.

    Parameters
    ----------
    runs : sequence of RunResult
        Analysed runs (see :func:`~pillarflow.lab.analyse_run`).
    params : ModelParams
        Model parameters for Q̃, U, Fr, I_b of the groups (default: those of the first run).
    """

    def __init__(self, runs: Sequence[RunResult], params: ModelParams | None = None):
        self.runs: list[RunResult] = list(runs)
        self.params = params or (self.runs[0].params if self.runs else PAPER)

    @classmethod
    def from_files(cls, paths: Iterable[str | Path], *, params: ModelParams = PAPER,
                   **conditions: float | None) -> Campaign:
        """Read and analyse every file (``conditions`` override every file's metadata)."""
        return cls([analyse_run(p, params=params, **conditions) for p in paths], params)

    def __len__(self) -> int:
        return len(self.runs)

    def groups(self) -> list[GroupResult]:
        """Repeat-averaged groups, sorted by χ, θ, h/d (module docstring for the rules)."""
        by_gate = bool(self.runs) and all(np.isfinite(r.gate_mm) for r in self.runs)
        buckets = [([self.runs[i] for i in idx], nominal)
                   for idx, nominal in _group_index(self.runs, by_gate)]
        scale = q_tilde_scale_kg_s(self.params)
        out = []
        for runs, nominal in buckets:
            good = [r for r in runs if r.steady and np.isfinite(r.Q_kg_s)]
            dropped = [r.run_id for r in runs if r not in good]
            if dropped:
                warn(NoPlateauWarning, f"runs {dropped} have no steady plateau and are left "
                     "out of their group", None)
            q = np.array([r.Q_kg_s for r in good])
            s = np.array([r.Q_std_kg_s for r in good])
            n = q.size
            if n:
                mean = float(q.mean())
                within = float(np.sqrt(np.sum(s**2)) / n)
                spread = float(q.std(ddof=1)) if n > 1 else math.nan
                sem = max(spread / math.sqrt(n), within) if n > 1 else within
            else:
                mean = sem = spread = math.nan
            src = good or runs
            theta = nominal["theta_deg"]
            h_mm = _nanmean(r.h_mm for r in src)
            der = derived_quantities(mean, h_mm * 1e-3, theta, self.params)
            out.append(GroupResult(
                theta_deg=theta, chi_per_cm2=nominal["chi_per_cm2"],
                h_over_d=_nanmean(r.h_over_d for r in src), h_mm=h_mm,
                gate_mm=_nanmean(r.gate_mm for r in src), n_repeats=int(n),
                n_runs=int(len(runs)),
                Q_kg_s=mean, Q_std_kg_s=sem, Q_spread_kg_s=spread, Q_tilde=mean / scale,
                Q_tilde_std=sem / scale, run_ids=tuple(r.run_id for r in good), **der))
        out.sort(key=lambda g: (g.chi_per_cm2, g.theta_deg, g.h_over_d))
        return out

    def table(self) -> CampaignTable:
        """The tidy table (columns :data:`TIDY_COLUMNS`), one row per group with at least
        one steady run: the table the fits read. Groups without any steady run are left out
        with a :class:`NoPlateauWarning` naming them (they stay in :meth:`groups` and in
        :meth:`run_table`)."""
        groups = self.groups()
        empty = [g for g in groups if g.n_repeats == 0]
        if empty:
            names = [f"(chi_per_cm2 = {g.chi_per_cm2:g}, theta_deg = {g.theta_deg:g}, "
                     f"gate_mm = {g.gate_mm:.4g})" for g in empty]
            warn(NoPlateauWarning, f"{len(empty)} condition(s) have no steady run and are left "
                 f"out of the tidy table: {', '.join(names)}", None)
            groups = [g for g in groups if g.n_repeats > 0]
        cols: dict[str, list[Any]] = {c: [] for c in TIDY_COLUMNS}
        for g in groups:
            d = g.to_dict()
            for c in TIDY_COLUMNS:
                cols[c].append(";".join(d[c]) if c == "run_ids" else d[c])
        return CampaignTable(cols)

    def run_table(self) -> CampaignTable:
        """One row per run (keys of :attr:`RunResult.KEYS` less ``warnings``)."""
        keys = [k for k in RunResult.KEYS if k not in ("warnings",)]
        cols: dict[str, list[Any]] = {k: [] for k in keys}
        for run in self.runs:
            d = run.to_dict()
            for k in keys:
                cols[k].append(float(d[k]) if k in ("steady", "n_spikes") else d[k])
        return CampaignTable(cols)

    def to_csv(self, path: str | Path, force: bool = False) -> Path:
        """Write the tidy table (:meth:`table`) as CSV; refuses to overwrite unless ``force``."""
        return self.table().to_csv(path, force=force)


def read_campaign_table(path: str | Path,
                        required: Sequence[str] = REQUIRED_COLUMNS) -> CampaignTable:
    """Read a campaign table (CSV, ``#`` comment lines allowed) and check its columns.

    Parameters
    ----------
    path : str or Path
        The file, e.g. written by :meth:`Campaign.to_csv` (one row per set of conditions)
        or a table of runs (one row per run, pass the columns you need as ``required``).
    required : sequence of str
        Columns that must be present (default the tidy-table columns the fits need).

    Raises
    ------
    DataFormatError
        Empty file, a missing column (with the closest name found), a row with the wrong
        number of fields, text in a numeric column — each naming the file and the line.
    """
    path = Path(path)
    src = str(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise DataFormatError(f"{src}: no such file") from None
    lines = [(i, ln) for i, ln in enumerate(text.splitlines(), 1)
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise DataFormatError(f"{src}: file is empty (no header line)")
    reader = csv.reader([ln for _, ln in lines])
    rows = list(reader)
    header = [h.strip() for h in rows[0]]
    missing = [c for c in required if c not in header]
    if missing:
        hints = []
        for c in missing:
            close = difflib.get_close_matches(c, header, n=1, cutoff=0.6)
            hints.append(f"{c!r}" + (f" (found {close[0]!r}: misspelt?)" if close else ""))
        raise DataFormatError(f"{src}:{lines[0][0]}: missing column(s) {', '.join(hints)}; "
                              f"header is {','.join(header)!r}")
    cols: dict[str, list[Any]] = {h: [] for h in header}
    for (lineno, _), row in zip(lines[1:], rows[1:], strict=True):
        if len(row) != len(header):
            raise DataFormatError(f"{src}:{lineno}: {len(row)} fields, expected {len(header)}")
        for h, cell in zip(header, row, strict=True):
            cell = cell.strip()
            if h in TEXT_COLUMNS:
                cols[h].append(cell)
                continue
            try:
                cols[h].append(float(cell) if cell else math.nan)
            except ValueError:
                raise DataFormatError(f"{src}:{lineno}: column {h!r} holds {cell!r}, which is "
                                      "not a number") from None
    return CampaignTable(cols)
