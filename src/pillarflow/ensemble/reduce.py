"""Streaming reductions of an ensemble: exceedance probabilities, moments, distributions.

Members are reduced one by one, in member-index order (the executor holds early arrivals
until their predecessors are in), so the result is bit-identical whatever the number of
workers, the order of completion, or a kill and resume. Memory is independent of N for
the fields:

* exceedance counts c(x) of ``field > threshold`` per cell (integers), giving the
  probability p̂ = c/n and its Monte-Carlo standard error

  .. math:: \\mathrm{se}(\\hat p) = \\sqrt{\\hat p\\,(1-\\hat p)/n}

  (binomial; exact for plain Monte Carlo, conservative for Latin hypercube);
* per-cell sums of v and v² (mean, standard deviation) and the maximum;
* scalars (runout, affected area, Q̃, ...) are kept as N numbers — a few kB per thousand
  members — so their quantiles are exact;
* per-cell quantiles of a field are exact too, computed after the run from the member
  cache on disk in tiles of rows whose size keeps N × tile within a fixed memory budget
  (:func:`field_quantiles`), not in RAM for all members at once.

Convergence: every ``history_every`` members the expected exceedance area
Σ p̂ ΔA, the largest change of p̂ since the previous record and the largest standard error
are recorded, to show that the maps have stopped moving.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .cache import MemberCache, MemberRecord

QUANTILES = (0.05, 0.50, 0.95)


def scalar_summary(values: np.ndarray | list[float]) -> dict[str, Any]:
    """n, mean, std, standard error of the mean and the p05/p50/p95 quantiles (finite values;
    quantiles by linear interpolation between order statistics, NumPy's default)."""
    v = np.asarray(values, dtype=float)
    fin = v[np.isfinite(v)]
    n = int(fin.size)
    out: dict[str, Any] = {"n": n, "n_nonfinite": int(v.size - n)}
    if n == 0:
        out.update({k: None for k in ("mean", "std", "se_mean", "min", "max", "p05", "p50",
                                      "p95")})
        return out
    std = float(np.std(fin, ddof=1)) if n > 1 else 0.0
    q = np.quantile(fin, QUANTILES)
    out.update({"mean": float(fin.mean()), "std": std, "se_mean": std / math.sqrt(n),
                "min": float(fin.min()), "max": float(fin.max()),
                "p05": float(q[0]), "p50": float(q[1]), "p95": float(q[2])})
    return out


@dataclass
class FieldAccumulator:
    """Per-cell running sums of one field and its exceedance counts."""

    shape: tuple[int, int]
    thresholds: tuple[tuple[str, float], ...]
    n: int = 0
    counts: dict[str, np.ndarray] = field(default_factory=dict)
    total: np.ndarray | None = None
    total_sq: np.ndarray | None = None
    peak: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.counts = {lab: np.zeros(self.shape, np.int64) for lab, _ in self.thresholds}
        self.total = np.zeros(self.shape)
        self.total_sq = np.zeros(self.shape)
        self.peak = np.full(self.shape, -np.inf)

    def add(self, arr: np.ndarray) -> dict[str, int]:
        """Add one member's field; returns its number of exceeding cells per threshold."""
        a = np.asarray(arr, dtype=np.float64)
        if a.shape != self.shape:
            from ..errors import DataFormatError

            raise DataFormatError(f"a member's field has shape {a.shape}, expected "
                                  f"{self.shape}")
        a = np.where(np.isfinite(a), a, 0.0)
        cells = {}
        for lab, thr in self.thresholds:
            hit = a > thr
            self.counts[lab] += hit
            cells[lab] = int(hit.sum())
        self.total += a
        self.total_sq += a * a
        np.maximum(self.peak, a, out=self.peak)
        self.n += 1
        return cells

    def probability(self, label: str) -> np.ndarray:
        return self.counts[label] / max(self.n, 1)

    def standard_error(self, label: str) -> np.ndarray:
        p = self.probability(label)
        return np.sqrt(p * (1 - p) / max(self.n, 1))

    def mean(self) -> np.ndarray:
        return self.total / max(self.n, 1)

    def std(self) -> np.ndarray:
        if self.n < 2:
            return np.zeros(self.shape)
        var = (self.total_sq - self.total**2 / self.n) / (self.n - 1)
        return np.sqrt(np.maximum(var, 0.0))


class Reducer:
    """Reduce member records, in index order, into maps and distributions.

    Parameters
    ----------
    scalar_names : tuple of str
        The scenario's scalar outputs.
    fields : dict
        Field name → tuple of (label, threshold) (its probability maps).
    shape : (ny, nx) or None
        Field shape.
    cell_area_m2 : float
        Area of one cell, for the affected areas ``area_<label>_m2``.
    history_every : int
        Members between convergence records.
    """

    def __init__(self, scalar_names: tuple[str, ...],
                 fields: dict[str, tuple[tuple[str, float], ...]],
                 shape: tuple[int, int] | None, cell_area_m2: float = 1.0,
                 history_every: int = 1) -> None:
        self.fields = {name: FieldAccumulator(shape, thr) for name, thr in fields.items()}
        self.cell_area_m2 = float(cell_area_m2)
        area_names = tuple(f"area_{lab}_m2" for thr in fields.values() for lab, _ in thr)
        self.scalar_names = tuple(scalar_names) + area_names
        self.values: dict[str, list[float]] = {k: [] for k in self.scalar_names}
        self.indices: list[int] = []
        self.failures: list[dict[str, Any]] = []
        self.history: list[dict[str, Any]] = []
        self.history_every = max(1, int(history_every))
        self._last_p: dict[str, np.ndarray] = {}
        self.next_index = 0

    @property
    def n_done(self) -> int:
        return len(self.indices)

    @property
    def n_failed(self) -> int:
        return len(self.failures)

    def add(self, rec: MemberRecord) -> None:
        """Reduce one member (the next index)."""
        if rec.index != self.next_index:
            from ..errors import PillarflowError

            raise PillarflowError(f"reducer got member {rec.index}, expected "
                                  f"{self.next_index} (members must come in order)")
        self.next_index += 1
        if not rec.ok:
            self.failures.append({"index": rec.index, "inputs": rec.inputs, "error": rec.error})
            return
        scal = dict(rec.scalars)
        for name, acc in self.fields.items():
            cells = acc.add(rec.fields[name])
            for lab, k in cells.items():
                scal[f"area_{lab}_m2"] = k * self.cell_area_m2
        for k in self.scalar_names:
            self.values[k].append(float(scal.get(k, math.nan)))
        self.indices.append(rec.index)
        if self.n_done % self.history_every == 0:
            self._record()

    def _record(self) -> None:
        row: dict[str, Any] = {"n": self.n_done}
        for acc in self.fields.values():
            for lab, _ in acc.thresholds:
                p = acc.probability(lab)
                prev = self._last_p.get(lab)
                row[f"expected_area_{lab}_m2"] = float(p.sum() * self.cell_area_m2)
                row[f"max_change_{lab}"] = (None if prev is None
                                            else float(np.max(np.abs(p - prev))))
                row[f"max_se_{lab}"] = float(np.max(acc.standard_error(lab)))
                self._last_p[lab] = p
        self.history.append(row)

    def finish(self) -> None:
        """Close the history with the final count."""
        if not self.history or self.history[-1]["n"] != self.n_done:
            if self.n_done:
                self._record()

    def scalar_summaries(self) -> dict[str, dict[str, Any]]:
        return {k: scalar_summary(v) for k, v in self.values.items()}

    def scalar_convergence(self, name: str, points: int = 40) -> list[dict[str, Any]]:
        """Running mean ± s.e. and quantiles of a scalar over the first n members."""
        v = np.asarray(self.values[name], dtype=float)
        if v.size == 0:
            return []
        ns = np.unique(np.linspace(1, v.size, min(points, v.size)).round().astype(int))
        return [{"n": int(n), **scalar_summary(v[:n])} for n in ns]


def field_quantiles(cache: MemberCache, name: str, n_chunks: int, shape: tuple[int, int],
                    quantiles: tuple[float, ...] = QUANTILES,
                    budget_bytes: int = 64 * 2**20) -> np.ndarray:
    """Exact per-cell quantiles of a field over the done members, from the cache in tiles.

    Returns an array of shape (len(quantiles), ny, nx); NaN where no member is done.
    Memory: at most ``budget_bytes`` of member values at a time (tiles of whole rows).
    """
    ny, nx = shape
    blocks = list(cache.field_blocks(name, n_chunks))
    n = int(sum(int(ok.sum()) for _, ok in blocks))
    out = np.full((len(quantiles), ny, nx), np.nan)
    if n == 0:
        return out
    rows = max(1, int(budget_bytes // max(1, n * nx * 8)))
    for y0 in range(0, ny, rows):
        y1 = min(ny, y0 + rows)
        tile = np.concatenate([np.asarray(arr[ok, y0:y1, :], dtype=np.float64)
                               for arr, ok in blocks if ok.any()], axis=0)
        tile = np.where(np.isfinite(tile), tile, 0.0)
        out[:, y0:y1, :] = np.quantile(tile, quantiles, axis=0)
    return out


__all__ = ["QUANTILES", "FieldAccumulator", "Reducer", "field_quantiles", "scalar_summary"]
