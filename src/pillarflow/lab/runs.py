"""One lab run: from a scale record to its steady flow rate and derived quantities.

:func:`analyse_run` (alias :func:`process_record`) chains the steps

1. spikes removed against a running median (:func:`~pillarflow.lab.derivative.despike`),
   dropouts (gaps in the time stamps) reported;
2. Q(t) by a Savitzky–Golay derivative (:func:`~pillarflow.lab.derivative.flow_rate`);
3. the steady window (:func:`~pillarflow.lab.plateau.detect_steady_window`);
4. ⟨Q⟩ and its standard error by a robust line through the raw samples of the window
   (:func:`~pillarflow.lab.plateau.fit_steady_flow_rate`); a run is steady only when ⟨Q⟩
   exceeds ``flux_sigma`` (5) standard errors and the plateau level exceeds 5 noise levels
   of Q(t), every noise floored at the round-off resolution (the flux rule of
   :mod:`~pillarflow.lab.plateau`): a flat or dead record is never steady;
5. Q̃, U, Fr, I_b with the run's θ, χ, h and the model parameters (:mod:`.derived`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .._validate import check_range, scalar
from ..errors import DataFormatError, ParameterError
from ..params import PAPER, PER_CM2, RANGES, ModelParams
from .derivative import FlowRateSeries, despike, flow_rate, median_step
from .derived import derived_quantities, q_tilde_scale_kg_s
from .plateau import (
    PlateauOptions,
    SteadyWindow,
    detect_steady_window,
    fit_steady_flow_rate,
    require_resolved_flux,
)
from .records import ScaleRecord, check_plausible_flow, read_scale_record
from .warnings import DataRepairWarning, MetadataWarning, NoPlateauWarning, warn

#: a step longer than this many median steps (and than GAP_MIN_S) is a dropout
GAP_FACTOR = 5.0
GAP_MIN_S = 0.2
#: fewest samples a record must have to be analysed at all
MIN_SAMPLES = 20

CONDITION_KEYS = ("theta_deg", "chi_per_cm2", "h_over_d", "h_mm", "gate_mm")


@dataclass(frozen=True, eq=False)
class RunSeries:
    """The time series behind a result (for figures): cleaned samples and Q(t)."""

    time_s: np.ndarray
    mass_kg: np.ndarray
    spikes: np.ndarray
    flow: FlowRateSeries
    window: SteadyWindow


@dataclass(frozen=True, eq=False)
class RunResult:
    """The steady flow rate of one run (all quantities SI unless the name says otherwise).

    ``Q_kg_s`` is the Huber-robust slope of M(t) over the window ``[t_start_s, t_end_s]``
    and ``Q_std_kg_s`` its standard error (correlation-aware). ``Q_tilde`` =
    ``Q_kg_s``/(ρ W g^½ d^{3/2}). ``U_m_s``, ``Fr``, ``I_b`` are NaN when h (or θ) is unknown.
    When ``steady`` is False, ``reason`` says why and the Q values are those of the
    steadiest stretch found (NaN when there is none).
    """

    file: str
    run_id: str
    theta_deg: float
    chi_per_cm2: float
    h_over_d: float
    h_mm: float
    gate_mm: float
    Q_kg_s: float
    Q_std_kg_s: float
    t_start_s: float
    t_end_s: float
    Q_tilde: float
    Q_tilde_std: float
    U_m_s: float
    Fr: float
    I_b: float
    steady: bool
    reason: str
    tare_kg: float
    n_spikes: int
    noise_kg: float
    warnings: tuple[str, ...]
    series: RunSeries | None = field(default=None, repr=False)
    params: ModelParams = field(default=PAPER, repr=False)

    #: keys of :meth:`to_dict` (the ``--json`` run record)
    KEYS = ("file", "run_id", "theta_deg", "chi_per_cm2", "h_over_d", "h_mm", "gate_mm",
            "Q_kg_s", "Q_std_kg_s", "t_start_s", "t_end_s", "Q_tilde", "Q_tilde_std",
            "U_m_s", "Fr", "I_b", "steady", "reason", "tare_kg", "n_spikes", "noise_kg",
            "warnings")

    def to_dict(self) -> dict[str, Any]:
        """Plain values (floats, bool, str, list) keyed by :attr:`KEYS`."""
        out = {k: getattr(self, k) for k in self.KEYS}
        out["warnings"] = list(self.warnings)
        out["steady"] = bool(self.steady)
        return out


def _num(key: str, value: Any, src: str) -> float:
    if value is None:
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        raise DataFormatError(f"{src}: metadata {key} = {value!r} is not a number") from None


def resolve_conditions(record: ScaleRecord, overrides: dict[str, float | None],
                       params: ModelParams, notes: list[str]) -> dict[str, float]:
    """θ, χ, h/d, h, H from the record's metadata unless given in ``overrides``.

    h/d and h_mm are converted into each other with the grain diameter of ``params``; when
    both are given and disagree by more than 2 %, h/d wins with a :class:`MetadataWarning`.
    """
    src = record.source
    meta = {k: _num(k, record.metadata.get(k), src) for k in CONDITION_KEYS}
    given = {k for k, v in overrides.items() if v is not None}
    for key, value in overrides.items():
        if value is None:
            continue
        value = float(check_range(key, scalar(key, value)))  # a finite real number
        old = meta.get(key, math.nan)
        if np.isfinite(old) and not math.isclose(old, value, rel_tol=1e-9, abs_tol=1e-12):
            warn(MetadataWarning, f"{src}: {key} = {value:g} given overrides the file's "
                 f"{key} = {old:g}", notes)
        meta[key] = float(value)
        if key == "h_over_d" and "h_mm" not in given:
            meta["h_mm"] = math.nan
        if key == "h_mm" and "h_over_d" not in given:
            meta["h_over_d"] = math.nan
    d_mm = params.grains.diameter_m * 1e3
    hd, hmm = meta["h_over_d"], meta["h_mm"]
    if np.isfinite(hd) and np.isfinite(hmm):
        if not math.isclose(hd * d_mm, hmm, rel_tol=0.02):
            warn(MetadataWarning, f"{src}: h_over_d = {hd:g} and h_mm = {hmm:g} disagree "
                 f"(d = {d_mm:g} mm gives h_mm = {hd * d_mm:.4g}); h_over_d used", notes)
        meta["h_mm"] = hd * d_mm
    elif np.isfinite(hmm):
        meta["h_over_d"] = hmm / d_mm
    elif np.isfinite(hd):
        meta["h_mm"] = hd * d_mm
    h_max_over_d = RANGES["h_m"][1] / params.grains.diameter_m  # a physical layer
    chi_max = 1.0 / (params.drag.pillar_diameter_m**2 * PER_CM2)  # pillars do not overlap
    for key, low, high in (("theta_deg", 0.0, 90.0), ("chi_per_cm2", 0.0, chi_max),
                           ("h_over_d", 0.0, h_max_over_d), ("h_mm", 0.0, 1e3 * RANGES["h_m"][1]),
                           ("gate_mm", 0.0, 1000.0)):
        v = meta[key]
        ok = low <= v < high if key == "chi_per_cm2" else low < v < high
        if np.isfinite(v) and not ok:
            raise ParameterError(f"{src}: {key} = {v!r} is out of range; valid range: "
                                 f"{low:g} {'<=' if key == 'chi_per_cm2' else '<'} {key} "
                                 f"< {high:g}")
    return meta


def _report_gaps(t: np.ndarray, src: str, notes: list[str]) -> None:
    dt = np.diff(t)
    step = float(np.median(dt))
    gaps = np.flatnonzero(dt > max(GAP_FACTOR * step, GAP_MIN_S))
    if gaps.size:
        longest = float(dt[gaps].max())
        where = float(t[gaps[np.argmax(dt[gaps])]])
        warn(DataRepairWarning, f"{src}: {gaps.size} dropout(s) in the time stamps, longest "
             f"{longest:.3g} s at t = {where:.4g} s; bridged by linear interpolation for Q(t)",
             notes)


def analyse_run(record: ScaleRecord | str | Path, *, theta_deg: float | None = None,
                chi_per_cm2: float | None = None, h_over_d: float | None = None,
                h_mm: float | None = None, gate_mm: float | None = None,
                params: ModelParams = PAPER,
                options: PlateauOptions | None = None) -> RunResult:
    """The steady flow rate of one run, with its window, uncertainty and derived numbers.

    Parameters
    ----------
    record : ScaleRecord or path
        The scale record (a path is read with :func:`read_scale_record`).
    theta_deg, chi_per_cm2, h_over_d, h_mm, gate_mm : float, optional
        Run conditions; each one given overrides the record's metadata. ``h_over_d`` and
        ``h_mm`` are one quantity: give at most one of them.
    params : ModelParams
        Grain, width and gravity values for Q̃, U, Fr and I_b (default the paper's lab).
    options : PlateauOptions, optional
        Smoothing and detection settings.

    Returns
    -------
    RunResult

    Raises
    ------
    ParameterError
        Both ``h_over_d`` and ``h_mm`` given.
    DataFormatError
        A record too short (in samples or in time) to hold a plateau, or a constant time
        column.

    Warns
    -----
    DataRepairWarning
        Spikes removed, dropouts bridged (and the reader's repairs).
    NoPlateauWarning
        No steady window (``steady`` is False in the result).
    """
    if not isinstance(record, ScaleRecord):
        record = read_scale_record(record)
    opt = options or PlateauOptions()
    if not isinstance(params, ModelParams):
        raise ParameterError(f"params must be a ModelParams, got {type(params).__name__}")
    if h_over_d is not None and h_mm is not None:
        raise ParameterError(
            f"h_over_d = {h_over_d!r} and h_mm = {h_mm!r} are both given; give one of them "
            "(h_mm = h_over_d × d)")
    src = record.source
    notes: list[str] = list(record.warnings)
    cond = resolve_conditions(
        record, {"theta_deg": theta_deg, "chi_per_cm2": chi_per_cm2, "h_over_d": h_over_d,
                 "h_mm": h_mm, "gate_mm": gate_mm}, params, notes)
    t, m = record.time_s, record.mass_kg
    if np.any(np.diff(t) <= 0):
        raise DataFormatError(f"{src}: time_s must be strictly increasing")
    need_s = opt.min_plateau_s + 2 * opt.smooth_s
    if t.size < MIN_SAMPLES or record.duration_s < need_s:
        raise DataFormatError(
            f"{src}: record too short for a plateau: {t.size} samples over "
            f"{record.duration_s:.3g} s; at least {MIN_SAMPLES} samples over "
            f"min_plateau_s + 2 smooth_s = {need_s:g} s are needed"
        )
    _report_gaps(t, src, notes)
    keep, noise = despike(t, m, width_s=max(0.3, 0.3 * opt.smooth_s),
                          threshold=opt.despike_threshold)
    n_spikes = int((~keep).sum())
    if n_spikes:
        warn(DataRepairWarning, f"{src}: {n_spikes} spike(s) removed (more than "
             f"{opt.despike_threshold:g} sigma from the running median; sigma = "
             f"{noise * 1e3:.3g} g)", notes)
    tc, mc = t[keep], m[keep]
    t0 = float(tc[0])  # work in time since the first sample: invariant to a clock offset
    flow = flow_rate(tc - t0, mc, smooth_s=opt.smooth_s, polyorder=opt.polyorder)
    window = detect_steady_window(flow, opt)
    nan = math.nan
    q = q_std = nan
    if np.isfinite(window.t_start_s):
        try:
            fit = fit_steady_flow_rate(tc - t0, mc, window.t_start_s, window.t_end_s,
                                       shrink=opt.shrink)
            q, q_std = fit.q_kg_s, fit.q_std_kg_s
            window = require_resolved_flux(window, fit, opt)  # the flux rule, second half
        except ParameterError:
            window = dataclasses.replace(
                window, steady=False,
                reason=window.reason or "no plateau: the window holds fewer than 4 samples")
    flow = dataclasses.replace(flow, time_s=flow.time_s + t0)
    window = dataclasses.replace(window, t_start_s=window.t_start_s + t0,
                                 t_end_s=window.t_end_s + t0)
    if not window.steady:
        warn(NoPlateauWarning, f"{src}: {window.reason}", notes)
    n_tare = max(3, int(0.5 / median_step(tc)))
    first = tc < (window.t_start_s if np.isfinite(window.t_start_s) else tc[-1])
    tare = float(np.median(mc[first][:n_tare])) if np.any(first) else float(mc[0])
    scale = q_tilde_scale_kg_s(params)
    derived = derived_quantities(q, cond["h_mm"] * 1e-3, cond["theta_deg"], params)
    check_plausible_flow(src, q, float(derived["Fr"]), cond["h_mm"] * 1e-3, cond["theta_deg"],
                         notes=notes)
    series = RunSeries(time_s=tc, mass_kg=mc, spikes=np.flatnonzero(~keep), flow=flow,
                       window=window)
    return RunResult(
        file=src, run_id=record.run_id, theta_deg=cond["theta_deg"],
        chi_per_cm2=cond["chi_per_cm2"], h_over_d=cond["h_over_d"], h_mm=cond["h_mm"],
        gate_mm=cond["gate_mm"], Q_kg_s=q, Q_std_kg_s=q_std,
        t_start_s=window.t_start_s, t_end_s=window.t_end_s,
        Q_tilde=q / scale, Q_tilde_std=q_std / scale, steady=bool(window.steady),
        reason=window.reason, tare_kg=tare, n_spikes=n_spikes, noise_kg=float(noise),
        warnings=tuple(notes), series=series, params=params, **derived,
    )


process_record = analyse_run
"""Alias of :func:`analyse_run`."""
