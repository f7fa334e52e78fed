"""The friction angles θ1, θ2 handed to the flow fits, with their uncertainty.

The paper fixes θ1 (of the bare incline) and θ2 in its flow fits at the values of the
stopping fit (arXiv:2303.01617, Sec. III). Those values are uncertain, and the flow
parameters I0, β, C_d inherit that uncertainty. A :class:`FrictionAngles` carries
(θ1, θ2), their 2 × 2 covariance [deg²] and, optionally, joint samples (e.g. the stopping
fit's bootstrap). The flow fits propagate it through both routes of ``docs/fitting.md``:

* the covariance adds S Σ_θ Sᵀ, where S = ∂(I0, β, C_d)/∂(θ1, θ2) at the optimum (implicit
  function theorem on the normal equations, the I0 stage chained into the drag stage);
* every bootstrap resample refits with its own (θ1, θ2): a row of ``samples_deg`` when
  given, else a draw of N((θ1, θ2), Σ_θ).

The stopping and the flow measurements are independent, so the two contributions add.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ParameterError
from .results import StoppingFitResult, theta1_name


def _frozen(a: np.ndarray | None) -> np.ndarray | None:
    if a is not None:
        a = np.array(a, dtype=float)
        a.setflags(write=False)
    return a


@dataclass(frozen=True)
class FrictionAngles:
    """θ1 (bare incline), θ2 [deg] with their covariance, for the flow fits.

    Attributes
    ----------
    theta1_deg, theta2_deg : float
        The values the flow fits hold fixed [deg].
    cov_deg2 : ndarray
        Covariance of (θ1, θ2) [deg²], shape (2, 2).
    samples_deg : ndarray or None
        Joint samples of (θ1, θ2), shape (n, 2), drawn by the bootstrap (else Gaussian).
    source : str
        Where the angles come from (for the fit's output).
    """

    theta1_deg: float
    theta2_deg: float
    cov_deg2: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)))
    samples_deg: np.ndarray | None = None
    source: str = ""

    def __post_init__(self) -> None:
        cov = np.asarray(self.cov_deg2, dtype=float)
        if cov.shape != (2, 2) or not np.all(np.isfinite(cov)):
            raise ParameterError(f"cov_deg2 = {cov.tolist()!r} must be a finite 2 x 2 matrix")
        cov = 0.5 * (cov + cov.T)
        if np.any(np.linalg.eigvalsh(cov) < -1e-12 * max(1.0, float(np.abs(cov).max()))):
            raise ParameterError(f"cov_deg2 = {cov.tolist()!r} is not positive semi-definite")
        object.__setattr__(self, "cov_deg2", _frozen(cov))
        if self.samples_deg is not None:
            s = np.asarray(self.samples_deg, dtype=float)
            if s.ndim != 2 or s.shape[1] != 2:
                raise ParameterError(f"samples_deg has shape {s.shape}; expected (n, 2)")
            s = s[np.all(np.isfinite(s), axis=1)]
            object.__setattr__(self, "samples_deg", _frozen(s) if s.shape[0] >= 2 else None)
        for name in ("theta1_deg", "theta2_deg"):
            v = float(getattr(self, name))
            if not 0.0 < v < 90.0:
                raise ParameterError(f"{name} = {v!r} is out of range; valid range: 0 < "
                                     f"{name} < 90")

    @classmethod
    def from_std(cls, theta1_deg: float, theta2_deg: float, theta1_std_deg: float = 0.0,
                 theta2_std_deg: float = 0.0, correlation: float = 0.0) -> FrictionAngles:
        """Angles with standard deviations [deg] and their correlation (Gaussian draws)."""
        for name, v in (("theta1_std_deg", theta1_std_deg), ("theta2_std_deg", theta2_std_deg)):
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(f"{name} = {v!r} is out of range; valid range: >= 0")
        if not -1.0 <= correlation <= 1.0:
            raise ParameterError(f"correlation = {correlation!r} is out of range; valid "
                                 "range: -1 <= correlation <= 1")
        c = correlation * theta1_std_deg * theta2_std_deg
        return cls(float(theta1_deg), float(theta2_deg),
                   np.array([[theta1_std_deg**2, c], [c, theta2_std_deg**2]]),
                   source="given standard deviations")

    @classmethod
    def from_stopping_fit(cls, result: StoppingFitResult) -> FrictionAngles:
        """θ1(χ = 0) and θ2 of a stopping fit, with their covariance and bootstrap samples.

        With χ = 0 stopping data, θ1 is the per-density fit's θ1(χ = 0) (its joint
        covariance with θ2 and bootstrap rows); otherwise the linear law's intercept
        atan(tan θ1(0)) with its delta-method variance, uncorrelated with θ2.
        """
        per = result.per_density
        names = list(per.free_names)
        i2 = names.index("theta2_deg")
        cov = per.covariance
        samples = per.boot_samples
        n1 = theta1_name(0.0)
        if n1 in names:
            i1 = names.index(n1)
            t1 = per.value(n1)
            c = np.array([[cov[i1, i1], cov[i1, i2]], [cov[i2, i1], cov[i2, i2]]])
            s = None if samples is None else samples[:, [i1, i2]]
        elif result.linear_law is not None:
            law = result.linear_law
            tan0 = law.value("tan_theta1_0")
            t1 = math.degrees(math.atan(tan0))
            dt = math.degrees(1.0 / (1.0 + tan0**2))
            c = np.array([[law["tan_theta1_0"].std ** 2 * dt**2, 0.0], [0.0, cov[i2, i2]]])
            s = None
            if law.boot_samples is not None and samples is not None:
                th2 = samples[np.all(np.isfinite(samples[:, 2:]), axis=1), i2]
                m = min(th2.size, law.boot_samples.shape[0])
                s = np.column_stack([np.degrees(np.arctan(law.boot_samples[:m, 0])), th2[:m]])
        else:
            raise ParameterError("the stopping fit has no chi = 0 density and no linear law: "
                                 "theta1 of the bare incline is unknown")
        c = np.where(np.isfinite(c), c, 0.0)
        return cls(float(t1), per.value("theta2_deg"), c, s, source="stopping fit")

    @property
    def std_deg(self) -> tuple[float, float]:
        """Standard deviations of θ1 and θ2 [deg]."""
        return (math.sqrt(self.cov_deg2[0, 0]), math.sqrt(self.cov_deg2[1, 1]))

    @property
    def is_exact(self) -> bool:
        """True when no uncertainty is attached (nothing to propagate)."""
        return not np.any(self.cov_deg2) and self.samples_deg is None

    def draws(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 2) angles for the bootstrap: rows of ``samples_deg`` or Gaussian draws."""
        if self.samples_deg is not None:
            return self.samples_deg[rng.integers(0, self.samples_deg.shape[0], size=n)]
        mean = np.array([self.theta1_deg, self.theta2_deg])
        if not np.any(self.cov_deg2):
            return np.tile(mean, (n, 1))
        return rng.multivariate_normal(mean, self.cov_deg2, size=n, method="eigh")

    def to_dict(self) -> dict[str, Any]:
        s1, s2 = self.std_deg
        return {"theta1_deg": self.theta1_deg, "theta2_deg": self.theta2_deg,
                "theta1_std_deg": s1, "theta2_std_deg": s2,
                "param_names": ["theta1_deg", "theta2_deg"],
                "covariance": self.cov_deg2.tolist(),
                "bootstrap_draws": "samples" if self.samples_deg is not None else "gaussian",
                "source": self.source}
