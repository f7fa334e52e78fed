"""The friction-law registry: declarations, registration, discovery and look-up.

A law is declared once, in its own module of :mod:`pillarflow.laws`, as a frozen dataclass
decorated with :func:`register_law` (see ``docs/architecture.md``, "Friction-law registry").
The class carries

- ``name`` and ``title``;
- ``PARAMS``: the named parameters (:class:`Param`: public name with its unit, help,
  default, valid range, and how it maps to a field of the dataclass);
- the vectorised NumPy physics (methods ``mu``, ``dmu_dspeed``, ``mu_static``);
- ``KERNELS``: its compiled scalar pieces (:class:`LawKernels`);
- ``kernel_params()``: the float64 parameter vector the pieces read;
- ``steady_speed(...)``: the steady uniform speed.

The registry imports every module of the package on first look-up (:func:`law_names`,
:func:`get_law`, :func:`make_law`), so a new law is one new module and nothing else.
"""

from __future__ import annotations

import importlib
import math
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple

import numpy as np

from .._validate import check_range, scalar
from ..errors import ParameterError
from ..params import PAPER, ModelParams


class LawKernels(NamedTuple):
    """The compiled scalar pieces of a law (signatures in ``docs/architecture.md``).

    ``prefactor(p, h, gc, g) -> a``; ``mu_dmu(p, h, s, a, chid) -> (μ, ∂μ/∂s)``;
    ``mu_static(p, h, chid) -> μ_s``; ``solve_fast(p, h, m, dt, gc, a, chid, beta, cd,
    s_guess) -> (s, ok)``; ``solve(mu_dmu, mu_static, p, h, m, dt, gc, a, chid, beta, cd,
    s_guess) -> s``; ``solve_row(p, hn, mx, my, u_old, v_old, chid, fac, ok, n, h_dry, dt,
    gc, g, beta, cd) -> n_left``: ``solve_fast`` over a row.
    """

    prefactor: Callable
    mu_dmu: Callable
    mu_static: Callable
    solve_fast: Callable
    solve: Callable
    solve_row: Callable


#: a default read from the model parameters: ``ModelParams.to_dict()[name]``
FROM_MODEL = "from ModelParams"


def _identity(x: float) -> float:
    return x


@dataclass(frozen=True, slots=True)
class Param:
    """A named parameter of a friction law.

    Parameters
    ----------
    name : str
        Public name, with its unit (``xi_m_s2``, ``delta_deg``): the keyword of
        :func:`make_law`, the CLI flag ``--xi-m-s2``, the JSON key.
    unit : str
        Unit, for help texts (``"1"`` for a pure number).
    help : str
        One line: the symbol and meaning.
    default : float, callable or FROM_MODEL
        A number, a function of :class:`~pillarflow.params.ModelParams`, or
        :data:`FROM_MODEL` (the model parameter of the same name, e.g. ``theta1_deg``).
    low, high : float
        Valid range, with ``low_inclusive`` / ``high_inclusive``.
    field : str, optional
        The dataclass field holding the value (default: ``name``).
    to_field, from_field : callable
        Conversion of the public value to the field (e.g. degrees → tan) and back.
    model_field : callable, optional
        The field's default read directly from the model parameters (e.g.
        ``lambda mp: mp.friction.mu1``), so that a default law carries exactly the model's
        value (no round trip through the public unit).
    """

    name: str
    unit: str
    help: str
    default: Any
    low: float = -math.inf
    high: float = math.inf
    low_inclusive: bool = False
    high_inclusive: bool = False
    field: str | None = None
    to_field: Callable[[float], float] = _identity
    from_field: Callable[[float], float] = _identity
    model_field: Callable[[ModelParams], float] | None = None

    @property
    def attr(self) -> str:
        return self.field or self.name

    def default_for(self, params: ModelParams) -> float:
        """The default value for the model parameters ``params``."""
        if isinstance(self.default, str) and self.default == FROM_MODEL:
            return float(params.to_dict()[self.name])
        if callable(self.default):
            return float(self.default(params))
        return float(self.default)

    def check(self, value: Any) -> float:
        """``value`` as a float, or a ParameterError naming the parameter and its range."""
        v = float(check_range(self.name, scalar(self.name, value), self.low, self.high,
                              low_inclusive=self.low_inclusive,
                              high_inclusive=self.high_inclusive))
        return v

    def describe(self, params: ModelParams = PAPER) -> str:
        """Help text: meaning, unit, default and valid range."""
        lo = "[" if self.low_inclusive else "("
        hi = "]" if self.high_inclusive else ")"
        rng = f"{lo}{self.low:g}, {self.high:g}{hi}".replace("inf", "∞")
        return (f"{self.help} [{self.unit}], default {self.default_for(params):g}, "
                f"valid {rng}")


class FrictionLawBase:
    """Behaviour shared by the registered law classes (frozen dataclasses)."""

    name: ClassVar[str]
    title: ClassVar[str]
    PARAMS: ClassVar[tuple[Param, ...]]
    KERNELS: ClassVar[LawKernels]

    def __post_init__(self) -> None:
        for p in self.PARAMS:
            p.check(p.from_field(getattr(self, p.attr)))

    @classmethod
    def param_names(cls) -> tuple[str, ...]:
        return tuple(p.name for p in cls.PARAMS)

    @classmethod
    def from_values(cls, params: ModelParams = PAPER, **values: Any) -> FrictionLawBase:
        """The law from public parameter values; missing ones take their defaults for
        ``params``. Unknown names and out-of-range values raise ParameterError."""
        unknown = sorted(set(values) - set(cls.param_names()))
        if unknown:
            raise ParameterError(
                f"{unknown[0]!r} is not a parameter of the friction law {cls.name!r}; "
                f"valid parameters: {', '.join(cls.param_names()) or '(none)'}")
        fields = {}
        for p in cls.PARAMS:
            v = values.get(p.name)
            if v is None and p.model_field is not None:
                fields[p.attr] = float(p.model_field(params))
                continue
            v = p.default_for(params) if v is None else v
            fields[p.attr] = p.to_field(p.check(v))
        return cls(**fields)

    def values(self) -> dict[str, float]:
        """The public parameter values (the inverse of :meth:`from_values`)."""
        return {p.name: float(p.from_field(getattr(self, p.attr))) for p in self.PARAMS}

    def kernel_params(self) -> np.ndarray:  # pragma: no cover - every law defines it
        """The law's parameter vector for the compiled pieces: each law module defines it."""
        raise TypeError(f"friction law {type(self).__name__} does not define kernel_params(); "
                        "every registered law must (see docs/architecture.md, Adding a law)")


_REGISTRY: dict[str, type] = {}
_DISCOVERED = False
_PIECES = LawKernels._fields


def register_law(cls: type) -> type:
    """Class decorator: add a law class to the registry (checks its declaration)."""
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name.isidentifier():
        raise TypeError(f"law class {cls.__qualname__} needs a 'name' identifier")
    if name in _REGISTRY and _REGISTRY[name] is not cls:
        raise TypeError(f"friction law {name!r} is registered twice")
    kernels = getattr(cls, "KERNELS", None)
    if not isinstance(kernels, LawKernels):
        raise TypeError(f"friction law {name!r}: KERNELS must be a LawKernels")
    for piece in _PIECES:
        if not hasattr(getattr(kernels, piece), "py_func"):
            raise TypeError(f"friction law {name!r}: KERNELS.{piece} is not numba-jitted")
    for attr in ("PARAMS", "title", "mu", "dmu_dspeed", "mu_static", "kernel_params",
                 "steady_speed"):
        if not hasattr(cls, attr):
            raise TypeError(f"friction law {name!r} lacks {attr!r}")
    _REGISTRY[name] = cls
    return cls


def _discover() -> None:
    global _DISCOVERED
    if _DISCOVERED:
        return
    from . import __path__ as pkg_path

    for mod in pkgutil.iter_modules(pkg_path):
        if not mod.name.startswith("_") and mod.name != "registry":
            importlib.import_module(f"{__package__}.{mod.name}")
    _DISCOVERED = True


def law_names() -> tuple[str, ...]:
    """Names of every registered friction law, sorted."""
    _discover()
    return tuple(sorted(_REGISTRY))


def get_law(name: str) -> type:
    """The law class registered as ``name`` (ParameterError listing the valid names)."""
    _discover()
    key = name.strip().lower() if isinstance(name, str) else name
    if key not in _REGISTRY:
        raise ParameterError(f"friction = {name!r} is not valid; valid choices: "
                             f"{', '.join(law_names())}")
    return _REGISTRY[key]


def parse_law_spec(spec: str) -> tuple[str, dict[str, float]]:
    """``"voellmy:mu=0.2,xi_m_s2=1000"`` → ``("voellmy", {"mu": 0.2, "xi_m_s2": 1000.0})``.

    A law spec is the law name, optionally followed by ``:`` and comma-separated
    ``parameter=value`` pairs (public parameter names); it is how a law with its parameters
    travels as one string (a config field, a NetCDF attribute). The name is checked against
    the registry; the values are checked when the law is built.
    """
    if not isinstance(spec, str):
        raise ParameterError(f"friction = {spec!r} is not valid; valid choices: "
                             f"{', '.join(law_names())}")
    name, _, rest = spec.partition(":")
    cls = get_law(name)
    values: dict[str, float] = {}
    for item in filter(None, (t.strip() for t in rest.split(","))):
        key, eq, text = item.partition("=")
        try:
            values[key.strip()] = float(text)
        except ValueError:
            raise ParameterError(
                f"friction = {spec!r}: {item!r} is not 'parameter=number'; parameters of "
                f"{cls.name}: {', '.join(cls.param_names())}") from None
        if not eq:
            raise ParameterError(f"friction = {spec!r}: {item!r} is not 'parameter=number'")
    return cls.name, values


def format_law_spec(name: str, values: dict[str, float]) -> str:
    """The law spec of :func:`parse_law_spec` (``name`` alone without values)."""
    if not values:
        return name
    return name + ":" + ",".join(f"{k}={float(v)!r}" for k, v in sorted(values.items()))


def make_law(name: str, params: ModelParams = PAPER, **values: Any) -> FrictionLawBase:
    """An instance of law ``name`` with public parameter values (defaults for ``params``).

    ``name`` may be a law spec ``"name:param=value,..."`` (:func:`parse_law_spec`); keyword
    values then override the spec's.

    Examples
    --------
    >>> law = make_law("voellmy", mu=0.2, xi_m_s2=1000.0)
    >>> law.values()
    {'mu': 0.2, 'xi_m_s2': 1000.0}
    """
    base, spec_values = parse_law_spec(name)
    return get_law(base).from_values(params, **{**spec_values, **values})
