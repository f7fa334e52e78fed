"""Fits of the steady flow rates Q̃(θ, h, χ) (arXiv:2303.01617, Sec. III, Fig. 6).

The model is :func:`pillarflow.steady.solve_steady` with a
:class:`~pillarflow.params.ModelParams` built by ``params.replace(...)`` from the free
parameters: C_d = 0 gives the paper's closed form (Eq. 7, Eq. 4 at χ = 0), C_d > 0 the
inertial model (the balance Eq. 6; the paper's text has 7 numbered equations). Any of
``theta1_deg``, ``theta2_deg``, ``i0``, ``beta``, ``cd`` can be free (:func:`fit_flow`);
:func:`fit_flow_sequence` does what the paper does:

1. I0 from the points without pillars (χ = 0), θ1 and θ2 fixed;
2. β (C_d = 0), or β and C_d together (inertial), from the points with pillars, with θ1,
   θ2 and the I0 of step 1 fixed.

The uncertainty of I0 is carried into step 2: the covariance of β and C_d adds the
delta-method term (∂(β, C_d)/∂I0)² σ²(I0), and every bootstrap resample refits I0 on its
resampled χ = 0 points before refitting β and C_d. The uncertainty of the fixed θ1, θ2
(``angles``, a :class:`~pillarflow.fitting.angles.FrictionAngles` or a stopping fit) is
carried the same way into both the covariance and the bootstrap (module :mod:`.angles`).
Weights, covariance and bootstrap follow :mod:`.core` (one rule for every fit).

Residuals (:class:`Residuals`): ``log`` (default) — ln Q̃_model − ln Q̃, divided by
σ(Q̃)/Q̃ when ``Q_tilde_std`` is given; the scatter of repeated runs is relative (a few
per cent) over two decades of Q̃, so log residuals weight all points alike. ``relative``:
(Q̃_model − Q̃)/σ (σ = Q_tilde_std, else Q̃). ``absolute``: (Q̃_model − Q̃)/σ (σ = 1 when no
std is given). Points the fitted model predicts arrested (no steady state) or
accelerating are excluded and listed in the result's warnings (``excluded``).
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .._enums import parse_enum
from ..errors import ConvergenceError, DataFormatError, ParameterError
from ..params import PAPER, PER_CM2, ModelParams
from ..steady import solve_steady
from . import core
from ._build import estimates
from .angles import FrictionAngles
from .io import FlowData
from .results import Estimate, FitResult, StoppingFitResult


class Residuals(enum.Enum):
    """How the flow-rate residuals are measured (see the module docstring)."""

    LOG = "log"
    RELATIVE = "relative"
    ABSOLUTE = "absolute"

    @classmethod
    def parse(cls, value: Residuals | str) -> Residuals:
        return parse_enum(cls, value, "residuals")


#: free-parameter name -> (JSON/display name, lower, upper, x_scale, unit)
FLOW_PARAMETERS: dict[str, tuple[str, float, float, float, str]] = {
    "theta1_deg": ("theta1_deg", 0.5, 89.0, 1.0, "deg"),
    "theta2_deg": ("theta2_deg", 0.5, 89.5, 1.0, "deg"),
    "i0": ("I0", 1e-4, 50.0, 0.1, ""),
    "beta": ("beta", 0.0, 100.0, 0.1, ""),
    "cd": ("cd", 0.0, 1000.0, 1.0, ""),
}
_CLIP = 5.0  # model Q̃ clipped to [Q̃ e^-5, Q̃ e^5] so non-steady points stay finite


@dataclass(frozen=True)
class _Problem:
    """The data of one flow fit in SI arrays, with the residual definition."""

    rows: np.ndarray          # indices in the caller's table
    theta_rad: np.ndarray
    h_m: np.ndarray
    chi_m2: np.ndarray
    q: np.ndarray
    sigma: np.ndarray | None
    kind: Residuals

    @classmethod
    def of(cls, data: FlowData, rows: np.ndarray, params: ModelParams, kind: Residuals
           ) -> _Problem:
        d = params.grains.diameter_m
        std = None if data.Q_tilde_std is None else data.Q_tilde_std[rows]
        return cls(rows, np.radians(data.theta_deg[rows]), data.h_over_d[rows] * d,
                   data.chi_per_cm2[rows] * PER_CM2, data.Q_tilde[rows], std, kind)

    def unweighted(self) -> _Problem:
        return _Problem(self.rows, self.theta_rad, self.h_m, self.chi_m2, self.q, None,
                        self.kind)

    def take(self, idx: np.ndarray) -> _Problem:
        s = None if self.sigma is None else self.sigma[idx]
        return _Problem(self.rows[idx], self.theta_rad[idx], self.h_m[idx], self.chi_m2[idx],
                        self.q[idx], s, self.kind)

    @property
    def weighted(self) -> bool:
        return self.sigma is not None

    def solve(self, p: ModelParams):
        return solve_steady(self.theta_rad, self.h_m, self.chi_m2, params=p)

    def residual(self, q_model: np.ndarray) -> np.ndarray:
        q = self.q
        qm = np.clip(np.nan_to_num(q_model, nan=0.0, posinf=np.inf), q * np.exp(-_CLIP),
                     q * np.exp(_CLIP))
        if self.kind is Residuals.LOG:
            r = np.log(qm / q)
            return r if self.sigma is None else r * (q / self.sigma)
        scale = self.sigma if self.sigma is not None else (
            q if self.kind is Residuals.RELATIVE else 1.0)
        return (qm - q) / scale


def _make_params(base: ModelParams, keys: Sequence[str]) -> Callable[[np.ndarray], ModelParams]:
    def build(x: np.ndarray) -> ModelParams:
        return base.replace(**{k: float(v) for k, v in zip(keys, x, strict=True)})
    return build


def _residual_fn(prob: _Problem, build: Callable[[np.ndarray], ModelParams]):
    def fun(x: np.ndarray) -> np.ndarray:
        return prob.residual(prob.solve(build(x)).Q_tilde)
    return fun


def _bounds(keys: Sequence[str], prob: _Problem, base: ModelParams
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo = np.array([FLOW_PARAMETERS[k][1] for k in keys])
    hi = np.array([FLOW_PARAMETERS[k][2] for k in keys])
    sc = np.array([FLOW_PARAMETERS[k][3] for k in keys])
    theta_min = float(np.degrees(prob.theta_rad.min()))
    if "theta1_deg" in keys:
        # a steady flow needs θ > θ1 (with or without pillars)
        i = list(keys).index("theta1_deg")
        hi[i] = min(hi[i], theta_min - 1e-6,
                    base.friction.theta2_deg - 1e-3 if "theta2_deg" not in keys else np.inf)
    if "theta2_deg" in keys:
        i = list(keys).index("theta2_deg")
        lo[i] = max(lo[i], (theta_min if "theta1_deg" in keys
                            else base.friction.theta1_deg) + 1e-3)
    return lo, hi, sc


def _check_free(free: Sequence[str]) -> tuple[str, ...]:
    keys = tuple(free)
    bad = [k for k in keys if k not in FLOW_PARAMETERS]
    if bad or not keys or len(set(keys)) != len(keys):
        raise ParameterError(
            f"free = {list(keys)!r} is not valid; choose one or more distinct names among "
            f"{', '.join(FLOW_PARAMETERS)}")
    return keys


@dataclass(frozen=True)
class _Stage:
    """Optimum of one flow fit on a problem, after excluding non-steady points."""

    keys: tuple[str, ...]
    prob: _Problem
    out: core.LsqOutcome
    lower: np.ndarray
    upper: np.ndarray
    scale: np.ndarray
    base: ModelParams
    excluded: tuple[int, ...]
    warnings: tuple[str, ...]
    weights: str = "none"
    unc: core.Assessment | None = None

    @property
    def dof(self) -> int:
        return int(self.prob.q.size - len(self.keys))

    def cov(self) -> tuple[np.ndarray, float]:
        """Covariance of the stage (the rule of :func:`core.assess`) and its reduced χ²."""
        if self.unc is not None:
            return self.unc.cov, self.unc.redchi2
        c, r, _ = core.covariance(self.out.jac, self.out.chi2, self.prob.q.size,
                                  self.prob.weighted)
        return c, r

    def fun_on(self, prob: _Problem, base: ModelParams | None = None):
        return _residual_fn(prob, _make_params(self.base if base is None else base,
                                               self.keys))

    @property
    def params(self) -> ModelParams:
        return _make_params(self.base, self.keys)(self.out.x)


def _fit_stage(prob: _Problem, keys: tuple[str, ...], base: ModelParams, what: str) -> _Stage:
    if prob.q.size <= len(keys):
        raise DataFormatError(
            f"{what}: {prob.q.size} flow point(s) for {len(keys)} free parameter(s) "
            f"({', '.join(keys)}); need at least {len(keys) + 1}")
    lo, hi, sc = _bounds(keys, prob, base)
    x0 = np.array([getattr_flat(base, k) for k in keys])
    x0 = np.clip(x0, lo + 1e-6 * sc, hi - 1e-6 * sc)
    build = _make_params(base, keys)
    if np.all(prob.solve(build(x0)).state_code != 0):
        raise ConvergenceError(
            f"{what}: all {prob.q.size} points are predicted arrested or accelerating "
            f"with {', '.join(f'{k}={v:.4g}' for k, v in zip(keys, x0, strict=True))}; "
            "check theta1_deg/theta2_deg and the data")
    excluded: list[int] = []
    warns: list[str] = []
    x = x0
    for _ in range(4):
        out = core.solve(_residual_fn(prob, build), x, lo, hi, sc, what=what)
        state = prob.solve(build(out.x)).state_code
        bad = np.flatnonzero(state != 0)
        if bad.size == 0:
            break
        if bad.size >= prob.q.size - len(keys):
            raise ConvergenceError(
                f"{what}: {bad.size} of {prob.q.size} points are predicted arrested or "
                "accelerating at the optimum; too few steady points left to fit")
        names = np.array(["steady", "arrested", "accelerating"])[state[bad]]
        warns.append(
            f"excluded {bad.size} point(s) the model predicts not steady at the optimum "
            f"(rows {prob.rows[bad].tolist()}: {', '.join(sorted(set(names)))})")
        excluded += prob.rows[bad].tolist()
        prob = prob.take(np.flatnonzero(state == 0))
        x = out.x
    else:  # pragma: no cover - exclusions did not settle
        warns.append("the set of steady points did not settle after 4 refits")
    return _Stage(keys, prob, out, lo, hi, sc, base, tuple(excluded), tuple(warns))


def _log_fitted(st: _Stage) -> np.ndarray:
    """ln Q̃ of the model at a stage's optimum (the regressor of the variance test)."""
    q_model = st.prob.solve(st.params).Q_tilde
    with np.errstate(divide="ignore", invalid="ignore"):
        fitted = np.log(np.where(q_model > 0, q_model, np.nan))
    return np.where(np.isfinite(fitted), fitted, np.log(st.prob.q))


def _fit_stage_checked(prob: _Problem, keys: tuple[str, ...], base: ModelParams,
                       what: str) -> _Stage:
    """:func:`_fit_stage` with the weights test and the covariance rule of :mod:`.core`."""
    st = _fit_stage(prob, keys, base, what)
    wstate, wp, wred = "none", float("nan"), float("nan")
    more: tuple[str, ...] = ()
    if prob.weighted:
        wstate, reason, wp, wred = core.weights_decision(
            st.out.jac, st.out.residuals, _log_fitted(st))
        if wstate == "refused":
            un = _fit_stage(prob.unweighted(), keys, base, what)
            red = un.out.chi2 / un.dof if un.dof > 0 else float("nan")
            more = (core.refused_weights_warning(what, "Q_tilde_std", reason, red),)
            st, wstate = un, "refused"
    unc = core.assess(st.out.jac, st.out.residuals, weights=wstate, what=what,
                      fitted=_log_fitted(st), rows=st.prob.rows, weights_p=wp,
                      weights_redchi2=wred, names=[FLOW_PARAMETERS[k][0] for k in keys])
    return dataclasses.replace(st, warnings=st.warnings + more + unc.warnings,
                               weights=unc.weights, unc=unc)


def _input_sensitivity(st: _Stage, base: ModelParams, names: Sequence[str]) -> np.ndarray:
    """dx/du of a stage's optimum for fixed inputs u (``theta1_deg``, ``i0``...), (k, m).

    Implicit function theorem on the normal equations: dx/du = −(JᵀJ)⁻¹ Jᵀ ∂r/∂u, with
    ∂r/∂u by central differences at the optimum.
    """
    cols = []
    for name in names:
        u = getattr_flat(base, name)
        h = 1e-4 * max(abs(u), 1e-2)
        fp = st.fun_on(st.prob, base.replace(**{name: u + h}))(st.out.x)
        fm = st.fun_on(st.prob, base.replace(**{name: u - h}))(st.out.x)
        cols.append((fp - fm) / (2 * h))
    dr = np.column_stack(cols)
    return -np.linalg.lstsq(st.out.jac, dr, rcond=None)[0]


def _as_angles(angles: FrictionAngles | StoppingFitResult | None) -> FrictionAngles | None:
    if angles is None or isinstance(angles, FrictionAngles):
        return angles
    if isinstance(angles, StoppingFitResult):
        return FrictionAngles.from_stopping_fit(angles)
    raise ParameterError(f"angles = {angles!r} must be a FrictionAngles, a stopping fit "
                         "result or None")


_ANGLES = ("theta1_deg", "theta2_deg")


def getattr_flat(params: ModelParams, key: str) -> float:
    """Value of a flat override key of :meth:`ModelParams.replace` (``beta``, ``i0``...)."""
    return float(params.to_dict()[key])


def _strata(prob: _Problem) -> np.ndarray:
    return np.unique(prob.chi_m2, return_inverse=True)[1]


def _angle_warning(angles: FrictionAngles | None, keys: Sequence[str]) -> list[str]:
    fixed = [a for a in _ANGLES if a not in keys]
    if fixed and (angles is None or angles.is_exact):
        return [f"{' and '.join(fixed)} held fixed without an uncertainty: the errors of the "
                "fitted parameters leave it out (pass angles=... / --stopping or "
                "--theta1-std-deg, --theta2-std-deg to propagate it)"]
    return []


def _with_angles(params: ModelParams, angles: FrictionAngles | None,
                 keys: Sequence[str] = ()) -> ModelParams:
    if angles is None:
        return params
    over = {a: getattr(angles, a) for a in _ANGLES if a not in keys}
    return params.replace(**over)


def fit_flow(data: FlowData, *, free: Sequence[str] = ("beta", "cd"),
             params: ModelParams = PAPER, residuals: Residuals | str = Residuals.LOG,
             n_boot: int = 1000, seed: int | None = 0, rows: np.ndarray | None = None,
             angles: FrictionAngles | StoppingFitResult | None = None) -> FitResult:
    """Fit any of θ1, θ2, I0, β, C_d to flow rates, the others fixed at ``params``.

    Parameters
    ----------
    data : FlowData
        Flow points.
    free : sequence of str
        Free parameters among ``theta1_deg``, ``theta2_deg``, ``i0``, ``beta``, ``cd``
        (start values from ``params``).
    params : ModelParams
        Fixed values and start values (``params.replace(cd=0)`` for the C_d = 0 model).
    residuals : Residuals or str
        ``log`` (default), ``relative`` or ``absolute``.
    n_boot, seed : int
        Bootstrap (residual or wild, :func:`core.assess`) for the 95 % intervals (0: none).
    rows : array of int, optional
        Use only these rows of ``data``.
    angles : FrictionAngles or StoppingFitResult, optional
        θ1, θ2 (those not free) and their uncertainty, propagated into the covariance and
        the bootstrap; they replace the angles of ``params``.

    Returns
    -------
    FitResult
        Estimates named ``I0``, ``beta``, ``cd``, ``theta1_deg``, ``theta2_deg``.
    """
    keys = _check_free(free)
    n_boot = core.check_n_boot(n_boot)
    kind = Residuals.parse(residuals)
    ang = _as_angles(angles)
    params = _with_angles(params, ang, keys)
    rows = np.arange(len(data)) if rows is None else np.asarray(rows, dtype=np.intp)
    prob = _Problem.of(data, rows, params, kind)
    st = _fit_stage_checked(prob, keys, params, "fit_flow")
    cov, redchi2 = st.cov()
    prop = [a for a in _ANGLES if a not in keys]
    sens = None
    if ang is not None and not ang.is_exact and prop:
        sub = [_ANGLES.index(a) for a in prop]
        sens = _input_sensitivity(st, st.base, prop)
        cov = cov + sens @ ang.cov_deg2[np.ix_(sub, sub)] @ sens.T
    samples = None
    if n_boot:
        rng = np.random.default_rng(seed)
        draws = st.unc.draws(n_boot, rng)
        th = None if sens is None else ang.draws(n_boot, rng)
        samples = np.full((n_boot, len(keys)), np.nan)
        for b in range(n_boot):
            base = st.base if th is None else st.base.replace(
                **{a: float(th[b, _ANGLES.index(a)]) for a in prop})
            try:
                samples[b] = core.solve(core.perturbed(st.fun_on(st.prob, base),
                                                       st.out.residuals, draws[b]),
                                        st.out.x, st.lower, st.upper, st.scale, fast=True).x
            except (ConvergenceError, ParameterError, ValueError, np.linalg.LinAlgError):
                continue
    names = [FLOW_PARAMETERS[k][0] for k in keys]
    ests, warns = estimates(names, st.out.x, cov, st.out.at_bound, samples,
                            [FLOW_PARAMETERS[k][4] for k in keys])
    fixed = tuple(Estimate(FLOW_PARAMETERS[k][0], getattr_flat(params, k), free=False)
                  for k in FLOW_PARAMETERS if k not in keys)
    extra = _flow_extra(st.params, names, cov)
    extra["angles"] = None if ang is None else ang.to_dict()
    return FitResult("flow", ests + fixed, st.params, st.prob.q.size, st.out.chi2, redchi2,
                     st.prob.weighted, st.out.residuals, kind.value, st.excluded,
                     st.warnings + tuple(warns) + tuple(_angle_warning(ang, keys)),
                     core.correlation(cov), n_boot, seed, samples, extra, cov, st.weights,
                     st.unc.method, st.unc.diagnostics)


def _flow_extra(p: ModelParams, names: Sequence[str], cov: np.ndarray) -> dict:
    extra: dict = {"theta1_deg": p.friction.theta1_deg, "theta2_deg": p.friction.theta2_deg,
                   "inertial": p.drag.cd > 0 or "cd" in names}
    if "beta" in names and "cd" in names:
        i, j = list(names).index("beta"), list(names).index("cd")
        with np.errstate(invalid="ignore", divide="ignore"):
            extra["corr_beta_cd"] = float(cov[i, j] / np.sqrt(cov[i, i] * cov[j, j]))
    return extra


def fit_flow_sequence(data: FlowData, *, inertial: bool = True, params: ModelParams = PAPER,
                      fit_i0: bool = True, residuals: Residuals | str = Residuals.LOG,
                      n_boot: int = 1000, seed: int | None = 0,
                      angles: FrictionAngles | StoppingFitResult | None = None) -> FitResult:
    """The paper's flow fits: I0 on χ = 0, then β (and C_d if ``inertial``) on χ > 0.

    θ1 and θ2 are fixed at ``angles`` (a :class:`~pillarflow.fitting.angles.FrictionAngles`
    or a stopping fit, whose uncertainty is then propagated) or, without ``angles``, at
    ``params`` (with a warning that their uncertainty is left out). Without χ = 0
    points, or with ``fit_i0=False``, I0 is held at ``params.friction.i0``. With
    ``inertial=False`` C_d is fixed at 0 (the paper's Eq. 7).

    Uncertainty (one treatment, :mod:`.core`): the covariance of (I0, β, C_d) is the
    stages' covariances (weighted, rescaled or HC3, :func:`core.assess`) plus the
    delta-method terms of I0 (into β, C_d) and of (θ1, θ2) (into all three); each
    bootstrap resample (residual or wild, per stage) refits I0 and then β, C_d
    with its own (θ1, θ2) draw, so the σ and the 95 % interval carry the same errors.

    Returns
    -------
    FitResult
        Estimates ``I0``, ``beta``, ``cd`` (free or fixed), ``redchi2`` and ``n_points``
        over both stages; ``covariance`` with every term; ``extra`` has ``corr_beta_cd``
        (inertial), per-stage χ², ``angles`` and ``joint`` (the covariance of θ1, θ2 and
        the free parameters together).
    """
    n_boot = core.check_n_boot(n_boot)
    kind = Residuals.parse(residuals)
    ang = _as_angles(angles)
    params = _with_angles(params, ang)
    base = params if inertial else params.replace(cd=0.0)
    rows0 = np.flatnonzero(data.chi_per_cm2 == 0)
    rows1 = np.flatnonzero(data.chi_per_cm2 > 0)
    warns: list[str] = []
    stage1 = stage2 = None
    if fit_i0 and rows0.size:
        stage1 = _fit_stage_checked(_Problem.of(data, rows0, base, kind), ("i0",), base,
                                    "fit_flow_sequence (I0, chi = 0)")
        base = stage1.params
    elif fit_i0:
        warns.append(f"no chi = 0 points: I0 held at {base.friction.i0:g}")
    keys2: tuple[str, ...] = ("beta", "cd") if inertial else ("beta",)
    if rows1.size:
        stage2 = _fit_stage_checked(_Problem.of(data, rows1, base, kind), keys2, base,
                                    "fit_flow_sequence (beta" + (", cd" if inertial else "")
                                    + ")")
    else:
        warns.append("no chi > 0 points: beta and cd are not fitted")
    if stage1 is None and stage2 is None:
        raise DataFormatError("fit_flow_sequence: nothing to fit (no chi = 0 point for I0 "
                              "and no chi > 0 point for beta)")
    stages = [s for s in (stage1, stage2) if s is not None]
    keys = tuple(k for s in stages for k in s.keys)
    x = np.concatenate([s.out.x for s in stages])
    at_bound = np.concatenate([s.out.at_bound for s in stages])
    cov = np.zeros((len(keys), len(keys)))
    redchis = {}
    for s in stages:
        idx = [keys.index(k) for k in s.keys]
        c, r = s.cov()
        cov[np.ix_(idx, idx)] = c
        redchis["i0" if s is stage1 else "drag"] = r
    if stage1 is not None and stage2 is not None:
        cov = _propagate_i0(stage2, cov, keys)
    propagate = ang is not None and not ang.is_exact
    sens = _angles_sensitivity(stage1, stage2, keys) if propagate else None
    if sens is not None:
        cov = cov + sens @ ang.cov_deg2 @ sens.T
    samples = None
    if n_boot and all(s.unc.method != "none" for s in stages):
        samples = _sequence_bootstrap(stage1, stage2, x, n_boot, seed,
                                      ang if propagate else None)
    names = [FLOW_PARAMETERS[k][0] for k in keys]
    ests, more = estimates(names, x, cov, at_bound, samples)
    warns += more + _angle_warning(ang, ())
    final = stages[-1].params
    fixed = tuple(Estimate(FLOW_PARAMETERS[k][0], getattr_flat(final, k), free=False)
                  for k in ("i0", "beta", "cd") if k not in keys)
    order = {"I0": 0, "beta": 1, "cd": 2}
    perm = sorted(range(len(ests)), key=lambda i: order.get(ests[i].name, 9))
    all_est = tuple(sorted(ests + fixed, key=lambda e: order.get(e.name, 9)))
    n = sum(s.prob.q.size for s in stages)
    chi2 = sum(s.out.chi2 for s in stages)
    dof = n - len(keys)
    weighted = all(s.prob.weighted for s in stages)
    used = {s.weights for s in stages}
    weights = next((w for w in ("refused", "rescaled", "unverified", "used") if w in used),
                   "none")
    methods = [s.unc.method for s in stages]
    method = methods[0] if len(set(methods)) == 1 else "+".join(methods)
    diag = _sequence_diagnostics(stages, ("i0" if stage1 is not None else "drag",
                                          "drag"))
    excluded = tuple(i for s in stages for i in s.excluded)
    warns = [w for s in stages for w in s.warnings] + warns
    extra = _flow_extra(final, names, cov)
    extra.update({"stages": {"i0": None if stage1 is None else
                             {"n_points": int(stage1.prob.q.size),
                              "redchi2": _finite(redchis.get("i0")),
                              "weights": stage1.weights,
                              "covariance_method": stage1.unc.method,
                              "diagnostics": stage1.unc.diagnostics},
                             "drag": None if stage2 is None else
                             {"n_points": int(stage2.prob.q.size),
                              "redchi2": _finite(redchis.get("drag")),
                              "free": list(keys2), "weights": stage2.weights,
                              "covariance_method": stage2.unc.method,
                              "diagnostics": stage2.unc.diagnostics}},
                  "sequence": "I0 on chi = 0 points, then beta" +
                  (" and cd" if inertial else " (cd = 0)") + " on chi > 0 points",
                  "angles": None if ang is None else ang.to_dict(),
                  "joint": _joint(ang if propagate else None, sens, cov, names)})
    resid = np.concatenate([s.out.residuals for s in stages])
    # estimates, covariance and samples in the order of the free estimates (I0, beta, cd)
    cov = cov[np.ix_(perm, perm)]
    if samples is not None:
        samples = samples[:, perm]
    return FitResult("flow", all_est, final, n, chi2, chi2 / dof if dof > 0 else np.nan,
                     weighted, resid, kind.value, excluded, tuple(warns),
                     core.correlation(cov), n_boot, seed, samples, extra, cov, weights,
                     method, diag)


def _sequence_diagnostics(stages: Sequence[_Stage], labels: Sequence[str]) -> dict:
    """The stages' diagnoses combined: the smallest p-values, the largest Cook's D."""
    ds = [s.unc.diagnostics for s in stages]

    def pick(key: str, fn):
        vals = [d[key] for d in ds if d.get(key) is not None]
        return fn(vals) if vals else None
    i_cook = int(np.argmax([d["max_cooks_distance"] if d["max_cooks_distance"] is not None
                            else -1.0 for d in ds]))
    i_lev = int(np.argmax([d["max_leverage"] if d["max_leverage"] is not None else -1.0
                           for d in ds]))
    loo: dict = {}
    for d in ds:
        loo.update(d["loo_max_shift_sigma"])
    n = sum(s.prob.q.size for s in stages)
    chi2 = sum(s.out.chi2 for s in stages)
    dof = n - sum(len(s.keys) for s in stages)
    return {"covariance_method": "+".join(d["covariance_method"] for d in ds),
            "breusch_pagan_p": pick("breusch_pagan_p", min),
            "constant_variance": pick("constant_variance", all),
            "reduced_chi2": _finite(chi2 / dof) if dof > 0 else None, "dof": int(dof),
            "weights_scale_p": pick("weights_scale_p", min),
            "max_cooks_distance": ds[i_cook]["max_cooks_distance"],
            "max_cooks_row": ds[i_cook]["max_cooks_row"],
            "max_leverage": ds[i_lev]["max_leverage"],
            "max_leverage_row": ds[i_lev]["max_leverage_row"],
            "loo_max_shift_sigma": loo,
            "stages": {lab: d for lab, d in zip(labels, ds, strict=False)}}


def _joint(ang: FrictionAngles | None, sens: np.ndarray | None, cov: np.ndarray,
           names: Sequence[str]) -> dict | None:
    """Covariance of (θ1, θ2, free parameters) together: [[Σθ, Σθ Sᵀ], [S Σθ, C]]."""
    if ang is None or sens is None:
        return None
    a = ang.cov_deg2
    top = np.hstack([a, a @ sens.T])
    bottom = np.hstack([sens @ a, cov])
    m = np.vstack([top, bottom])
    return {"param_names": list(_ANGLES) + list(names),
            "values": [ang.theta1_deg, ang.theta2_deg],
            "covariance": [[_finite(v) for v in row] for row in m]}


def _angles_sensitivity(stage1: _Stage | None, stage2: _Stage | None,
                        keys: tuple[str, ...]) -> np.ndarray:
    """d(free parameters)/d(θ1, θ2) through the sequence, shape (len(keys), 2)."""
    out = np.zeros((len(keys), 2))
    s1 = None
    if stage1 is not None:
        s1 = _input_sensitivity(stage1, stage1.base, _ANGLES)  # (1, 2)
        out[keys.index("i0")] = s1[0]
    if stage2 is not None:
        names = _ANGLES + (("i0",) if stage1 is not None else ())
        s2 = _input_sensitivity(stage2, stage2.base, names)
        total = s2[:, :2] + (s2[:, 2:3] @ s1 if s1 is not None else 0.0)
        for j, k in enumerate(stage2.keys):
            out[keys.index(k)] = total[j]
    return out


def _finite(v: float | None) -> float | None:
    return None if v is None or not np.isfinite(v) else float(v)


def _propagate_i0(stage2: _Stage, cov: np.ndarray, keys: tuple[str, ...]) -> np.ndarray:
    """Add the I0 uncertainty to (β, C_d) by the delta method through the stage-2 optimum.

    dx/dI0 = −(J^T J)^{-1} J^T ∂r/∂I0 (implicit function theorem at the optimum).
    """
    sens = _input_sensitivity(stage2, stage2.base, ("i0",))[:, 0]
    k0 = keys.index("i0")
    idx = [keys.index(k) for k in stage2.keys]
    var_i0 = cov[k0, k0]
    out = cov.copy()
    out[np.ix_(idx, idx)] += np.outer(sens, sens) * var_i0
    out[idx, k0] = out[k0, idx] = sens * var_i0
    return out


def _sequence_bootstrap(stage1: _Stage | None, stage2: _Stage | None, x: np.ndarray,
                        n_boot: int, seed: int | None,
                        angles: FrictionAngles | None) -> np.ndarray:
    """Bootstrap of the sequence (each stage with its own residual or wild errors): per
    resample, (θ1, θ2) drawn, I0 refitted on the resampled χ = 0 points, then β (, C_d)
    on the resampled χ > 0 points."""
    rng = np.random.default_rng(seed)
    e1 = None if stage1 is None else stage1.unc.draws(n_boot, rng)
    e2 = None if stage2 is None else stage2.unc.draws(n_boot, rng)
    th = None if angles is None else angles.draws(n_boot, rng)
    out = np.full((n_boot, x.size), np.nan)
    for b in range(n_boot):
        over = {} if th is None else {"theta1_deg": float(th[b, 0]),
                                      "theta2_deg": float(th[b, 1])}
        try:
            vals = []
            base2 = None if stage2 is None else stage2.base.replace(**over)
            if stage1 is not None:
                f1 = stage1.fun_on(stage1.prob, stage1.base.replace(**over))
                o1 = core.solve(core.perturbed(f1, stage1.out.residuals, e1[b]),
                                stage1.out.x, stage1.lower, stage1.upper, stage1.scale,
                                fast=True)
                vals.append(o1.x)
                if stage2 is not None:
                    base2 = base2.replace(i0=float(o1.x[0]))
            if stage2 is not None:
                f2 = stage2.fun_on(stage2.prob, base2)
                o2 = core.solve(core.perturbed(f2, stage2.out.residuals, e2[b]),
                                stage2.out.x, stage2.lower, stage2.upper, stage2.scale,
                                fast=True)
                vals.append(o2.x)
            out[b] = np.concatenate(vals)
        except (ConvergenceError, ParameterError, ValueError, np.linalg.LinAlgError):
            continue
    return out
