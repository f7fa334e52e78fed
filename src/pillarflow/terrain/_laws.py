"""The compiled scalar pieces of a friction law, as the terrain kernel takes them.

A law of the friction-law registry (``pillarflow.laws``, ``docs/architecture.md``) carries
them as ``law.KERNELS`` (``prefactor, mu_dmu, mu_static, solve_fast, solve``) and
``law.kernel_params()``. A law object of :mod:`pillarflow.transient.friction` without them
(``kernel_spec()`` only) is served by the adapters below, one set per law code, which call
the transient solver's scalar functions.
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
    solve: Any
    params: np.ndarray
    name: str


def _make(kind: int):
    # one module-level set per law code (the code is a compile-time constant)
    def prefactor(p, h, gc, g):
        return tnb.law_factor(kind, p, h, gc, g)

    def mu_dmu(p, h, s, a, chid):
        return tnb.mu_law_f(kind, p, h, s, a, chid)

    def mu_static(p, h, chid):
        return tnb.mu_static(kind, p, h, chid)

    def solve(p, h, m, dt, gc, a, chid, beta, cd, s_guess):
        p0, p1, p2, p3, p4 = tnb._unpack(p)
        return tnb._fspeed(kind, p0, p1, p2, p3, p4, h, m, dt, gc, a, chid, beta, cd,
                           s_guess)

    for fn in (prefactor, mu_dmu, mu_static, solve):
        fn.__qualname__ = f"kind{kind}_{fn.__name__}"
    return tuple(_piece(fn) for fn in (prefactor, mu_dmu, mu_static, solve))


_ADAPTERS: dict[int, tuple] = {}


def law_pieces(friction) -> LawPieces:
    """The scalar pieces and parameter vector of a friction law object."""
    name = str(getattr(friction, "name", type(friction).__name__))
    kernels = getattr(friction, "KERNELS", None)
    if kernels is not None:
        p = np.ascontiguousarray(friction.kernel_params(), dtype=float)
        return LawPieces(kernels.prefactor, kernels.mu_dmu, kernels.mu_static, kernels.solve,
                         p, name)
    spec = getattr(friction, "kernel_spec", None)
    if spec is None:
        raise ParameterError(f"friction = {friction!r} is not a friction law (no KERNELS or "
                             "kernel_spec)")
    kind, p = spec()
    kind = int(kind)
    if kind not in _ADAPTERS:
        _ADAPTERS[kind] = _make(kind)
    pre, mud, mus, sol = _ADAPTERS[kind]
    return LawPieces(pre, mud, mus, sol, np.ascontiguousarray(p, dtype=float), name)


def voellmy_coulomb_values(friction) -> tuple[float, float] | None:
    """(μ, ξ [m/s²]) of a Voellmy law, (μ, inf) of a Coulomb law, None otherwise."""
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
