"""Distributions of an ensemble's inputs and their seeded samples.

An ensemble's inputs are a list of independent *components*:

* :class:`Uniform` — a range ``NAME=LO:HI`` (``--vary``), uniform on [LO, HI];
* :class:`Choice` — a list ``NAME=a,b,c``, each value with probability 1/k (numbers or
  names such as a friction law);
* :class:`Posterior` — the joint posterior of a fit: a multivariate normal
  N(x̂, Σ) with the fit's best values x̂ and covariance Σ, so draws keep the parameters'
  correlations (Gauss–Newton approximation of the posterior, flat prior).

Every component maps columns of a matrix U of uniform numbers in (0, 1) to values; U is
drawn once for the whole ensemble (plain Monte Carlo, Latin hypercube or scrambled
Sobol' points from :mod:`scipy.stats.qmc`) from the seed, so member *i*'s inputs depend only
on (seed, N, method, i) and never on which worker ran it or in which order.

The normal block uses the inverse-CDF transform and the Cholesky factor L of Σ
(Σ = L Lᵀ):

.. math:: x = \\hat x + L\\,z, \\qquad z_j = \\Phi^{-1}(u_j),

so with independent u the draws have covariance Σ exactly in expectation.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats
from scipy.stats import qmc

from .._enums import parse_enum
from .._validate import strict_float
from ..errors import DataFormatError, ParameterError

_EPS = 1e-12


class Sampling(enum.Enum):
    """How the uniform matrix U is drawn."""

    RANDOM = "random"
    LHS = "lhs"
    SOBOL = "sobol"

    @classmethod
    def parse(cls, value: str | Sampling) -> Sampling:
        return parse_enum(cls, value, "sampling")


@dataclass(frozen=True)
class Uniform:
    """A parameter uniform on [low, high] (low < high, both finite)."""

    name: str
    low: float
    high: float

    def __post_init__(self) -> None:
        lo, hi = float(self.low), float(self.high)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ParameterError(f"--vary {self.name}={self.low}:{self.high}: the bounds must "
                                 "be finite numbers")
        if not lo < hi:
            raise ParameterError(
                f"--vary {self.name}={self.low:g}:{self.high:g} has no support: valid range "
                f"LO < HI (for a fixed value write {self.name}={self.low:g})")
        object.__setattr__(self, "low", lo)
        object.__setattr__(self, "high", hi)

    @property
    def names(self) -> tuple[str, ...]:
        return (self.name,)

    @property
    def dim(self) -> int:
        return 1

    def transform(self, u: np.ndarray) -> dict[str, np.ndarray]:
        """Values from uniform numbers, shape (n, 1)."""
        return {self.name: self.low + u[:, 0] * (self.high - self.low)}

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "kind": "uniform", "low": self.low, "high": self.high}


@dataclass(frozen=True)
class Choice:
    """A parameter taking one of ``values`` with equal probability."""

    name: str
    values: tuple[Any, ...]

    def __post_init__(self) -> None:
        vals = tuple(self.values)
        if not vals:
            raise ParameterError(f"--vary {self.name}= lists no value; give NAME=a,b,c")
        for v in vals:
            if isinstance(v, float) and not math.isfinite(v):
                raise ParameterError(f"--vary {self.name}: value {v!r} is not finite")
        object.__setattr__(self, "values", vals)

    @property
    def names(self) -> tuple[str, ...]:
        return (self.name,)

    @property
    def dim(self) -> int:
        return 1

    def transform(self, u: np.ndarray) -> dict[str, np.ndarray]:
        k = len(self.values)
        idx = np.minimum((u[:, 0] * k).astype(np.int64), k - 1)
        return {self.name: np.asarray(self.values, dtype=object)[idx]}

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "kind": "choice", "values": list(self.values)}


@dataclass(frozen=True)
class Posterior:
    """The joint normal posterior N(mean, cov) of fitted parameters.

    Parameters
    ----------
    names : sequence of str
        Parameter names as the scenarios know them (``beta``, ``cd``, ``i0``, ...).
    mean : array, shape (k,)
        Best-fit values.
    cov : array, shape (k, k)
        Covariance of the estimates (symmetric positive definite).
    source : str
        Where it came from (file and fit), for reports.
    fixed : dict of str to float
        Parameters the fit held fixed, with the values it was fitted with (``cd = 0`` of a
        non-inertial flow fit): every draw carries them, so a draw is never combined with
        another value (a default) of a parameter the fit did not free.
    """

    names: tuple[str, ...]
    mean: np.ndarray
    cov: np.ndarray
    source: str = ""
    fixed: dict[str, float] = field(default_factory=dict)
    chol: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        names = tuple(self.names)
        mean = np.asarray(self.mean, dtype=float).reshape(-1)
        cov = np.asarray(self.cov, dtype=float)
        k = len(names)
        if k == 0 or mean.shape != (k,) or cov.shape != (k, k):
            raise DataFormatError(f"posterior {self.source}: {k} names, mean of shape "
                                  f"{mean.shape} and covariance of shape {cov.shape} disagree")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(cov))):
            raise DataFormatError(f"posterior {self.source}: non-finite value or covariance "
                                  f"(parameters {', '.join(names)}); the fit did not determine "
                                  "every direction")
        if np.any(np.abs(cov) > 1e150) or np.any(np.abs(mean) > 1e150):
            raise DataFormatError(f"posterior {self.source}: a value or covariance entry of "
                                  f"{', '.join(names)} is beyond 1e150 in magnitude; valid: "
                                  "finite values a fit can give")
        if any(not isinstance(n, str) or not n.strip() for n in names):
            raise DataFormatError(f"posterior {self.source}: parameter names must be "
                                  f"non-empty text; got {list(names)!r:.80}")
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise DataFormatError(f"posterior {self.source}: parameter {dup!r} is named twice")
        fixed = {}
        for n, v in dict(self.fixed).items():
            if not isinstance(n, str) or n in names:
                raise DataFormatError(f"posterior {self.source}: fixed parameter {n!r} is "
                                      "also free, or not a name")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise DataFormatError(f"posterior {self.source}: fixed parameter {n} = "
                                      f"{v!r:.40} is not a finite number")
            fixed[n] = float(v)
        object.__setattr__(self, "fixed", fixed)
        cov = 0.5 * (cov + cov.T)
        try:
            chol = np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            raise DataFormatError(f"posterior {self.source}: the covariance of "
                                  f"{', '.join(names)} is not positive definite") from None
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "cov", cov)
        object.__setattr__(self, "chol", chol)

    @property
    def dim(self) -> int:
        return len(self.names)

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.diag(self.cov))

    @property
    def correlation(self) -> np.ndarray:
        s = self.std
        return self.cov / np.outer(s, s)

    def transform(self, u: np.ndarray) -> dict[str, np.ndarray]:
        z = stats.norm.ppf(np.clip(u, _EPS, 1 - _EPS))
        x = self.mean[None, :] + z @ self.chol.T
        out = {n: np.full(x.shape[0], v) for n, v in self.fixed.items()}
        out.update({n: x[:, j] for j, n in enumerate(self.names)})
        return out

    def keep_fixed(self, accepted: Sequence[str]) -> Posterior:
        """The posterior with only the fixed parameters in ``accepted`` (a scenario's
        inputs): a scenario that has no such input (the friction angles of a terrain run)
        cannot take them."""
        fixed = {k: v for k, v in self.fixed.items() if k in accepted}
        if fixed == self.fixed:
            return self
        return Posterior(self.names, self.mean, self.cov, source=self.source, fixed=fixed)

    def draw(self, n: int, seed: int) -> np.ndarray:
        """``n`` plain Monte-Carlo draws, shape (n, k) (convenience for design)."""
        u = np.random.default_rng(seed).random((n, self.dim))
        x = self.transform(u)
        return np.column_stack([x[k] for k in self.names])

    def marginal(self, names: Sequence[str]) -> Posterior:
        """The joint posterior of a subset of the parameters (the normal's marginal: the
        sub-vector of the mean and the sub-block of the covariance, exactly)."""
        names = tuple(names)
        dup = next((n for n in names if names.count(n) > 1), None)
        if dup is not None:
            raise ParameterError(f"--posterior-params names {dup!r} twice; give each "
                                 f"parameter once (valid: {', '.join(self.names)})")
        bad = [n for n in names if n not in self.names]
        if bad or not names:
            raise ParameterError(f"--posterior-params: {bad[0] if bad else '(none)'!r} is not "
                                 f"a parameter of the posterior; valid: {', '.join(self.names)}")
        idx = [self.names.index(n) for n in names]
        return Posterior(names, self.mean[idx], self.cov[np.ix_(idx, idx)],
                         source=f"{self.source}[{','.join(names)}]", fixed=self.fixed)

    def describe(self) -> dict[str, Any]:
        doc = {"kind": "posterior", "source": self.source, "names": list(self.names),
               "mean": self.mean.tolist(), "std": self.std.tolist(),
               "covariance": self.cov.tolist()}
        if self.fixed:
            doc["fixed"] = dict(self.fixed)
        return doc


Component = Uniform | Choice | Posterior


@dataclass(frozen=True)
class Sample:
    """A drawn design: the uniform matrix and the inputs of every member."""

    u: np.ndarray
    values: dict[str, np.ndarray]
    method: Sampling
    seed: int

    @property
    def n(self) -> int:
        return int(self.u.shape[0])

    def member(self, i: int) -> dict[str, Any]:
        """Inputs of member ``i`` as plain Python values."""
        out: dict[str, Any] = {}
        for k, v in self.values.items():
            x = v[i]
            out[k] = x.item() if isinstance(x, np.generic) else x
        return out


@dataclass(frozen=True)
class InputSpace:
    """Independent components of an ensemble's inputs (see the module docstring)."""

    components: tuple[Component, ...] = ()

    def __post_init__(self) -> None:
        comps = tuple(self.components)
        seen: set[str] = set()
        for c in comps:
            for n in (*c.names, *getattr(c, "fixed", {})):
                if n in seen:
                    raise ParameterError(f"parameter {n!r} is given twice (by --vary and/or "
                                         "the posterior); give it once")
                seen.add(n)
        object.__setattr__(self, "components", comps)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for c in self.components for n in c.names)

    @property
    def dim(self) -> int:
        return sum(c.dim for c in self.components)

    def transform(self, u: np.ndarray) -> dict[str, np.ndarray]:
        """Inputs from a uniform matrix of shape (n, dim)."""
        out: dict[str, np.ndarray] = {}
        j = 0
        for c in self.components:
            out.update(c.transform(u[:, j:j + c.dim]))
            j += c.dim
        return out

    def sample(self, n: int, seed: int, method: Sampling | str = Sampling.RANDOM) -> Sample:
        """``n`` members' inputs, reproducible from ``seed``."""
        n = check_members(n)
        seed = check_seed(seed)
        m = Sampling.parse(method)
        u = uniform_matrix(n, self.dim, seed, m)
        return Sample(u, self.transform(u), m, int(seed))

    def describe(self) -> list[dict[str, Any]]:
        return [c.describe() for c in self.components]


def check_members(n: Any) -> int:
    """The number of members, an integer >= 1."""
    try:
        k = int(n)
    except (TypeError, ValueError):
        raise ParameterError(f"members = {n!r} is not an integer; valid range: members >= 1"
                             ) from None
    if k != n or k < 1:
        raise ParameterError(f"members = {n!r} is out of range; valid range: members >= 1")
    return k


def check_seed(seed: Any) -> int:
    """The seed, an integer >= 0."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed = {seed!r} is out of range; valid range: an integer "
                             ">= 0")
    return int(seed)


def uniform_matrix(n: int, d: int, seed: int, method: Sampling) -> np.ndarray:
    """An (n, d) matrix of numbers in (0, 1): random, Latin hypercube or scrambled Sobol'.

    A Sobol' sequence is balanced only for n a power of two; other n are allowed (the
    first n points of the sequence).
    """
    if d == 0:
        return np.zeros((n, 0))
    if method is Sampling.RANDOM:
        u = np.random.default_rng(seed).random((n, d))
    elif method is Sampling.LHS:
        u = qmc.LatinHypercube(d, rng=np.random.default_rng(seed)).random(n)
    else:
        import warnings

        eng = qmc.Sobol(d, scramble=True, rng=np.random.default_rng(seed))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # balance needs n = 2^m
            u = eng.random(n)
    return np.clip(u, _EPS, 1 - _EPS)


def _number_or_name(text: str) -> Any:
    try:
        return strict_float(text)  # no 29_5 read as 295, no nan/inf
    except ValueError:
        t = text.strip()
        if t[:1] in tuple("+-.0123456789") or t.lower() in ("nan", "inf", "infinity"):
            raise ValueError(text) from None  # a number badly written, not a name
        return text.strip()


def parse_vary(text: str) -> Uniform | Choice:
    """Parse ``NAME=LO:HI`` (uniform range) or ``NAME=a,b,c`` (list; one value: fixed).

    Examples
    --------
    >>> parse_vary("beta=1.2:1.8")
    Uniform(name='beta', low=1.2, high=1.8)
    >>> parse_vary("friction=mu_i,coulomb").values
    ('mu_i', 'coulomb')
    >>> parse_vary("beta=2:1")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    pillarflow.errors.ParameterError: --vary beta=2:1 has no support: ...
    """
    name, sep, rest = text.partition("=")
    name, rest = name.strip(), rest.strip()
    if not sep or not name or not rest:
        raise ParameterError(f"--vary {text!r}: expected NAME=LO:HI or NAME=a,b,c")
    if ":" in rest:
        parts = rest.split(":")
        try:
            if len(parts) != 2:
                raise ValueError
            lo, hi = strict_float(parts[0]), strict_float(parts[1])
        except ValueError:
            raise ParameterError(f"--vary {text!r}: expected NAME=LO:HI with two numbers"
                                 ) from None
        return Uniform(name, lo, hi)
    try:
        vals = tuple(_number_or_name(v) for v in rest.split(","))
    except ValueError:
        raise ParameterError(f"--vary {text!r}: a listed value is not finite") from None
    if any(v == "" for v in vals):
        raise ParameterError(f"--vary {text!r}: an empty value in the list")
    return Choice(name, vals)


TEXT_INPUTS = ("friction", "forest_drag")
"""Inputs whose values are names (a friction law, a drag preset); every other is a number."""


def check_choice_types(space: InputSpace, scenario_inputs: Sequence[str]) -> None:
    """Refuse a list of names for a scenario input that takes numbers
    (``--vary theta_deg=steep,flat`` failed inside every member)."""
    for c in space.components:
        if isinstance(c, Choice) and c.name in scenario_inputs and c.name not in TEXT_INPUTS:
            bad = next((v for v in c.values if isinstance(v, str)), None)
            if bad is not None:
                raise ParameterError(f"--vary {c.name}=...: {bad!r} is not a number; "
                                     f"{c.name} takes numbers (names only for "
                                     f"{', '.join(TEXT_INPUTS)})")


def build_space(vary: Sequence[str | Component] = (), posterior: Posterior | None = None
                ) -> InputSpace:
    """An :class:`InputSpace` from ``--vary`` texts (or components) and a posterior."""
    comps: list[Component] = [parse_vary(v) if isinstance(v, str) else v for v in vary]
    if posterior is not None:
        comps.append(posterior)
    return InputSpace(tuple(comps))


__all__ = ["Choice", "InputSpace", "Posterior", "Sample", "Sampling", "Uniform",
           "build_space", "check_members", "check_seed", "parse_vary", "uniform_matrix"]
