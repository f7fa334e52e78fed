"""Read a fit's joint posterior from ``fit flow --json`` output or ``reproduce``'s fits.json.

A fit result (:meth:`pillarflow.fitting.FitResult.to_dict`) carries its free parameters'
names, best values, standard errors and either the full ``covariance`` (with
``param_names``) or the ``correlation`` matrix, from which Σ = diag(σ) R diag(σ). The
posterior is approximated by the normal N(x̂, Σ) of the Gauss–Newton covariance
(docs/fitting.md), the usual large-sample result for least squares.

A flow fit whose friction angles came with their uncertainty carries a ``joint`` block:
(θ1, θ2, I0, β, C_d) with the covariance [[Σθ, Σθ Sᵀ], [S Σθ, C]] (S the sensitivity of
the estimates to the angles); that joint posterior is used when present.

Fit names map onto the model's parameter names: ``I0`` → ``i0``, ``theta1_0_deg`` →
``theta1_deg``; the others (``beta``, ``cd``, ``theta2_deg``, ``lambda``, ``alpha``) are
already the names of :data:`pillarflow.params.OVERRIDE_KEYS`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .._fs import read_text
from ..errors import DataFormatError
from .distributions import Posterior

NAME_MAP = {"I0": "i0", "theta1_0_deg": "theta1_deg"}
"""Fit estimate names that differ from the model's parameter names."""

PREFERRED = ("flow_inertial", "flow", "flow_noninertial")


def _is_fit(doc: Any) -> bool:
    return isinstance(doc, dict) and "kind" in doc and (
        bool(doc.get("param_names")) or bool(doc.get("free")))


def _candidates(doc: Any, prefix: str = "") -> dict[str, dict]:
    out: dict[str, dict] = {}
    if _is_fit(doc):
        out[prefix or str(doc.get("kind"))] = doc
    if isinstance(doc, dict):
        for k, v in doc.items():
            if isinstance(v, dict):
                out.update(_candidates(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


def _numbers(obj: Any, what: str, src: str) -> np.ndarray:
    """A (nested) list of real numbers as a float array; text, booleans, null refused."""
    def walk(x: Any, depth: int) -> None:
        if depth > 3:
            raise DataFormatError(f"--posterior = {src!r}: {what} is nested too deeply")
        if isinstance(x, list):
            for y in x:
                walk(y, depth + 1)
        elif isinstance(x, bool) or not isinstance(x, (int, float)):
            raise DataFormatError(f"--posterior = {src!r}: {what} holds {x!r:.40}, not a "
                                  "number")

    walk(obj, 0)
    try:
        with np.errstate(over="raise"):
            return np.asarray(obj, dtype=float)
    except (ValueError, OverflowError, FloatingPointError):
        raise DataFormatError(f"--posterior = {src!r}: {what} is not a regular array of "
                              "finite numbers") from None


def _names(obj: Any, what: str, src: str) -> list[str]:
    if not isinstance(obj, list) or not all(isinstance(n, str) and n.strip() for n in obj):
        raise DataFormatError(f"--posterior = {src!r}: {what} must be a list of non-empty "
                              f"names; got {obj!r:.60}")
    if len(set(obj)) != len(obj):
        raise DataFormatError(f"--posterior = {src!r}: {what} names a parameter twice "
                              f"({obj!r:.60})")
    return list(obj)


def _matrix(obj: Any, names: list[str], what: str, src: str) -> np.ndarray:
    if isinstance(obj, dict):
        order = _names(obj.get("names") or obj.get("param_names") or names, f"{what} names",
                       src)
        missing = [n for n in names if n not in order]
        if missing:
            raise DataFormatError(f"--posterior = {src!r}: {what} has no row for "
                                  f"{missing[0]!r}")
        mat = _numbers(obj.get("matrix"), what, src)
        if mat.shape != (len(order), len(order)):
            raise DataFormatError(f"--posterior = {src!r}: {what} has shape {mat.shape}, "
                                  f"expected ({len(order)}, {len(order)})")
        idx = [order.index(n) for n in names]
        return mat[np.ix_(idx, idx)]
    mat = _numbers(obj, what, src)
    if mat.shape != (len(names), len(names)):
        raise DataFormatError(f"--posterior = {src!r}: {what} has shape {mat.shape}, expected "
                              f"({len(names)}, {len(names)}) for {', '.join(names)}")
    return mat


def _fixed(fit: dict[str, Any], free: list[str], source: str) -> dict[str, float]:
    """The parameters the fit held fixed, with their values (``fixed`` and the flat keys)."""
    names = fit.get("fixed") or []
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise DataFormatError(f"--posterior = {source!r}: 'fixed' must be a list of names; "
                              f"got {names!r:.60}")
    out: dict[str, float] = {}
    for n in names:
        if n in free:
            continue
        v = fit.get(n)
        if v is None:
            raise DataFormatError(f"--posterior = {source!r}: the fit held {n!r} fixed but "
                                  "gives no value for it")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise DataFormatError(f"--posterior = {source!r}: fixed {n} = {v!r:.40} is not a "
                                  "finite number")
        out[NAME_MAP.get(n, n)] = float(v)
    return out


def _value(fit: dict[str, Any], name: str) -> float:
    names = list(fit.get("param_names") or [])
    vals = fit.get("values")
    if name in names and isinstance(vals, list) and len(vals) == len(names):
        return float(vals[names.index(name)])
    return float(fit[name])


def _joint(fit: dict[str, Any], source: str) -> Posterior | None:
    """The joint posterior of (θ1, θ2, free parameters) of a flow fit that carries one."""
    joint = fit.get("joint")
    if not (isinstance(joint, dict) and joint.get("param_names") and joint.get("covariance")):
        return None
    names = _names(joint["param_names"], "joint param_names", source)
    given = list(_numbers(joint.get("values") or [], "joint values", source).ravel())
    given = given[:len(names)]
    try:
        mean = np.array(given + [_value(fit, n) for n in names[len(given):]])
        cov = _matrix(joint["covariance"], names, "joint covariance", source)
    except (KeyError, TypeError, ValueError) as exc:
        raise DataFormatError(f"--posterior = {source!r}: the joint posterior lacks an "
                              f"entry ({exc})") from None
    mapped = tuple(NAME_MAP.get(n, n) for n in names)
    fixed = {k: v for k, v in _fixed(fit, names, source).items() if k not in mapped}
    return Posterior(mapped, mean, cov,
                     source=f"{source} (joint with the friction angles)", fixed=fixed)


def posterior_from_fit(fit: dict[str, Any], source: str = "fit", *,
                       joint: bool = True) -> Posterior:
    """The normal posterior of one fit result dictionary (see the module docstring).

    A flow fit with a ``joint`` block (θ1, θ2 propagated from the stopping fit, with their
    cross-covariance with I0, β, C_d; docs/fitting.md) gives that joint posterior unless
    ``joint`` is False.
    """
    if joint:
        post = _joint(fit, source)
        if post is not None:
            return post
    names = fit.get("param_names") or fit.get("free") or []
    if not names:
        raise DataFormatError(f"--posterior = {source!r}: the fit has no free parameter")
    names = _names(names, "param_names", source)
    values = fit.get("values")
    try:
        if isinstance(values, dict):
            mean = _numbers([values[n] for n in names], "values", source)
        elif isinstance(values, list) and len(values) == len(names):
            mean = _numbers(values, "values", source)
        else:
            mean = _numbers([fit[n] for n in names], "values", source)
        if fit.get("covariance") is not None:
            cov = _matrix(fit["covariance"], names, "covariance", source)
        else:
            if fit.get("correlation") is None:
                raise KeyError("correlation")
            std = _numbers([fit[f"{n}_std"] for n in names], "standard errors", source)
            corr = _matrix(fit["correlation"], names, "correlation", source)
            cov = corr * np.outer(std, std)
    except (KeyError, TypeError, ValueError) as exc:
        raise DataFormatError(f"--posterior = {source!r}: the fit lacks a value, standard "
                              f"error or covariance entry ({exc})") from None
    mapped = tuple(NAME_MAP.get(n, n) for n in names)
    if len(set(mapped)) != len(mapped):
        raise DataFormatError(f"--posterior = {source!r}: param_names name a parameter twice "
                              f"({', '.join(names)})")
    return Posterior(mapped, mean, cov, source=source, fixed=_fixed(fit, names, source))


def load_posterior(path: str | Path, fit: str | None = None) -> Posterior:
    """The posterior of the fit in ``path`` (``fit``: its key, e.g. ``flow_noninertial``).

    Without ``fit`` the inertial flow fit is taken when the file holds several.

    Raises
    ------
    DataFormatError
        The file is not JSON, holds no fit result, the named fit is absent, or its
        covariance is missing, non-finite or not positive definite.
    """
    src = str(path)
    text = read_text(path, "fit result (JSON)")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataFormatError(f"--posterior = {src!r} is not JSON ({exc.msg}, line "
                              f"{exc.lineno}); expected the JSON of `pillarflow fit flow "
                              "--json` or reproduce's fits.json") from None
    except RecursionError:
        raise DataFormatError(f"--posterior = {src!r} is nested too deeply to be a fit "
                              "result") from None
    if _depth(doc) > MAX_DEPTH:
        raise DataFormatError(f"--posterior = {src!r} is nested deeper than {MAX_DEPTH} "
                              "levels; a fit result is not")
    cands = _candidates(doc)
    if not cands:
        raise DataFormatError(f"--posterior = {src!r} is not a fit result (no fit with free "
                              "parameters); expected the JSON of `pillarflow fit flow --json` "
                              "or reproduce's fits.json")
    if fit is not None:
        if fit not in cands:
            raise DataFormatError(f"--posterior-fit = {fit!r} is not in {src!r}; fits there: "
                                  f"{', '.join(cands)}")
        key = fit
    else:
        named = [k for k in PREFERRED if isinstance(doc, dict) and k in doc]
        if named and named[0] not in cands:
            raise DataFormatError(f"--posterior = {src!r}: its {named[0]!r} fit has no free "
                                  "parameter (it failed); choose another fit explicitly with "
                                  f"--posterior-fit ({', '.join(cands)})")
        key = next((k for k in PREFERRED if k in cands), next(iter(cands)))
        if len(cands) > 1 and key != PREFERRED[0]:
            import warnings

            from ..errors import PillarflowWarning

            warnings.warn(f"--posterior = {src!r} holds {len(cands)} fits and no "
                          f"{PREFERRED[0]!r}; using {key!r} (name one with --posterior-fit)",
                          PillarflowWarning, stacklevel=2)
    return posterior_from_fit(cands[key], source=f"{src}:{key}")


MAX_DEPTH = 12
"""Deepest nesting of a posterior file (reproduce's fits.json is 4 levels deep)."""


def _depth(doc: Any) -> int:
    """Nesting depth of a JSON document, without recursion."""
    deepest, stack = 0, [(doc, 1)]
    while stack:
        x, d = stack.pop()
        deepest = max(deepest, d)
        if deepest > MAX_DEPTH:
            return deepest
        if isinstance(x, dict):
            stack.extend((v, d + 1) for v in x.values())
        elif isinstance(x, list):
            stack.extend((v, d + 1) for v in x)
    return deepest


__all__ = ["NAME_MAP", "load_posterior", "posterior_from_fit"]
