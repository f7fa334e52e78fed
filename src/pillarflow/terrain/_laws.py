"""The compiled scalar pieces of a friction law, as the terrain kernel takes them.

A law of the friction-law registry (``pillarflow.laws``, ``docs/architecture.md``) carries
them as ``law.KERNELS`` (``prefactor(p, h, gc, g)``, ``mu_dmu(p, h, s, a, chid)``,
``mu_static(p, h, chid)``, ``solve_fast(p, h, m, dt, gc, a, chid, beta, cd, s_guess) ->
(s, ok)`` and ``solve(mu_dmu, mu_static, p, h, m, dt, gc, a, chid, beta, cd, s_guess)``)
and ``law.kernel_params()`` (the classes of :mod:`pillarflow.transient.friction` are the
registry's).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from ..errors import ParameterError


class LawPieces(NamedTuple):
    prefactor: Any
    mu_dmu: Any
    mu_static: Any
    solve_fast: Any
    solve: Any
    params: np.ndarray
    name: str


def resolve_friction(friction):
    """A friction-law object from itself, a flow-preset name (``snow``, ``snow_salm``,
    ``glass_beads``, see :mod:`pillarflow.terrain.presets`) or a registered law name (with
    the registry's default parameters)."""
    if not isinstance(friction, str):
        return friction
    from .presets import PRESETS

    if friction in PRESETS:
        return PRESETS[friction].friction()
    from ..laws import law_names, make_law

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
    raise ParameterError(f"friction = {friction!r} is not a friction law of the registry "
                         "(pillarflow.laws: no KERNELS)")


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
