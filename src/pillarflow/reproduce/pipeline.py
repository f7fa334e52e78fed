"""Run the virtual campaign, then the user's pipeline on its records: process → fit.

Steps (each the public API a user of a real lab calls):

1. the virtual lab writes one scale record per flow run (:mod:`.virtual`), cached in
   ``DIR/runs/`` so a killed campaign resumes where it stopped;
2. stopping thicknesses are measured for every density (``stopping.csv``);
3. :class:`pillarflow.lab.Campaign` turns the records into the tidy table (``flow.csv``);
4. :func:`pillarflow.fitting.fit_hstop` on the stopping data (θ2, λ, θ1(χ), α);
5. :func:`pillarflow.fitting.fit_flow_sequence` with θ1, θ2 fixed from step 4
   (``angles=stop_fit``), without (C_d = 0) and with inertia; the uncertainty of θ1 and θ2
   is carried into the covariance and the bootstrap of I0, β, C_d by the fit itself — the
   same call as ``pillarflow fit flow flow.csv --stopping stopping.csv``;
6. :func:`pillarflow.fitting.fit_scaling` for Pouliquen's slope b.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ..errors import PillarflowWarning
from ..fitting import (
    FitResult,
    FlowData,
    StoppingData,
    StoppingFitResult,
    fit_flow_sequence,
    fit_hstop,
    fit_scaling,
)
from ..lab import Campaign, RunResult, analyse_run
from ..params import ModelParams
from . import cache
from .plan import FlowRun, Plan
from .virtual import VirtualLabSettings, run_flow, run_stop


@dataclass(frozen=True, slots=True)
class CampaignOutputs:
    """Everything the campaign and the fits produced."""

    plan: Plan
    record_paths: tuple[Path, ...]
    runs: tuple[RunResult, ...]
    flow_table_rows: tuple[dict[str, Any], ...]
    stop_rows: tuple[dict[str, Any], ...]
    flow_data: FlowData
    stop_data: StoppingData
    stop_fit: StoppingFitResult
    flow_fit_noninertial: FitResult
    flow_fit_inertial: FitResult
    scaling_fit: FitResult
    propagated_std: dict[str, dict[str, float]]
    n_simulated: int


def _say(progress: TextIO | None, text: str) -> None:
    if progress is not None:
        print(text, file=progress, flush=True)


class Ticker:
    """Progress of a stage on stderr: a line before it starts, then after the first item,
    every ~10 % and at the end, with the elapsed time and an estimate of what is left.

    The estimate leaves the first item out: it carries numba's compilation of the solver
    when the cache is cold (up to a minute, against seconds for a run), so the line after
    it gives no estimate, and later ones extrapolate the rate of items 2..n only.
    """

    def __init__(self, progress: TextIO | None, what: str, total: int,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.progress, self.what, self.total, self.done = progress, what, total, 0
        self.clock = clock
        self.t0 = clock()
        self.t_first: float | None = None

    def start(self, note: str = "") -> Ticker:
        if self.total:
            _say(self.progress, f"{self.what}: 0/{self.total} ...{note}")
        return self

    def tick(self) -> None:
        self.done += 1
        n, total = self.done, self.total
        el = self.clock() - self.t0
        if n == 1:
            self.t_first = el
        if n in (1, total) or n % max(1, total // 10) == 0:
            if n == total:
                eta = ""
            elif n == 1:
                eta = ", the first includes compiling; estimate after the next"
            else:
                rate = (el - (self.t_first or 0.0)) / (n - 1)
                eta = f", ~{rate * (total - n):.0f} s left"
            _say(self.progress, f"{self.what}: {n}/{total} ({el:.0f} s{eta})")


def _run_flow_job(args: tuple[FlowRun, ModelParams, Path, VirtualLabSettings]) -> Path:
    spec, truth, path, settings = args
    return cache.seal(run_flow(spec, truth, path, settings))


def _record_is_complete(path: Path) -> bool:
    """A cached record is reused only if its seal matches (see :mod:`.cache`)."""
    return cache.is_valid(path)


def simulate_flow_runs(plan: Plan, runs_dir: Path, *, jobs: int = 1,
                       settings: VirtualLabSettings | None = None,
                       progress: TextIO | None = sys.stderr) -> tuple[list[Path], int]:
    """Write the scale record of every flow run that is not cached yet."""
    settings = settings or VirtualLabSettings()
    runs_dir.mkdir(parents=True, exist_ok=True)
    paths = [runs_dir / f"{r.run_id}.csv" for r in plan.flow_runs]
    valid = cache.valid_records(paths)  # one warning for all damaged records
    todo = [(r, plan.truth, p, settings)
            for r, p, ok in zip(plan.flow_runs, paths, valid, strict=True) if not ok]
    if len(todo) < len(paths):
        _say(progress, f"reusing {len(paths) - len(todo)} cached scale records")
    ticker = Ticker(progress, "virtual lab: flow runs", len(todo)).start(
        " (the first run compiles the solver when numba's cache is cold: up to ~1 min)")
    tick = ticker.tick
    if jobs <= 1 or len(todo) <= 1:
        for job in todo:
            _run_flow_job(job)
            tick()
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = [pool.submit(_run_flow_job, job) for job in todo]
            for fut in as_completed(futures):
                fut.result()
                tick()
    return paths, len(todo)


def measure_stopping(plan: Plan, settings: VirtualLabSettings | None = None,
                     progress: TextIO | None = sys.stderr) -> list[dict[str, Any]]:
    """Stopping thickness of every stopping run (fast: no caching needed)."""
    settings = settings or VirtualLabSettings()
    ticker = Ticker(progress, "virtual lab: stopping measurements", len(plan.stop_runs)).start(
        " (the first compiles the stopping solver when numba's cache is cold)")
    rows = []
    for s in plan.stop_runs:
        rows.append(run_stop(s, plan.truth, settings))
        ticker.tick()
    return rows


def process_records(paths: Sequence[Path], params: ModelParams
                    ) -> tuple[list[RunResult], list[dict[str, Any]]]:
    """The lab pipeline on the scale records: runs and the tidy repeat-averaged table."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PillarflowWarning)
        runs = [analyse_run(p, params=params) for p in paths]
        campaign = Campaign(runs, params)
        table = campaign.table()
    return runs, _table_rows(table)


def _table_rows(table: Any) -> list[dict[str, Any]]:
    return [dict(r) for r in table.rows()]


_FIT_COLUMNS = ("chi_per_cm2", "theta_deg", "h_over_d", "Q_tilde")


def fittable_rows(rows: Sequence[dict[str, Any]]
                  ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """(kept, dropped): rows of the tidy table with finite χ, θ, h/d and Q̃ > 0, and the rest.

    A condition whose scale records show a plateau but whose thickness was not measured
    (the virtual lab reports no h when it judges the run not steady) cannot enter Q̃(h)
    fits; it is left out of ``flow.csv`` and of the fits alike, so that ``pillarflow fit
    flow flow.csv`` reads the table the report was fitted on.
    """
    kept, dropped = [], []
    for r in rows:
        vals = [r.get(k) for k in _FIT_COLUMNS]
        ok = all(v is not None and np.isfinite(float(v)) for v in vals) and float(
            r["Q_tilde"]) > 0
        (kept if ok else dropped).append(r)
    return kept, dropped


def flow_data_from_rows(rows: Sequence[dict[str, Any]]) -> FlowData:
    """Flow data for the fits: the rows of ``flow.csv`` with a steady Q̃, as the CLI reads it.

    ``Q_tilde_std`` is kept: the fits test the weights against the scatter and refuse
    them when they are inconsistent (the repeat errors describe the flux only, while the
    0.1 mm thickness reading scatters Q̃ ∝ h^{5/2} by several per cent), exactly as
    ``pillarflow fit flow flow.csv`` does on the same table.
    """
    keep = [r for r in rows if r.get("Q_tilde") is not None and np.isfinite(
        float(r["Q_tilde"])) and float(r["Q_tilde"]) > 0]
    cols = {k: np.array([float(r[k]) for r in keep])
            for k in ("chi_per_cm2", "theta_deg", "h_over_d", "Q_tilde")}
    std = [r.get("Q_tilde_std") for r in keep]
    if keep and all(v is not None and np.isfinite(float(v)) and float(v) > 0 for v in std):
        cols["Q_tilde_std"] = np.array([float(v) for v in std])
    return FlowData.from_columns(cols, source="virtual campaign flow table")


def stop_data_from_rows(rows: Sequence[dict[str, Any]]) -> StoppingData:
    cols = {k: np.array([float(r[k]) for r in rows])
            for k in ("chi_per_cm2", "theta_deg", "hstop_over_d")}
    return StoppingData.from_columns(cols, source="virtual campaign stopping table")


def analyse_campaign(plan: Plan, record_paths: Sequence[Path],
                     stop_rows: Sequence[dict[str, Any]], *, n_boot: int, n_draws: int,
                     n_simulated: int, progress: TextIO | None = sys.stderr
                     ) -> CampaignOutputs:
    """Process the records and run the paper's fits on the virtual data."""
    truth = plan.truth
    _say(progress, f"processing {len(record_paths)} scale records ...")
    runs, table_rows = process_records(record_paths, truth)
    _say(progress, f"processed {len(runs)} scale records into {len(table_rows)} conditions")
    table_rows, dropped = fittable_rows(table_rows)
    if dropped:
        _say(progress, f"warning: {len(dropped)} condition(s) without a measured thickness or "
             "flux left out of flow.csv and the fits: " + "; ".join(
                 str(r.get("run_ids", "?")) for r in dropped))
    flow = flow_data_from_rows(table_rows)
    stop = stop_data_from_rows(stop_rows)
    _say(progress, f"fitting the stopping curves ({n_boot} bootstrap resamples) ...")
    stop_fit = fit_hstop(stop, params=truth, n_boot=n_boot, seed=plan.seed)
    _say(progress, "fitted the stopping curves")
    fits: dict[bool, FitResult] = {}
    spread: dict[str, dict[str, float]] = {}  # kept empty: the fits propagate θ1, θ2
    _say(progress, f"fitting the flow rates, C_d = 0 then inertial ({n_boot} bootstrap "
         "resamples each) ...")
    for inertial in (False, True):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PillarflowWarning)
            fits[inertial] = fit_flow_sequence(flow, inertial=inertial, params=stop_fit.params,
                                               n_boot=n_boot, seed=plan.seed, angles=stop_fit)
    _say(progress, "fitted the flow rates (C_d = 0 and inertial); fitting Pouliquen's scaling "
         "...")
    scaling = fit_scaling(flow, params=stop_fit.params, densities=[0.0], n_boot=n_boot,
                          seed=plan.seed, stopping=stop_fit)
    return CampaignOutputs(plan, tuple(record_paths), tuple(runs), tuple(table_rows),
                           tuple(stop_rows), flow, stop, stop_fit, fits[False], fits[True],
                           scaling, spread, n_simulated)


def total_std(fit: FitResult, spread: dict[str, float], name: str) -> float:
    """Fit standard error and an extra spread in quadrature (the fits now carry the θ1/θ2
    term themselves, so ``spread`` is empty and this is the fit's σ)."""
    e = fit[name]
    return math.sqrt(e.std**2 + spread.get(name, 0.0) ** 2)


ProgressFn = Callable[[str], None]
