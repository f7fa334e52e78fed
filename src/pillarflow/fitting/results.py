"""Immutable fit results: estimates with standard errors and bootstrap intervals.

Every fit returns a :class:`FitResult` (the stopping fit a :class:`StoppingFitResult`
grouping three of them). A result prints a readable table (``print(result)``), converts to
a JSON-friendly dictionary (:meth:`FitResult.to_dict`: flat keys ``<name>``,
``<name>_std``, ``<name>_ci95``, and the arrays ``param_names``, ``values``, ``std``,
``ci95``, ``covariance`` in ``param_names`` order; schema in ``docs/fitting.md``) and
gives the fitted model as ``result.params``, a
:class:`~pillarflow.params.ModelParams` that :func:`pillarflow.predict` accepts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._jsonio import to_jsonable
from ..params import ModelParams

_num = to_jsonable  # the package's one JSON encoder (pillarflow._jsonio)


@dataclass(frozen=True, slots=True)
class Estimate:
    """One parameter of a fit.

    Attributes
    ----------
    name : str
        Name, also the JSON key (``beta``, ``cd``, ``I0``, ``theta2_deg``, ``lambda``...).
    value : float
        Best estimate (or the fixed value).
    std : float
        Standard error from the covariance (NaN if fixed or not identifiable).
    ci95 : tuple of float or None
        95 % bootstrap percentile interval (None without bootstrap or if fixed).
    free : bool
        Whether the parameter was fitted (False: held fixed).
    at_bound : bool
        Whether the optimum lies on a bound (then std and ci95 are not reliable).
    unit : str
        Unit, for the table.
    """

    name: str
    value: float
    std: float = float("nan")
    ci95: tuple[float, float] | None = None
    free: bool = True
    at_bound: bool = False
    unit: str = ""

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {self.name: _num(self.value)}
        if self.free:
            out[f"{self.name}_std"] = _num(self.std)
            out[f"{self.name}_ci95"] = (None if self.ci95 is None
                                        else [_num(self.ci95[0]), _num(self.ci95[1])])
        return out


def _fmt(v: float | None) -> str:
    if v is None or not math.isfinite(v):
        return "—"
    return f"{v:.5g}"


@dataclass(frozen=True)
class FitResult:
    """Result of one least-squares fit (see the module docstring).

    Attributes
    ----------
    kind : str
        Which fit (``hstop_per_density``, ``hstop_alpha``, ``linear_law``, ``flow``,
        ``scaling``...).
    estimates : tuple of Estimate
        Free and fixed parameters.
    params : ModelParams
        The fitted model, usable as ``pillarflow.predict(..., params=result.params)``.
    n_points : int
        Number of data points used (after exclusions).
    chi2, redchi2 : float
        Sum of squared (weighted) residuals and χ²/(n − p).
    weighted : bool
        Whether residuals were divided by the data's standard deviations.
    residuals : ndarray
        Residuals of the used points at the optimum (in ``residual_kind`` units).
    residual_kind : str
        ``log``, ``relative`` or ``absolute``.
    excluded : tuple of int
        Rows of the input table left out (e.g. predicted arrested), listed in ``warnings``.
    warnings : tuple of str
        Everything that makes a number less trustworthy (bound, failed resamples, ...).
    correlation : ndarray
        Correlation matrix of the free parameters (order of :attr:`free_names`).
    n_boot : int
        Bootstrap resamples (0: none).
    seed : int or None
        Seed of the bootstrap.
    boot_samples : ndarray or None
        Refitted free parameters, shape (n_boot, n_free).
    extra : mapping
        Fit-specific entries added to :meth:`to_dict` (e.g. per-density values).
    covariance : ndarray
        Covariance of the free parameters (order of :attr:`free_names`), every error
        source included (for the flow fits: the propagated θ1, θ2 and I0 terms).
    weights : str
        ``none`` (no σ given), ``used`` (σ given and consistent with the scatter),
        ``refused`` (σ given but inconsistent: the fit is unweighted; see ``warnings``) or
        ``unverified`` (σ given and applied, but too few degrees of freedom to test them).
    covariance_method : str
        ``weighted`` ((JᵀJ)⁻¹ with accepted σ), ``hc3`` (heteroscedasticity-consistent
        sandwich, with a wild bootstrap), ``none`` (no σ available) or a combination for a
        sequence of stages (``docs/fitting.md``, "Rule").
    diagnostics : mapping
        Residual diagnosis: Koenker–Breusch–Pagan ``breusch_pagan_p``, ``reduced_chi2``,
        the weights' ``weights_scale_p``, ``max_cooks_distance``, ``max_leverage``,
        ``loo_max_shift_sigma`` per parameter, ...
    """

    kind: str
    estimates: tuple[Estimate, ...]
    params: ModelParams
    n_points: int
    chi2: float
    redchi2: float
    weighted: bool
    residuals: np.ndarray
    residual_kind: str = "absolute"
    excluded: tuple[int, ...] = ()
    warnings: tuple[str, ...] = ()
    correlation: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    n_boot: int = 0
    seed: int | None = None
    boot_samples: np.ndarray | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)
    covariance: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    weights: str = "none"
    covariance_method: str = "weighted"
    diagnostics: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        p = sum(1 for e in self.estimates if e.free)
        cov = np.asarray(self.covariance, dtype=float)
        if cov.shape != (p, p):
            # callers that give only the correlation: rebuild C from it and the std
            sd = np.array([e.std for e in self.estimates if e.free], dtype=float)
            corr = np.asarray(self.correlation, dtype=float)
            cov = corr * np.outer(sd, sd) if corr.shape == (p, p) else np.diag(sd**2)
            object.__setattr__(self, "covariance", cov)

    @property
    def free_names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.estimates if e.free)

    @property
    def n_free(self) -> int:
        return len(self.free_names)

    @property
    def dof(self) -> int:
        return self.n_points - self.n_free

    def __getitem__(self, name: str) -> Estimate:
        for e in self.estimates:
            if e.name == name:
                return e
        raise KeyError(f"{name!r}; estimates: {', '.join(e.name for e in self.estimates)}")

    def __contains__(self, name: object) -> bool:
        return any(e.name == name for e in self.estimates)

    def value(self, name: str) -> float:
        """Best value of parameter ``name``."""
        return self[name].value

    def corr(self, a: str, b: str) -> float:
        """Correlation of two free parameters (from the covariance)."""
        names = self.free_names
        return float(self.correlation[names.index(a), names.index(b)])

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dictionary (non-finite numbers become ``None``).

        Besides the flat keys, ``param_names`` (free parameters), ``values``, ``std``,
        ``ci95`` and ``covariance`` (a p × p list of lists) in that order: what a
        correlated posterior draw N(values, covariance) needs (``docs/fitting.md``).
        """
        out: dict[str, Any] = {"kind": self.kind}
        for e in self.estimates:
            out.update(e.to_dict())
        free = [e for e in self.estimates if e.free]
        out.update({
            "param_names": [e.name for e in free],
            "units": [e.unit for e in free],
            "values": [_num(e.value) for e in free],
            "std": [_num(e.std) for e in free],
            "ci95": [None if e.ci95 is None else [_num(e.ci95[0]), _num(e.ci95[1])]
                     for e in free],
            "covariance": [[_num(v) for v in row] for row in np.asarray(self.covariance)],
            "weights": self.weights,
            "covariance_method": self.covariance_method,
            "diagnostics": to_jsonable(dict(self.diagnostics)),
        })
        out.update({
            "redchi2": _num(self.redchi2), "chi2": _num(self.chi2),
            "n_points": int(self.n_points), "n_free": self.n_free, "dof": self.dof,
            "weighted": bool(self.weighted), "residuals_kind": self.residual_kind,
            "free": list(self.free_names),
            "fixed": [e.name for e in self.estimates if not e.free],
            "at_bound": [e.name for e in self.estimates if e.at_bound],
            "correlation": {"names": list(self.free_names),
                            "matrix": [[_num(v) for v in row] for row in self.correlation]},
            "n_boot": int(self.n_boot), "seed": self.seed,
            "excluded_rows": [int(i) for i in self.excluded],
            "warnings": list(self.warnings),
        })
        out.update(self.extra)
        out["params"] = self.params.to_dict()
        return out

    def table(self) -> str:
        """The estimates as a text table."""
        lines = [f"  {'parameter':<22}{'value':>12}{'std':>12}   95% CI (bootstrap)"]
        for e in self.estimates:
            ci = "" if e.ci95 is None else f"[{_fmt(e.ci95[0])}, {_fmt(e.ci95[1])}]"
            note = "" if e.free else "(fixed)"
            if e.at_bound:
                note += " (at bound)"
            std = _fmt(e.std) if e.free else ""
            lines.append(f"  {e.name:<22}{_fmt(e.value):>12}{std:>12}   {ci} {note}".rstrip())
        return "\n".join(lines)

    def __str__(self) -> str:
        wtext = {"used": "weighted", "refused": "unweighted (weights refused)"}.get(
            self.weights, "weighted" if self.weighted else "unweighted")
        head = (f"{self.kind} fit: {self.n_points} points, {self.n_free} free, "
                f"{wtext} {self.residual_kind} "
                f"residuals, reduced chi2 = {_fmt(self.redchi2)}")
        if self.n_boot:
            head += f", bootstrap {self.n_boot} (seed {self.seed})"
        parts = [head, self.table()]
        if self.diagnostics:
            parts.append("  " + diagnostics_line(self.covariance_method, self.diagnostics))
        names = self.free_names
        if len(names) > 1 and np.all(np.isfinite(self.correlation)):
            pairs = [f"{names[i]}–{names[j]}: {self.correlation[i, j]:+.3f}"
                     for i in range(len(names)) for j in range(i + 1, len(names))]
            if len(pairs) <= 6:
                parts.append("  correlation " + ", ".join(pairs))
        if self.excluded:
            parts.append(f"  excluded rows: {list(self.excluded)}")
        parts += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(parts)


@dataclass(frozen=True)
class StoppingFitResult:
    """The paper's stopping-curve fits (Fig. 2): three results together.

    Attributes
    ----------
    per_density : FitResult
        θ2, λ shared and one θ1 per density (``theta1_deg[chi=...]``).
    linear_law : FitResult or None
        tan θ1(χ) = tan θ1(0) + α χ D d fitted to the per-density θ1 (None with one density).
    global_alpha : FitResult or None
        h_stop fitted directly with θ1(χ) from the linear law (θ1(0), α, θ2, λ free).
    chi_per_cm2 : tuple of float
        The densities, in the order of the per-density θ1.
    params : ModelParams
        θ1(0) (the χ = 0 fit if present, else the law's intercept), θ2, λ and α.
    warnings : tuple of str
        Warnings of the combined fit (e.g. no α from one density).
    """

    per_density: FitResult
    linear_law: FitResult | None
    global_alpha: FitResult | None
    chi_per_cm2: tuple[float, ...]
    params: ModelParams
    warnings: tuple[str, ...] = ()

    def theta1(self) -> list[dict[str, float | None]]:
        """Per-density θ1: ``[{chi_per_cm2, theta1_deg, theta1_std_deg, theta1_ci95_deg}]``."""
        out = []
        for chi in self.chi_per_cm2:
            e = self.per_density[theta1_name(chi)]
            out.append({"chi_per_cm2": float(chi), "theta1_deg": _num(e.value),
                        "theta1_std_deg": _num(e.std),
                        "theta1_ci95_deg": None if e.ci95 is None
                        else [_num(e.ci95[0]), _num(e.ci95[1])]})
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dictionary with the keys of ``pillarflow fit hstop --json``."""
        pd = self.per_density
        law = self.linear_law
        out: dict[str, Any] = {"kind": "hstop"}
        for name in ("theta2_deg", "lambda"):
            e = pd[name]
            out[name] = _num(e.value)
            out[f"{name.removesuffix('_deg')}_std{'_deg' if name.endswith('_deg') else ''}"] = \
                _num(e.std)
            out[f"{name}_ci95"] = None if e.ci95 is None else [_num(v) for v in e.ci95]
        out["theta1"] = self.theta1()
        for key in ("alpha", "tan_theta1_0"):
            e = None if law is None else law[key]
            out[key] = None if e is None else _num(e.value)
            out[f"{key}_std"] = None if e is None else _num(e.std)
            out[f"{key}_ci95"] = (None if e is None or e.ci95 is None
                                  else [_num(v) for v in e.ci95])
        out["redchi2"] = _num(pd.redchi2)
        out["n_points"] = pd.n_points
        out["weighted"] = pd.weighted
        pdd = pd.to_dict()
        for key in ("param_names", "units", "values", "std", "ci95", "covariance", "weights",
                    "covariance_method", "diagnostics"):
            out[key] = pdd[key]
        out["warnings"] = list(self.warnings)
        out["per_density"] = pd.to_dict()
        out["linear_law"] = None if law is None else law.to_dict()
        out["global_alpha"] = None if self.global_alpha is None else self.global_alpha.to_dict()
        out["params"] = self.params.to_dict()
        return out

    def __str__(self) -> str:
        parts = [str(self.per_density)]
        if self.linear_law is not None:
            parts.append(str(self.linear_law))
        if self.global_alpha is not None:
            parts.append(str(self.global_alpha))
        parts += [f"warning: {w}" for w in self.warnings]
        return "\n\n".join(parts)


def diagnostics_line(method: str, d: Mapping[str, Any]) -> str:
    """One text line of the residual diagnosis (covariance method, tests, leverage)."""
    def g(key: str) -> str:
        v = d.get(key)
        return "—" if v is None else f"{v:.3g}"
    return (f"errors: {method} covariance; Breusch-Pagan p = {g('breusch_pagan_p')}, "
            f"reduced chi2 = {g('reduced_chi2')}, weights scale p = {g('weights_scale_p')}, "
            f"max Cook's D = {g('max_cooks_distance')}, max leverage = {g('max_leverage')}")


def theta1_name(chi_per_cm2: float) -> str:
    """Name of the per-density θ1 estimate, e.g. ``theta1_deg[chi=0.25]``."""
    return f"theta1_deg[chi={float(chi_per_cm2):g}]"
