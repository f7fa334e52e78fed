"""The steady window of a run and the steady flow rate ⟨Q⟩ over it.

Paper Sec. II.B (Fig. 3a): after the start-up transient the flow rate Q = dM/dt holds a
plateau for most of the discharge, then vanishes when the reservoir is empty; ⟨Q⟩ is the
plateau value.

Detection (:func:`detect_steady_window`) works on the Savitzky–Golay Q(t) of
:mod:`~pillarflow.lab.derivative`: starting from the median of the high values of Q, it keeps
the longest stretch where

.. math:: |Q(t) - Q_{ref}| \\le \\max(\\epsilon\\,Q_{ref},\\; n_\\sigma\\,\\sigma_Q),

re-estimates Q_ref (median) and σ_Q (robust spread) on that stretch and repeats until the
stretch is stable; the window is that stretch less a quarter of a smoothing window at each
end (so that less of a smooth transient leaks into the fit).

Estimation (:func:`fit_steady_flow_rate`): a Huber-robust straight line M = M0 + ⟨Q⟩ t
through the raw samples of the window. Its standard error accounts for the autocorrelation
of the residuals (scale dynamics, flow fluctuations): their long-run variance is estimated
with AR(p) pre-whitening (order by AIC) and a Bartlett (Newey–West) kernel with Andrews'
(1991) plug-in bandwidth (Andrews & Monahan 1992). Flow-rate fluctuations make M(t) a random
walk about the line, whose slope error no short-memory estimate captures: when the variogram
of the residuals grows by more than half between the lags T/40 and T/10, its growth rate
gives the random-walk intensity and its exact contribution is added. A systematic term is
added when shrinking the window by 10 % at each end moves ⟨Q⟩ by more than twice what the
statistics allow (a transient leaking into the window).

**The flux rule.** A plateau needs a flux distinguishable from zero at its own noise: a run
is steady only when both

* the plateau level of the smoothed Q(t) exceeds ``flux_sigma`` (5) times the noise σ_Q of
  Q(t), and
* the fitted ⟨Q⟩ exceeds ``flux_sigma`` times its own standard error
  (:func:`require_resolved_flux`).

Every noise level has a floor, the round-off resolution of the record
(:func:`~pillarflow.lab.derivative.mass_resolution_kg`, 10⁻¹² of the largest mass, at least
10⁻¹² kg, carried through the derivative filter or the line fit), so no decision compares a
noise with zero: a constant (dead) scale record, whose Q(t) is ±10⁻¹⁸ kg/s of round-off,
is "no flow", never a steady zero flux.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import check_range, scalar
from ..errors import ParameterError
from .derivative import FlowRateSeries, mass_resolution_kg, robust_sigma


@dataclass(frozen=True)
class PlateauOptions:
    """Settings of the steady-window detection and fit.

    Attributes
    ----------
    smooth_s : float
        Savitzky–Golay window of Q(t) [s] (default 1 s).
    polyorder : int
        Savitzky–Golay polynomial order (default 2).
    rel_tol : float
        Relative half-width ε of the plateau band (default 0.02).
    n_sigma : float
        Band half-width in units of the spread σ_Q of Q(t) on the plateau (default 3).
    min_plateau_s : float
        Shortest steady window [s] (default 3 s); shorter means ``steady = False``.
    max_drift : float
        Largest relative change of Q across the window for a steady run (default 0.05).
    shrink : float
        Fraction of the window removed at each end for the window-sensitivity test (0.1).
    despike_threshold : float
        Spike threshold in robust standard deviations of M about its running median (8).
    flux_sigma : float
        The flux rule (module docstring): a steady flux exceeds this many noise levels of
        Q(t) and this many standard errors of ⟨Q⟩ (default 5).
    """

    smooth_s: float = 1.0
    polyorder: int = 2
    rel_tol: float = 0.02
    n_sigma: float = 3.0
    min_plateau_s: float = 3.0
    max_drift: float = 0.05
    shrink: float = 0.1
    despike_threshold: float = 8.0
    flux_sigma: float = 5.0

    def __post_init__(self) -> None:
        for name, low in (("smooth_s", 0.0), ("rel_tol", 0.0), ("n_sigma", 0.0),
                          ("min_plateau_s", 0.0), ("max_drift", 0.0),
                          ("despike_threshold", 0.0), ("flux_sigma", 0.0)):
            check_range(name, scalar(name, getattr(self, name)), low)  # real, finite, > low
        if not 0.0 <= scalar("shrink", self.shrink) < 0.5:
            raise ParameterError(
                f"shrink = {self.shrink!r} is out of range; valid range: 0 <= shrink < 0.5"
            )


@dataclass(frozen=True)
class SteadyWindow:
    """The detected plateau of Q(t).

    Attributes
    ----------
    t_start_s, t_end_s : float
        The window used for ⟨Q⟩ [s] (NaN when nothing was found).
    q_ref_kg_s : float
        Median of the smoothed Q(t) over the window [kg/s].
    sigma_q_kg_s : float
        Robust spread of the smoothed Q(t) over the window [kg/s].
    drift : float
        Relative change of Q across the window (linear trend × duration / Q_ref).
    steady : bool
        True when the window is long enough, the flow is present and does not drift.
    reason : str
        Why ``steady`` is False ("" otherwise).
    """

    t_start_s: float
    t_end_s: float
    q_ref_kg_s: float
    sigma_q_kg_s: float
    drift: float
    steady: bool
    reason: str = ""

    @property
    def duration_s(self) -> float:
        return float(self.t_end_s - self.t_start_s)


def _segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive index ranges of the True runs of ``mask``."""
    if not np.any(mask):
        return []
    padded = np.concatenate(([False], mask, [False])).astype(np.int8)
    edges = np.flatnonzero(np.diff(padded))
    return [(int(a), int(b) - 1) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _merge(segs: list[tuple[int, int]], max_gap: int) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for a, b in segs:
        if out and a - out[-1][1] - 1 <= max_gap:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def q_noise_sigma(q: np.ndarray, lag: int) -> float:
    """Robust σ of the noise of a smoothed Q(t), blind to its trends.

    Second differences at a lag of one smoothing window, Q(t+L) − 2 Q(t) + Q(t−L), cancel
    any locally linear trend (a start-up ramp, a draining reservoir); for noise uncorrelated
    beyond L their variance is 6 σ². The spread of the values of Q itself is not a noise
    level: on a ramp it is the ramp's extent, and a band built on it swallows the ramp.
    """
    lag = max(int(lag), 1)
    if q.size <= 2 * lag + 2:
        return robust_sigma(q)
    d2 = q[2 * lag:] - 2 * q[lag:-lag] + q[:-2 * lag]
    return robust_sigma(d2) / np.sqrt(6.0)


def detect_steady_window(series: FlowRateSeries,
                         options: PlateauOptions | None = None) -> SteadyWindow:
    """Find the steady window of Q(t) (see the module docstring for the method).

    Parameters
    ----------
    series : FlowRateSeries
        Q(t) from :func:`~pillarflow.lab.derivative.flow_rate`.
    options : PlateauOptions, optional
        Detection settings.

    Returns
    -------
    SteadyWindow
        With ``steady = False`` and a ``reason`` when there is no plateau.
    """
    opt = options or PlateauOptions()
    z = opt.flux_sigma
    t, q = series.time_s, series.q_kg_s
    nan = float("nan")
    q_hi = float(np.percentile(q, 95))
    # the noise of Q(t), never below the round-off resolution of Q (module docstring)
    q_res = series.resolution_kg_s()
    noise = max(q_noise_sigma(q, series.window), q_res)
    moved = float(series.mass_kg[-1] - series.mass_kg[0])
    q_peak = float(np.max(q))
    # a flow shows in Q(t) above its noise, or (a short pulse) in the mass it moved
    if not (q_hi > z * noise or moved > z * noise * series.window * series.dt_s):
        if not (q_hi > q_res or moved > mass_resolution_kg(series.mass_kg)):
            return SteadyWindow(nan, nan, nan, noise, nan, False,
                                "no flow: M(t) never rises (constant within the round-off "
                                f"resolution; Q(t) within {q_res:.3g} kg/s of zero)")
        return SteadyWindow(nan, nan, nan, noise, nan, False,
                            f"no flow: Q(t) stays within noise (95th percentile {q_hi:.3g} "
                            f"kg/s, sigma_Q = {noise:.3g} kg/s, {moved:.3g} kg moved)")
    high = q > 0.5 * q_hi
    ref = float(np.median(q[high]))
    sigma = robust_sigma(q[high] - ref)
    half = series.window // 2
    seg = (0, 0)
    for _ in range(8):
        band = max(opt.rel_tol * ref, opt.n_sigma * sigma)
        segs = _merge(_segments(np.abs(q - ref) <= band), max_gap=series.window)
        if not segs:
            break
        new = max(segs, key=lambda s: t[s[1]] - t[s[0]])
        if new == seg:
            break
        seg = new
        part = q[seg[0]:seg[1] + 1]
        ref = float(np.median(part))
        sigma = robust_sigma(part)
    a, b = seg
    # step a quarter smoothing window inside the band stretch (less of a smooth transient
    # leaks into the fit), unless the stretch starts / ends with the record
    trim = half // 2
    i0 = a + trim if a > 0 else a
    i1 = b - trim if b < q.size - 1 else b
    if i1 <= i0:
        return SteadyWindow(nan, nan, ref, sigma, nan, False,
                            f"no plateau: Q(t) never holds a steady value (peak "
                            f"{q_peak:.3g} kg/s, {moved:.3g} kg moved)")
    t0, t1 = float(t[i0]), float(t[i1])
    part = q[i0:i1 + 1]
    ref = float(np.median(part))
    sigma = robust_sigma(part)
    slope = np.polyfit(t[i0:i1 + 1] - t0, part, 1)[0] if i1 - i0 >= 2 else 0.0
    # the drift is relative to a level above noise only (no division by a round-off ref)
    drift = float(slope * (t1 - t0) / ref) if ref > z * noise else nan
    reason = ""
    if not ref > z * noise:
        reason = (f"no plateau: the flow (peak {q_peak:.3g} kg/s, {moved:.3g} kg moved) never "
                  f"holds a level above noise (steadiest stretch at {ref:.3g} kg/s, "
                  f"sigma_Q = {noise:.3g} kg/s; a plateau needs {z:g} sigma_Q)")
    elif t1 - t0 < opt.min_plateau_s:
        reason = (f"no plateau: the steadiest stretch lasts {t1 - t0:.3g} s, less than "
                  f"min_plateau_s = {opt.min_plateau_s:g} s (peak {q_peak:.3g} kg/s, "
                  f"{moved:.3g} kg moved)")
    elif abs(drift) > opt.max_drift:
        reason = (f"no plateau: Q drifts by {100 * drift:+.1f} % across the window "
                  f"(max_drift = {100 * opt.max_drift:g} %; peak {q_peak:.3g} kg/s, "
                  f"{moved:.3g} kg moved)")
    return SteadyWindow(t0, t1, ref, sigma, drift, reason == "", reason)


# -------------------------------------------------------------------------------- the fit


def _ar1(u: np.ndarray) -> float:
    den = float(np.dot(u[:-1], u[:-1]))
    return float(np.dot(u[1:], u[:-1]) / den) if den > 0 else 0.0


def _levinson(acov: np.ndarray, order: int) -> tuple[list[np.ndarray], np.ndarray]:
    """Yule–Walker AR coefficients of every order 0..order, and the innovation variances."""
    phis: list[np.ndarray] = [np.zeros(0)]
    sig = np.empty(order + 1)
    sig[0] = acov[0]
    phi = np.zeros(0)
    for p in range(1, order + 1):
        k = (acov[p] - np.dot(phi, acov[p - 1:0:-1])) / sig[p - 1] if sig[p - 1] > 0 else 0.0
        phi = np.concatenate((phi - k * phi[::-1], [k]))
        sig[p] = sig[p - 1] * (1 - k * k)
        phis.append(phi)
    return phis, sig


def long_run_variance(u: np.ndarray, max_order: int = 50) -> float:
    """Long-run variance Σ_k γ(k) of a stationary series (per sample).

    An autoregression AR(p) is fitted by Yule–Walker (Levinson–Durbin), p ≤ ``max_order``
    chosen by AIC; its residuals are summed with a Bartlett (Newey–West) kernel of Andrews'
    (1991) plug-in bandwidth and re-coloured by 1/(1 − Σφ)² (pre-whitened HAC, Andrews &
    Monahan 1992). For white noise it returns the variance; for an AR(1) series of
    coefficient ρ, σ²(1+ρ)/(1−ρ).
    """
    u = np.asarray(u, dtype=float)
    u = u - u.mean()
    n = u.size
    if n < 8:
        return float(np.dot(u, u) / max(n - 1, 1))
    order = int(min(max_order, n // 10))
    acov = np.array([np.dot(u[k:], u[:n - k]) / n for k in range(order + 1)])
    if not acov[0] > 0:
        return 0.0
    phis, sig = _levinson(acov, order)
    aic = n * np.log(np.maximum(sig, 1e-300 * acov[0])) + 2 * np.arange(order + 1)
    p = int(np.argmin(aic))
    phi = phis[p]
    e = u[p:] - sum(phi[j] * u[p - j - 1:n - j - 1] for j in range(p)) if p else u
    m = e.size
    r_e = min(max(_ar1(e), -0.97), 0.97)
    alpha = 4 * r_e**2 / ((1 - r_e) ** 2 * (1 + r_e) ** 2)
    lag = int(min(np.ceil(1.1447 * (alpha * m) ** (1 / 3)), m // 4))
    lrv = float(np.dot(e, e) / m)
    for k in range(1, lag + 1):
        lrv += 2 * (1 - k / (lag + 1)) * float(np.dot(e[k:], e[:-k]) / m)
    lrv = max(lrv, 0.0)
    return lrv / max(1 - float(np.sum(phi)), 1e-3) ** 2


#: E[variogram of OLS-detrended Brownian motion at lag L] / (σ² L) ≈ 1 - c1 x - c2 x²,
#: x = L/T (Monte-Carlo fit, 400 paths of 2000 samples; good to 1e-3 for x <= 0.2)
_DETREND_C1, _DETREND_C2 = 0.415, 2.45


def random_walk_intensity(t: np.ndarray, r: np.ndarray, *, growth: float = 1.5) -> float:
    """Intensity σ² [unit²/s] of a random-walk component of the residuals ``r`` (0 if none).

    The variogram γ(L) = ⟨(r(t+L) − r(t))²⟩ of a stationary short-memory noise saturates;
    that of a random walk grows as σ² L. With L1 = T/40 and L2 = T/10 (corrected for the
    detrending), σ² = (γ(L2) − γ(L1))/(L2 − L1) when γ(L2) > ``growth`` γ(L1), else 0.
    """
    n = t.size
    span = float(t[-1] - t[0])
    step = float(np.median(np.diff(t)))
    k1 = max(2, int(round(span / 40 / step)))
    k2 = max(4 * k1, int(round(span / 10 / step)))
    if k2 >= n // 4:
        return 0.0
    gam, lags = [], []
    for k in (k1, k2):
        lag = float(np.mean(t[k:] - t[:-k]))
        x = lag / span
        d = r[k:] - r[:-k]
        gam.append(float(np.mean(d * d)) / (1 - _DETREND_C1 * x - _DETREND_C2 * x * x))
        lags.append(lag)
    if not gam[1] > growth * gam[0]:
        return 0.0
    return (gam[1] - gam[0]) / (lags[1] - lags[0])


def _random_walk_slope_variance(t: np.ndarray, weights: np.ndarray, sigma2: float) -> float:
    """Var(Σ a_i B(t_i)) for a random walk of intensity σ²: σ² Σ_k A_k² Δt_k, A_k = Σ_{i≥k} a_i."""
    tail = np.cumsum(weights[::-1])[::-1][1:]
    return float(sigma2 * np.sum(tail**2 * np.diff(t)))


@dataclass(frozen=True)
class SlopeFit:
    """A robust straight line M = M0 + ⟨Q⟩ (t − t_mid) through a window of samples.

    Attributes
    ----------
    q_kg_s : float
        Slope ⟨Q⟩ [kg/s].
    q_std_kg_s : float
        Its standard error (correlation-aware, with the window-sensitivity term) [kg/s].
    q_std_stat_kg_s : float
        The statistical part alone [kg/s].
    q_shrunk_kg_s : float
        The slope over the window shrunk by ``shrink`` at each end [kg/s].
    intercept_kg : float
        M at the window's mid-time t_mid [kg].
    t_mid_s : float
        Mid-time of the window [s].
    n_samples : int
        Samples in the window.
    residual_sigma_kg : float
        Robust standard deviation of the residuals [kg].
    """

    q_kg_s: float
    q_std_kg_s: float
    q_std_stat_kg_s: float
    q_shrunk_kg_s: float
    intercept_kg: float
    t_mid_s: float
    n_samples: int
    residual_sigma_kg: float


def _huber_line(t: np.ndarray, m: np.ndarray, iterations: int = 20,
                k: float = 1.345, floor: float = 0.0) -> tuple[float, float, np.ndarray, float]:
    """Huber M-estimate of a line by iteratively re-weighted least squares.

    The residual scale is never taken below ``floor`` (the round-off resolution): on an
    exact line the residuals are round-off, and a clipping constant at that level would
    down-weight every sample at random.
    """
    w = np.ones_like(t)
    slope = icpt = 0.0
    c = np.inf
    for _ in range(iterations):
        tw = np.sum(w * t) / np.sum(w)
        x = t - tw
        slope_new = float(np.sum(w * x * m) / np.sum(w * x * x))
        icpt = float(np.sum(w * m) / np.sum(w) - slope_new * tw)
        r = m - icpt - slope_new * t
        s = max(robust_sigma(r), floor)
        c = k * s if s > 0 else np.inf
        w = np.minimum(1.0, c / np.maximum(np.abs(r), 1e-300))
        if abs(slope_new - slope) <= 1e-12 * max(abs(slope_new), 1e-300):
            slope = slope_new
            break
        slope = slope_new
    return slope, icpt, w, c


def _slope_variance(t: np.ndarray, psi: np.ndarray, inside: np.ndarray, lrv: float) -> float:
    x = t - t.mean()
    den = float(np.sum(x[inside] ** 2))
    return lrv * float(np.sum(x * x)) / den**2 if den > 0 else float("inf")


def fit_steady_flow_rate(time_s: np.ndarray, mass_kg: np.ndarray, t_start_s: float,
                         t_end_s: float, *, shrink: float = 0.1) -> SlopeFit:
    """⟨Q⟩ and its standard error from the raw samples of a window.

    Parameters
    ----------
    time_s, mass_kg : ndarray
        Increasing times [s] and masses [kg] (spikes removed).
    t_start_s, t_end_s : float
        The steady window [s].
    shrink : float
        Fraction of the window dropped at each end for the window-sensitivity term.

    Notes
    -----
    Huber M-estimator of the line; its variance (sandwich form)

    .. math:: \\mathrm{Var}\\,\\hat Q = \\frac{\\Omega\\sum_i x_i^2}{(\\sum_{|r_i|<c} x_i^2)^2},
              \\qquad x_i = t_i - \\bar t,

    with Ω the long-run variance of the clipped residuals ψ(r_i) (:func:`long_run_variance`),
    plus ΔQ² − Var ΔQ when ΔQ² > 4 Var ΔQ, where ΔQ is the change of the slope when the
    window is shrunk (for nested least-squares fits Var ΔQ = Var Q_shrunk − Var Q), plus
    the square of the round-off resolution of the slope, δM Σ|x_i| / Σx_i² (δM of
    :func:`~pillarflow.lab.derivative.mass_resolution_kg`; ~10⁻¹³ kg/s for a window of
    30 s), so that the standard error is never zero.
    """
    t = np.asarray(time_s, dtype=float)
    m = np.asarray(mass_kg, dtype=float)
    eps = 1e-9 * max(abs(t_end_s - t_start_s), 1.0)  # window ends are sample times
    sel = (t >= t_start_s - eps) & (t <= t_end_s + eps)
    if sel.sum() < 4:
        raise ParameterError(
            f"window [{t_start_s:g}, {t_end_s:g}] s holds {int(sel.sum())} samples; "
            "at least 4 are needed"
        )
    tw, mw = t[sel], m[sel]
    t_mid = 0.5 * (tw[0] + tw[-1])
    res_m = mass_resolution_kg(mw)
    slope, icpt, _, c = _huber_line(tw - t_mid, mw, floor=res_m)
    resid = mw - icpt - slope * (tw - t_mid)
    psi = np.clip(resid, -c, c)
    inside = np.abs(resid) < c if np.isfinite(c) else np.ones(resid.size, dtype=bool)
    lrv = long_run_variance(psi)
    xw = tw - tw.mean()
    # the worst-case slope change from round-off of the masses (never a zero error)
    q_res = res_m * float(np.sum(np.abs(xw)) / np.sum(xw * xw))
    var = _slope_variance(tw, psi, inside, lrv) + q_res**2
    sigma2_rw = random_walk_intensity(tw, resid)
    if sigma2_rw > 0:
        x = tw - tw.mean()
        var += _random_walk_slope_variance(tw, x / np.sum(x * x), sigma2_rw)
    span = tw[-1] - tw[0]
    q_shrunk = slope
    sys2 = 0.0
    if shrink > 0:
        sub = (tw >= tw[0] + shrink * span) & (tw <= tw[-1] - shrink * span)
        if sub.sum() >= 4:
            ts, ms = tw[sub], mw[sub]
            q_shrunk = _huber_line(ts - t_mid, ms, floor=res_m)[0]
            var_s = _slope_variance(ts, psi[sub], inside[sub], lrv)
            diff2, var_diff = (q_shrunk - slope) ** 2, max(var_s - var, 0.0)
            if diff2 > 4 * var_diff:  # significant at 2 sigma: a transient leaks in
                sys2 = diff2 - var_diff
    return SlopeFit(
        q_kg_s=float(slope),
        q_std_kg_s=float(np.sqrt(var + sys2)),
        q_std_stat_kg_s=float(np.sqrt(var)),
        q_shrunk_kg_s=float(q_shrunk),
        intercept_kg=float(icpt),
        t_mid_s=float(t_mid),
        n_samples=int(sel.sum()),
        residual_sigma_kg=robust_sigma(resid),
    )


def require_resolved_flux(window: SteadyWindow, fit: SlopeFit,
                          options: PlateauOptions | None = None) -> SteadyWindow:
    """The second half of the flux rule: ⟨Q⟩ must exceed ``flux_sigma`` standard errors.

    Parameters
    ----------
    window : SteadyWindow
        The detected window (:func:`detect_steady_window`).
    fit : SlopeFit
        The fit over it (:func:`fit_steady_flow_rate`); its standard error is never zero.
    options : PlateauOptions, optional
        ``flux_sigma`` (default 5).

    Returns
    -------
    SteadyWindow
        ``window`` itself, or a copy with ``steady = False`` and the reason when
        ⟨Q⟩ ≤ ``flux_sigma`` × ``q_std_kg_s`` (a flux not distinguishable from zero).
    """
    opt = options or PlateauOptions()
    if not window.steady or fit.q_kg_s > opt.flux_sigma * fit.q_std_kg_s:
        return window
    reason = (f"no plateau: <Q> = {fit.q_kg_s:.3g} kg/s is not distinguishable from zero "
              f"(standard error {fit.q_std_kg_s:.3g} kg/s; a steady flux exceeds "
              f"flux_sigma = {opt.flux_sigma:g} standard errors)")
    return SteadyWindow(window.t_start_s, window.t_end_s, window.q_ref_kg_s,
                        window.sigma_q_kg_s, window.drift, False, reason)
