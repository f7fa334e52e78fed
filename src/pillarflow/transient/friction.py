"""Basal friction laws of the transient solver: the registry's laws under their old names.

Every law is declared once in :mod:`pillarflow.laws` (one module per law, registered by
name). This module keeps the names the solver, the scenarios and the tests import:
the :class:`FrictionLaw` protocol, the law classes, :func:`make_friction`,
:class:`FrictionName` and :data:`FRICTION_LAWS` (both generated from the registry).
"""

from __future__ import annotations

import enum
from typing import Any, Protocol

import numpy as np

from ..errors import ParameterError
from ..laws import LawKernels, get_law, law_names, parse_law_spec
from ..laws.coulomb import CoulombFriction
from ..laws.mu_i import MuIFriction
from ..laws.pouliquen_forterre import PouliquenForterreFriction
from ..laws.voellmy import VoellmyFriction
from ..params import PAPER, ModelParams

__all__ = ["FRICTION_LAWS", "CoulombFriction", "FrictionLaw", "FrictionName", "MuIFriction",
           "PouliquenForterreFriction", "VoellmyFriction", "make_friction"]


class FrictionLaw(Protocol):
    """What the solver needs from a basal friction law (see :mod:`pillarflow.laws`)."""

    name: str
    KERNELS: LawKernels

    def mu(self, h_m: np.ndarray, speed_m_s: np.ndarray, *, theta_rad: float, g_m_s2: float,
           chi_d: np.ndarray) -> np.ndarray: ...

    def dmu_dspeed(self, h_m: np.ndarray, speed_m_s: np.ndarray, *, theta_rad: float,
                   g_m_s2: float, chi_d: np.ndarray) -> np.ndarray: ...

    def mu_static(self, h_m: np.ndarray, *, chi_d: np.ndarray) -> np.ndarray: ...

    def kernel_params(self) -> np.ndarray: ...


class _LawName(str, enum.Enum):
    @classmethod
    def parse(cls, name: str | enum.Enum) -> enum.Enum:
        """The member named ``name``; ParameterError listing the valid choices."""
        if isinstance(name, cls):
            return name
        if not isinstance(name, str):
            raise ParameterError(f"friction = {name!r} is not valid; valid choices: "
                                 f"{', '.join(m.value for m in cls)}")
        name_part, values = parse_law_spec(name)
        if values:
            get_law(name_part).from_values(PAPER, **values)  # the values are checked here
        return cls(name_part)


FrictionName = _LawName("FrictionName", [(n.upper(), n) for n in law_names()],
                        module=__name__)
"""Names of the registered friction laws (generated from :func:`pillarflow.laws.law_names`)."""

FRICTION_LAWS = {m.value: m for m in FrictionName}
"""Registry of law names (for tests that run over all of them)."""


def make_friction(
    name: str | enum.Enum,
    params: ModelParams = PAPER,
    *,
    coulomb_delta_deg: float | None = None,
    voellmy_mu_coulomb: float | None = None,
    voellmy_xi_m_s2: float | None = None,
    beta_pf: float | None = None,
    shift_theta1_with_chi: bool = False,
    **law_values: Any,
) -> FrictionLaw:
    """Build a friction law by name, with defaults taken from ``params``.

    ``name`` is a law name or a law spec ``"voellmy:mu=0.2,xi_m_s2=1000"``
    (:func:`pillarflow.laws.parse_law_spec`: how a law with its parameters travels as one
    string, e.g. ``LabConfig.friction``). ``law_values`` are the law's public parameters
    (``Param`` names of the registry, e.g. ``mu=0.2, xi_m_s2=1000`` for Voellmy). The
    keywords ``coulomb_delta_deg``, ``voellmy_mu_coulomb``, ``voellmy_xi_m_s2``,
    ``beta_pf`` and ``shift_theta1_with_chi``
    (θ1 of Pouliquen–Forterre shifted with χ by the model's α) are the older spellings.
    Coulomb and Voellmy default to μ = tan θ1 of the parameters (the friction of a layer
    near arrest); Voellmy's ξ defaults to 1000 m/s² (a common avalanche-code value).
    """
    key = name.value if isinstance(name, enum.Enum) else name
    base, spec_values = parse_law_spec(key)
    cls = get_law(base)
    legacy = {"coulomb": {"delta_deg": coulomb_delta_deg},
              "voellmy": {"mu": voellmy_mu_coulomb, "xi_m_s2": voellmy_xi_m_s2},
              "pouliquen_forterre": {
                  "beta_pf": beta_pf,
                  "alpha_theta1": params.stopping.alpha if shift_theta1_with_chi else None}}
    values = dict(spec_values)
    values.update({k: v for k, v in legacy.get(cls.name, {}).items() if v is not None})
    values.update({k: v for k, v in law_values.items() if v is not None})
    return cls.from_values(params, **values)
