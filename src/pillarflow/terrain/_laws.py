"""The compiled scalar pieces of a friction law, as the terrain kernel takes them.

A law of the friction-law registry (``pillarflow.laws``, ``docs/architecture.md``) carries
them as ``law.KERNELS`` (``prefactor(p, h, gc, g)``, ``mu_dmu(p, h, s, a, chid)``,
``mu_static(p, h, chid)``, ``solve_fast(p, h, m, dt, gc, a, chid, beta, cd, s_guess) ->
(s, ok)`` and ``solve(mu_dmu, mu_static, p, h, m, dt, gc, a, chid, beta, cd, s_guess)``)
and ``law.kernel_params()``. A law object of :mod:`pillarflow.transient.friction` without them
(``kernel_spec()`` only) is served by the adapters below, which call the transient solver's
scalar functions with the law code stored in slot 0 of the parameter vector.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from ..errors import ParameterError
from ..transient import numerics_numba as tnb

try:  # the registry's deterministic-identity decorator (disk cache of the kernels)
    from ..laws._kernels import law_kernel as _piece
except ImportError:  # pragma: no cover - before the registry lands
    def _piece(fn):
        return njit(cache=True, error_model="numpy")(fn)


class LawPieces(NamedTuple):
    prefactor: Any
    mu_dmu: Any
    mu_static: Any
    solve_fast: Any
    solve: Any
    params: np.ndarray
    name: str


@_piece
def _adapt_prefactor(p, h, gc, g):
    return tnb._lfac(int(p[0]), p[1], p[2], p[3], p[4], p[5], h, gc, g)


@_piece
def _adapt_mu_dmu(p, h, s, a, chid):
    return tnb._mu(int(p[0]), p[1], p[2], p[3], p[4], p[5], h, s, a, chid)


@_piece
def _adapt_mu_static(p, h, chid):
    return tnb._mus(int(p[0]), p[1], p[2], p[3], p[4], p[5], h, chid)


@_piece
def _adapt_solve_fast(p, h, m, dt, gc, a, chid, beta, cd, s_guess):
    return 0.0, False


@_piece
def _adapt_solve(mu_dmu, mu_static, p, h, m, dt, gc, a, chid, beta, cd, s_guess):
    return tnb._fspeed(int(p[0]), p[1], p[2], p[3], p[4], p[5], h, m, dt, gc, a, chid, beta,
                       cd, s_guess)


def resolve_friction(friction):
    """A friction-law object from itself, a flow-preset name (``snow``, ``snow_salm``,
    ``glass_beads``, see :mod:`pillarflow.terrain.presets`) or a registered law name (with
    the registry's default parameters)."""
    if not isinstance(friction, str):
        return friction
    from .presets import PRESETS

    if friction in PRESETS:
        return PRESETS[friction].friction()
    try:
        from ..laws import law_names, make_law
    except ImportError:  # pragma: no cover - before the registry lands
        names: tuple[str, ...] = ()
    else:
        names = law_names()
        if friction in names:
            return make_law(friction)
    raise ParameterError(f"friction = {friction!r} is not a friction law or preset; valid "
                         f"choices: {', '.join((*PRESETS, *names))}")


def law_pieces(friction) -> LawPieces:
    """The scalar pieces and parameter vector of a friction law (object or name)."""
    friction = resolve_friction(friction)
    name = str(getattr(friction, "name", type(friction).__name__))
    kernels = getattr(friction, "KERNELS", None)
    if kernels is not None:
        p = np.ascontiguousarray(friction.kernel_params(), dtype=float)
        return LawPieces(kernels.prefactor, kernels.mu_dmu, kernels.mu_static,
                         kernels.solve_fast, kernels.solve, p, name)
    spec = getattr(friction, "kernel_spec", None)
    if spec is None:
        raise ParameterError(f"friction = {friction!r} is not a friction law (no KERNELS or "
                             "kernel_spec)")
    kind, p = spec()
    # the adapters read the law code from slot 0 and up to five parameters after it
    padded = np.zeros(6)
    padded[0] = int(kind)
    padded[1:1 + len(p)] = np.asarray(p, dtype=float)
    return LawPieces(_adapt_prefactor, _adapt_mu_dmu, _adapt_mu_static, _adapt_solve_fast,
                     _adapt_solve, padded, name)


def voellmy_coulomb_values(friction) -> tuple[float, float] | None:
    """(μ, ξ [m/s²]) of a Voellmy law, (μ, inf) of a Coulomb law, None otherwise."""
    friction = resolve_friction(friction)
    name = str(getattr(friction, "name", ""))
    if name == "voellmy":
        mu = getattr(friction, "mu_coulomb", getattr(friction, "mu", None))
        return float(mu), float(friction.xi_m_s2)
    if name == "coulomb":
        delta = getattr(friction, "delta_rad", None)
        if delta is None:
            delta = np.radians(friction.delta_deg)
        return float(np.tan(delta)), float("inf")
    return None
