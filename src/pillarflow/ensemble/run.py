"""The ensemble as one call: inputs → members on dask → maps, distributions, report.

:func:`run_ensemble` checks everything before any member runs (names, N, the output
directory), draws the members' inputs from the seed, runs them (:mod:`.execute`) with the
cache of the output directory (:mod:`.cache`), then writes the maps and tables
(:mod:`.outputs`) and the HTML report (:mod:`.report`). Running the same call again after a
kill resumes from the cache; after a finished run it rewrites the same files from the cache.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from .._jsonio import to_plain, write_json
from .cache import MemberCache
from .distributions import (
    Component,
    InputSpace,
    Posterior,
    Sampling,
    build_space,
    check_choice_types,
)
from .execute import EnsembleRun, execute, open_backend
from .members import Scenario, check_names, make_scenario
from .reduce import QUANTILES, field_quantiles

PRIMARY_SCALARS = {"steady": ("Q_tilde",), "lab": ("Q_tilde", "runout_m"),
                   "terrain": ("runout_m",)}
"""Scalars whose quantiles are top-level keys of the JSON summary, by scenario."""


@dataclass
class EnsembleResult:
    """Summary of a finished ensemble (``to_dict`` is the ``--json`` document)."""

    scenario: str
    members: int
    members_done: int
    members_failed: int
    wall_s: float
    workers: int
    seed: int
    sampling: str
    chunk_size: int
    scalars: dict[str, dict[str, Any]]
    outputs: dict[str, str] = field(default_factory=dict)
    failures: list[dict[str, Any]] = field(default_factory=list)
    history: list[dict[str, Any]] = field(default_factory=list)
    probability: dict[str, np.ndarray] = field(default_factory=dict)
    standard_error: dict[str, np.ndarray] = field(default_factory=dict)
    values: dict[str, list[float]] = field(default_factory=dict)
    sensitivity: dict[str, Any] | None = None
    run: EnsembleRun | None = None

    def to_dict(self) -> dict[str, Any]:
        doc: dict[str, Any] = {
            "scenario": self.scenario, "members": self.members,
            "members_done": self.members_done, "members_failed": self.members_failed,
            "wall_s": self.wall_s, "workers": self.workers, "seed": self.seed,
            "sampling": self.sampling, "chunk_size": self.chunk_size,
        }
        for k in PRIMARY_SCALARS.get(self.scenario, ()):
            if k in self.scalars:
                doc[k] = {q: self.scalars[k][q] for q in ("p05", "p50", "p95", "mean",
                                                          "se_mean")}
        for name, path in self.outputs.items():
            if name.startswith("probability_") and name.endswith((".tif", ".asc")) \
                    and "_se." not in name:
                doc[name.replace(".", "_")] = path
                stem, ext = name.rsplit(".", 1)
                doc.setdefault(stem, {})[ext] = path
        doc["scalars"] = self.scalars
        doc["outputs"] = self.outputs
        doc["failures"] = [{**f, "error": (f["error"] or "").split("\n")[0][:200]}
                           for f in self.failures[:20]]
        if self.sensitivity is not None:
            doc["sensitivity"] = self.sensitivity
        return to_plain(doc)


def ensemble_spec(scenario: Scenario, space: InputSpace, members: int, seed: int,
                  sampling: Sampling, chunk_size: int, design: str) -> dict[str, Any]:
    """What makes two ensembles the same (the cache's key): not the workers."""
    return {"version": 1, "scenario": scenario.describe(), "inputs": space.describe(),
            "members": members, "seed": int(seed), "sampling": sampling.value,
            "chunk_size": chunk_size, "design": design}


def run_ensemble(
    scenario: Scenario | str,
    *,
    members: int,
    seed: int,
    out: str | Path | None = None,
    vary: Sequence[str | Component] = (),
    posterior: Posterior | None = None,
    case: str | Path | None = None,
    sampling: Sampling | str = Sampling.RANDOM,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    processes: bool = True,
    chunk_size: int | None = None,
    sensitivity: bool = False,
    force: bool = False,
    report: bool = True,
    progress: TextIO | None = sys.stderr,
    on_progress: Callable[[int, int, int], None] | None = None,
    connect_timeout_s: float = 5.0,
    retry_failed: bool = False,
) -> EnsembleResult:
    """Run an ensemble of ``members`` members of ``scenario`` and reduce it.

    Parameters
    ----------
    scenario : Scenario or {"steady", "lab", "terrain"}
        What one member runs (:mod:`.members`); a name is built with ``case``.
    members : int
        N ≥ 1. With ``sensitivity`` it is the number of base samples and the ensemble has
        N (k + 2) members for k inputs (Saltelli's design, :mod:`.sensitivity`).
    seed : int
        Seed of the inputs: same seed → same members → identical maps.
    out : path, optional
        The ensemble's directory: cache, maps, tables, report. None: in memory only.
    vary, posterior : inputs
        ``NAME=LO:HI`` / ``NAME=a,b,c`` texts or components, and a fit's posterior.
    sampling : {"random", "lhs", "sobol"}
        How the inputs are drawn (:mod:`.distributions`).
    workers, scheduler, client, processes
        Where members run (:func:`.execute.open_backend`); ``workers=0`` serially.
    chunk_size : int, optional
        Members per task (default from the scenario's cost).
    force : bool
        Discard the cache of another ensemble in ``out``.
    on_progress : callable, optional
        ``f(done, failed, total)`` after each chunk; raising stops the run (cache kept).
    retry_failed : bool
        Run cached failed members again (default: a failure is kept as recorded).
    """
    t0 = time.perf_counter()
    scen = make_scenario(scenario, case) if isinstance(scenario, str) else scenario
    if posterior is not None:  # the fit's fixed values go with it, where the scenario has them
        posterior = posterior.keep_fixed(scen.parameters)
    space = build_space(vary, posterior)
    check_names(scen, space.names)
    method = Sampling.parse(sampling)
    check_choice_types(space, scen.parameters)
    check_size(scen, space, members, sensitivity=sensitivity, workers=workers)
    design = "saltelli" if sensitivity else "plain"
    if sensitivity:
        from .sensitivity import saltelli_sample

        sample, layout = saltelli_sample(space, members, seed)
    else:
        sample, layout = space.sample(members, seed, method), None
    from .execute import chunk_size_for

    if chunk_size is not None and (int(chunk_size) != chunk_size or chunk_size < 1):
        from ..errors import ParameterError

        raise ParameterError(f"chunk_size = {chunk_size!r} is out of range; valid range: "
                             "chunk_size >= 1 (members per task)")
    size = int(chunk_size) if chunk_size else chunk_size_for(scen, sample.n)
    spec = ensemble_spec(scen, space, sample.n, seed, Sampling.SOBOL if sensitivity else method,
                         size, design)
    if out is not None:
        MemberCache.precheck(out, spec, force=force)
    backend = open_backend(workers=workers, scheduler=scheduler, client=client,
                           processes=processes, connect_timeout_s=connect_timeout_s)
    try:
        cache = MemberCache(out, spec, force=force) if out is not None else None
    except BaseException:
        backend.close()
        raise
    try:
        try:
            run = execute(scen, sample, cache=cache, backend=backend, chunk_size=size,
                          progress=progress, on_progress=on_progress,
                          retry_failed=retry_failed)
        finally:
            backend.close()
        result = _result(scen, run, method if not sensitivity else Sampling.SOBOL, seed)
        if layout is not None:
            from .sensitivity import ensemble_indices

            result.sensitivity = ensemble_indices(run, layout, space, seed)
        result.wall_s = time.perf_counter() - t0
        if out is not None:
            _write(Path(out), scen, space, run, result, report)
            result.wall_s = time.perf_counter() - t0
            write_json(Path(out) / "summary.json", result.to_dict())
    finally:
        if cache is not None:
            cache.close()
    return result


BYTES_PER_MEMBER = 600.0
"""Memory of one member [bytes], an estimate (not measured): its uniform and input rows
(Python floats in the chunks, NumPy rows in the sample), its reduced scalars and its row
of ``members.csv``."""

MAX_ENSEMBLE_S = 86_400.0
"""Longest ensemble run accepted [s]: one day at the scenario's estimated member cost."""


def check_size(scen: Scenario, space: Any, members: Any, *, sensitivity: bool,
               workers: int | None) -> int:
    """Refuse an ensemble whose members would not fit in memory or not finish in a day.

    The count is N, or N (k + 2) with Saltelli's design of k inputs; memory
    :data:`BYTES_PER_MEMBER` + 16 B per input per member; time the scenario's
    ``member_cost_s`` per member over the workers (one per core by default).

    Raises
    ------
    RequestTooLargeError
        With the estimate.
    """
    from .._validate import check_memory, check_work
    from .distributions import check_members
    from .execute import available_cores

    n = check_members(members)
    total = n * (space.dim + 2) if sensitivity else n
    per = BYTES_PER_MEMBER + 16.0 * max(1, len(space.names))
    check_memory(f"an ensemble of {total:.3g} members", total * per,
                 hint="give fewer --members")
    n_workers = max(1, workers if workers else available_cores())
    cost = float(getattr(scen, "member_cost_s", 1.0))
    check_work(f"an ensemble of {total:.3g} members at ~{cost:.2g} s each on {n_workers} "
               "workers", total * cost / n_workers, MAX_ENSEMBLE_S, "s",
               hint="give fewer --members (or more workers)")
    return total


def _result(scen: Scenario, run: EnsembleRun, method: Sampling, seed: int) -> EnsembleResult:
    red = run.reducer
    prob, se = {}, {}
    for acc in red.fields.values():
        for lab, _ in acc.thresholds:
            prob[lab] = acc.probability(lab)
            se[lab] = acc.standard_error(lab)
    return EnsembleResult(
        scenario=scen.name, members=run.sample.n, members_done=red.n_done,
        members_failed=red.n_failed, wall_s=run.wall_s, workers=run.workers, seed=int(seed),
        sampling=method.value, chunk_size=run.chunk_size, scalars=red.scalar_summaries(),
        failures=red.failures, history=red.history, probability=prob, standard_error=se,
        values={k: list(v) for k, v in red.values.items()}, run=run)


def _write(out: Path, scen: Scenario, space: InputSpace, run: EnsembleRun,
           result: EnsembleResult, report: bool) -> None:
    from . import outputs as o

    red = run.reducer
    files: dict[str, str] = {}
    grid = scen.grid
    if red.fields and grid is not None and red.n_done:
        maps: dict[str, tuple[np.ndarray, dict[str, str]]] = {}
        for fname, acc in red.fields.items():
            for lab, thr in acc.thresholds:
                p, s = acc.probability(lab), acc.standard_error(lab)
                for suffix in (".tif", ".asc"):
                    path = o.write_raster(out / f"probability_{lab}{suffix}", p, grid,
                                          description=f"P({fname} > {thr:g})", units="1")
                    if path.exists():
                        files[path.name] = str(path)
                path = o.write_raster(out / f"probability_{lab}_se.tif", s, grid,
                                      description="Monte-Carlo standard error of "
                                      f"P({fname} > {thr:g})", units="1")
                files[path.name] = str(path)
                maps[f"probability_{lab}"] = (p, {"long_name": f"P({fname} > {thr:g})",
                                                  "units": "1", "threshold": f"{thr:g}"})
                maps[f"se_{lab}"] = (s, {"long_name": "Monte-Carlo standard error of "
                                         f"probability_{lab}", "units": "1"})
            unit = fname.rsplit("_", 1)[-1] if "_" in fname else ""
            maps[f"{fname}_mean"] = (acc.mean(), {"units": unit})
            maps[f"{fname}_std"] = (acc.std(), {"units": unit})
            maps[f"{fname}_max"] = (acc.peak, {"units": unit})
            if run.cache is not None:
                qs = field_quantiles(run.cache, fname, run.n_chunks, acc.shape)
                for q, arr in zip(QUANTILES, qs, strict=True):
                    maps[f"{fname}_p{round(q * 100):02d}"] = (arr, {"units": unit,
                                                                   "method": "exact"})
        path = o.write_maps_netcdf(out / "ensemble_maps.nc", maps, grid,
                                   {"members_done": red.n_done, "members": run.sample.n,
                                    "scenario": scen.name})
        files[path.name] = str(path)
        path = o.probability_figure(out / "probability_maps.png",
                                    {lab: acc.probability(lab) for acc in red.fields.values()
                                     for lab, _ in acc.thresholds}, grid,
                                    background=(scen.map_background()
                                                if hasattr(scen, "map_background") else None))
        files[path.name] = str(path)
    for k, v in red.values.items():
        if np.isfinite(np.asarray(v, float)).any():
            path = o.write_cdf_csv(out / f"{k}_cdf.csv", k, v)
            files[path.name] = str(path)
    fig = o.distributions_figure(out / "distributions.png",
                                 {k: red.values[k] for k in red.scalar_names
                                  if k != "arrested"})
    if fig is not None:
        files[fig.name] = str(fig)
    rows = []
    if run.cache is not None:
        for c in range(run.n_chunks):
            rows += json.loads((run.cache.chunk_dir(c) / "records.json").read_text())
    path = o.write_members_csv(out / "members.csv", rows, list(space.names) or
                               sorted({k for r in rows for k in r["inputs"]}),
                               list(scen.scalar_names))
    files[path.name] = str(path)
    path = write_json(out / "failures.json", result.failures)
    files[Path(path).name] = str(path)
    result.outputs = files
    if report:
        from .report import write_report

        path = write_report(out / "report.html", scen, space, result)
        files[path.name] = str(path)
    result.outputs = files


__all__ = ["EnsembleResult", "run_ensemble"]
