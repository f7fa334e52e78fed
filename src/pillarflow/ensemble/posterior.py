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


def _matrix(obj: Any, names: list[str], what: str, src: str) -> np.ndarray:
    if isinstance(obj, dict):
        order = list(obj.get("names") or obj.get("param_names") or names)
        mat = np.asarray(obj.get("matrix"), dtype=float)
        idx = [order.index(n) for n in names]
        return mat[np.ix_(idx, idx)]
    mat = np.asarray(obj, dtype=float)
    if mat.shape != (len(names), len(names)):
        raise DataFormatError(f"--posterior = {src!r}: {what} has shape {mat.shape}, expected "
                              f"({len(names)}, {len(names)}) for {', '.join(names)}")
    return mat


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
    names = list(joint["param_names"])
    given = [float(v) for v in (joint.get("values") or [])][:len(names)]
    try:
        mean = np.array(given + [_value(fit, n) for n in names[len(given):]])
        cov = _matrix(joint["covariance"], names, "joint covariance", source)
    except (KeyError, TypeError, ValueError) as exc:
        raise DataFormatError(f"--posterior = {source!r}: the joint posterior lacks an "
                              f"entry ({exc})") from None
    return Posterior(tuple(NAME_MAP.get(n, n) for n in names), mean, cov,
                     source=f"{source} (joint with the friction angles)")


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
    names = list(fit.get("param_names") or fit.get("free") or [])
    if not names:
        raise DataFormatError(f"--posterior = {source!r}: the fit has no free parameter")
    values = fit.get("values")
    try:
        if isinstance(values, dict):
            mean = np.array([float(values[n]) for n in names])
        elif isinstance(values, list) and len(values) == len(names):
            mean = np.asarray(values, dtype=float)
        else:
            mean = np.array([float(fit[n]) for n in names])
        if fit.get("covariance") is not None:
            cov = _matrix(fit["covariance"], names, "covariance", source)
        else:
            std = np.array([float(fit[f"{n}_std"]) for n in names])
            corr = _matrix(fit["correlation"], names, "correlation", source)
            cov = corr * np.outer(std, std)
    except (KeyError, TypeError, ValueError) as exc:
        raise DataFormatError(f"--posterior = {source!r}: the fit lacks a value, standard "
                              f"error or covariance entry ({exc})") from None
    mapped = tuple(NAME_MAP.get(n, n) for n in names)
    return Posterior(mapped, mean, cov, source=source)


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
        key = next((k for k in PREFERRED if k in cands), next(iter(cands)))
    return posterior_from_fit(cands[key], source=f"{src}:{key}")


__all__ = ["NAME_MAP", "load_posterior", "posterior_from_fit"]
