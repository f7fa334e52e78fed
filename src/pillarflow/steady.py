"""Steady, uniform, depth-averaged flow through a forest (arXiv:2303.01617, Sec. III).

The balance per unit bed area, divided by ρ g h cos θ (paper Eq. 6):

.. math::
    \\tan\\theta - \\mu_b(I_b) - \\beta\\chi h D - C_d\\frac{\\chi D U^2}{g\\cos\\theta} = 0,
    \\qquad I_b = \\frac{5Ud}{2\\sqrt{\\phi g h^3\\cos\\theta}} .

With C_d = 0 it has the paper's closed form (Eq. 7); with C_d > 0 it is a cubic in U with
one positive root (solved exactly in :mod:`pillarflow._cubic`). Each point carries a
state: ``steady``, ``arrested`` (no positive root: the layer stops) or ``accelerating``
(no steady state: the driving exceeds the largest friction, possible only when C_d χ = 0).

Any registered friction law (:mod:`pillarflow.laws`) can replace μ_b(I_b): ``law=`` of
:func:`solve_steady`, ``friction=`` of :func:`predict`; each law solves its own balance
(``steady_speed``: closed form or an exact root, see ``docs/theory.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import _cubic
from ._jsonio import to_jsonable
from ._validate import as_float_array, broadcast_checked, check_range
from .errors import ParameterError
from .params import PAPER, PER_CM2, ModelParams, apply_overrides, check_params
from .physics import bagnold_inertial_number, forest_drag_per_area, mu_of_i

#: memory of one point of a steady solve: inputs, broadcast copies, outputs [bytes]
BYTES_PER_POINT = 200

STATE_NAMES = np.array(["steady", "arrested", "accelerating"])
"""State names indexed by the integer state codes of the kernel."""


@dataclass(frozen=True, slots=True)
class SteadySolution:
    """Steady states on a broadcast grid of points (arrays of one shape, SI units).

    Attributes
    ----------
    theta_rad, h_m, chi_m2 : ndarray
        The points (broadcast).
    U_m_s : ndarray
        Depth-averaged velocity U (0 when arrested, inf when accelerating).
    Q_tilde : ndarray
        Normalised flow rate Q̃ = U h / (g^{1/2} d^{3/2}).
    Q_kg_s : ndarray
        Mass flux ρ W h U for the width W of the parameters.
    Fr : ndarray
        Froude number U/√(g h cos θ).
    I_b : ndarray
        Basal inertial number.
    state_code : ndarray of int8
        0 steady, 1 arrested, 2 accelerating (see :data:`STATE_NAMES`).
    params : ModelParams
        The parameters used.
    """

    theta_rad: np.ndarray
    h_m: np.ndarray
    chi_m2: np.ndarray
    U_m_s: np.ndarray
    Q_tilde: np.ndarray
    Q_kg_s: np.ndarray
    Fr: np.ndarray
    I_b: np.ndarray
    state_code: np.ndarray
    params: ModelParams
    law: Any = None

    @property
    def state(self) -> np.ndarray:
        """State names (``steady``, ``arrested``, ``accelerating``) per point."""
        return STATE_NAMES[self.state_code]

    def residual(self) -> np.ndarray:
        """Balance residual of Eq. 6 at every steady point (NaN elsewhere)."""
        return balance_residual(self.U_m_s, self.h_m, theta_rad=self.theta_rad,
                                chi_m2=self.chi_m2, params=self.params,
                                where=self.state_code == _cubic.STEADY, law=self.law)


def balance_residual(
    velocity_m_s: ArrayLike,
    thickness_m: ArrayLike,
    *,
    theta_rad: ArrayLike,
    chi_m2: ArrayLike,
    params: ModelParams = PAPER,
    where: ArrayLike | None = None,
    law: Any = None,
) -> np.ndarray:
    """Left-hand side of the dimensionless balance (paper Eq. 6), zero at steady state.

    .. math:: r = \\tan\\theta - \\mu_b(I_b) - \\beta\\chi h D
              - C_d\\chi D U^2/(g\\cos\\theta)

    With a friction ``law`` of :mod:`pillarflow.laws`, μ_b is that law's vectorised μ(h, U).
    """
    p = params
    g = p.setup.g_m_s2
    theta = np.asarray(theta_rad, dtype=float)
    u = np.asarray(velocity_m_s, dtype=float)
    h = np.asarray(thickness_m, dtype=float)
    chi = np.asarray(chi_m2, dtype=float)
    with np.errstate(invalid="ignore", over="ignore"):  # inf (accelerating) is masked below
        return _residual(u, h, theta, chi, p, g, where, law)


def _residual(u, h, theta, chi, p, g, where, law):
    """The residual of :func:`balance_residual` on arrays."""
    i_b = bagnold_inertial_number(u, h, theta_rad=theta, grain_diameter_m=p.grains.diameter_m,
                                  phi=p.grains.phi, g_m_s2=g)
    if law is None:
        mu_b = mu_of_i(i_b, mu1=p.friction.mu1, mu2=p.friction.mu2, i0=p.friction.i0)
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            mu_b = law.mu(h, u, theta_rad=theta, g_m_s2=g,
                          chi_d=chi * p.drag.pillar_diameter_m)
    drag = forest_drag_per_area(h, u, chi_m2=chi, theta_rad=theta, beta=p.drag.beta,
                                cd=p.drag.cd, rho_kg_m3=p.grains.rho_bulk_kg_m3,
                                pillar_diameter_m=p.drag.pillar_diameter_m, g_m_s2=g)
    with np.errstate(invalid="ignore"):
        r = np.tan(theta) - mu_b - drag / (p.grains.rho_bulk_kg_m3 * g * h * np.cos(theta))
    if where is not None:
        r = np.where(where, r, np.nan)
    return r


def solve_steady(
    theta_rad: ArrayLike,
    h_m: ArrayLike,
    chi_m2: ArrayLike = 0.0,
    *,
    params: ModelParams = PAPER,
    law: Any = None,
) -> SteadySolution:
    """Steady uniform solution at every (θ, h, χ), broadcast together, in SI units.

    Parameters
    ----------
    theta_rad : array_like
        Slope θ [rad], 0 < θ < π/2.
    h_m : array_like
        Layer thickness h [m], > 0.
    chi_m2 : array_like
        Pillar density χ [m⁻²], 0 ≤ χ < 1/D².
    params : ModelParams
        Grains, friction, drag and setup (default: the paper's lab, :data:`PAPER`).
    law : friction law of :mod:`pillarflow.laws`, optional
        Basal friction in place of the μ(I) of ``params`` (its ``steady_speed``); the forest
        drag and the grains (for Q̃, I_b) still come from ``params``.

    Returns
    -------
    SteadySolution

    Examples
    --------
    >>> import math
    >>> sol = solve_steady(math.radians(29.5), 10 * 450e-6, 0.0)
    >>> round(float(sol.Q_tilde), 3), str(sol.state)
    (28.518, 'steady')
    """
    check_params(params)
    theta = check_range("theta_rad", theta_rad, 0.0, np.pi / 2)
    h = check_range("h_m", h_m, 0.0)
    big_d = params.drag.pillar_diameter_m
    chi = check_range("chi_m2", chi_m2, 0.0, 1.0 / big_d**2, low_inclusive=True)
    broadcast_checked((("theta_rad", theta), ("h_m", h), ("chi_m2", chi)),
                      bytes_per_element=BYTES_PER_POINT, what="solve_steady")
    theta_b, h_b, chi_b = np.broadcast_arrays(theta, h, chi)
    if law is not None:
        return _solve_steady_law(theta_b, h_b, chi_b, params, law)
    shape = theta_b.shape
    flat = [np.ascontiguousarray(a, dtype=float).reshape(-1) for a in (theta_b, h_b, chi_b)]
    n = flat[0].size
    u, q_tilde, q_kg_s, fr_num, i_b = (np.empty(n) for _ in range(5))
    code = np.empty(n, dtype=np.int8)
    fr = params.friction
    gr = params.grains
    _cubic.solve_steady_kernel(
        flat[0], flat[1], flat[2],
        fr.mu1, fr.mu2 - fr.mu1, fr.i0, params.drag.beta, params.drag.cd, big_d,
        gr.diameter_m, gr.phi, params.setup.g_m_s2,
        gr.rho_bulk_kg_m3 * params.setup.width_m,
        u, q_tilde, q_kg_s, fr_num, i_b, code,
    )
    u, q_tilde, q_kg_s, fr_num, i_b = (a.reshape(shape) for a in (u, q_tilde, q_kg_s, fr_num, i_b))
    code = code.reshape(shape)
    return SteadySolution(theta_b, h_b, chi_b, u, q_tilde, q_kg_s, fr_num, i_b, code, params)


def _solve_steady_law(theta: np.ndarray, h: np.ndarray, chi: np.ndarray, params: ModelParams,
                      law: Any) -> SteadySolution:
    """:func:`solve_steady` with the steady speed of a registered friction law."""
    g = params.setup.g_m_s2
    gr = params.grains
    u, code = law.steady_speed(theta, h, chi, pillar_diameter_m=params.drag.pillar_diameter_m,
                               beta=params.drag.beta, cd=params.drag.cd, g_m_s2=g)
    u = np.asarray(u, dtype=float)
    with np.errstate(invalid="ignore", over="ignore"):
        q_tilde = u * h / (math.sqrt(g) * gr.diameter_m**1.5)
        q_kg_s = gr.rho_bulk_kg_m3 * params.setup.width_m * h * u
        fr = u / np.sqrt(g * h * np.cos(theta))
        i_b = bagnold_inertial_number(u, h, theta_rad=theta, grain_diameter_m=gr.diameter_m,
                                      phi=gr.phi, g_m_s2=g)
    return SteadySolution(theta, h, chi, u, q_tilde, q_kg_s, fr, np.asarray(i_b, dtype=float),
                          np.asarray(code, dtype=np.int8), params, law)


def closed_form_q_tilde(
    theta_rad: ArrayLike, h_m: ArrayLike, chi_m2: ArrayLike = 0.0, *,
    params: ModelParams = PAPER,
) -> np.ndarray:
    """The paper's closed form for C_d = 0 (Eq. 7; Eq. 4 at χ = 0), for reference.

    .. math:: \\tilde Q = \\frac{2I_0}{5}\\,
        \\frac{\\tan\\theta-\\tan\\theta_1-\\beta\\chi hD}
        {\\tan\\theta_2+\\beta\\chi hD-\\tan\\theta}
        \\sqrt{\\phi\\cos\\theta}\\,(h/d)^{5/2}

    Valid where 0 < tan θ − tan θ1 − βχhD < tan θ2 − tan θ1; returns 0 where the layer is
    arrested (numerator ≤ 0) and inf where it accelerates (denominator ≤ 0).
    """
    check_params(params)
    theta = as_float_array("theta_rad", theta_rad)
    h = as_float_array("h_m", h_m)
    chi = as_float_array("chi_m2", chi_m2)
    broadcast_checked((("theta_rad", theta), ("h_m", h), ("chi_m2", chi)),
                      bytes_per_element=BYTES_PER_POINT, what="closed_form_q_tilde")
    p = params
    s = p.drag.beta * chi * h * p.drag.pillar_diameter_m
    num = np.tan(theta) - p.friction.mu1 - s
    den = p.friction.mu2 + s - np.tan(theta)
    q = (2 * p.friction.i0 / 5 * num / den * np.sqrt(p.grains.phi * np.cos(theta))
         * (h / p.grains.diameter_m) ** 2.5)
    return np.where(num <= 0, 0.0, np.where(den <= 0, np.inf, q))


def arrest_thickness(
    theta_rad: ArrayLike, chi_m2: ArrayLike, *, params: ModelParams = PAPER
) -> np.ndarray:
    """Thickness above which the averaged model stops the flow [m].

    The balance has no positive root when tan θ − μ1 − βχhD ≤ 0, i.e. for

    .. math:: h \\ge h_{arrest} = \\frac{\\tan\\theta - \\tan\\theta_1}{\\beta\\chi D}

    (inf without pillars or with β = 0; 0 when θ ≤ θ1). The paper notes this arrest of
    thick layers in its densest forest (h/d ≳ 12.5 at 29.5°) as a failure of averaging.
    """
    theta = check_range("theta_rad", theta_rad, 0.0, np.pi / 2)
    chi = check_range("chi_m2", chi_m2, 0.0, low_inclusive=True)
    excess = np.maximum(np.tan(theta) - params.friction.mu1, 0.0)
    denom = params.drag.beta * chi * params.drag.pillar_diameter_m
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(denom > 0, excess / np.where(denom > 0, denom, 1.0), np.inf)


def flux_ratio(
    theta_rad: ArrayLike, h_m: ArrayLike, chi_m2: ArrayLike, *, params: ModelParams = PAPER
) -> np.ndarray:
    """Flux through the forest relative to the bare incline, Q(χ)/Q(0), same θ and h."""
    with_forest = solve_steady(theta_rad, h_m, chi_m2, params=params).Q_tilde
    bare = solve_steady(theta_rad, h_m, 0.0, params=params).Q_tilde
    with np.errstate(invalid="ignore", divide="ignore"):
        return with_forest / bare


# ----------------------------------------------------------------------------------------
# The public, unit-suffixed entry point


@dataclass(frozen=True, slots=True)
class Prediction:
    """Result of :func:`predict`: arrays (or scalars for scalar input) by name.

    Fields are reachable as attributes or by key (``pred.Q_tilde``, ``pred["Q_tilde"]``).
    """

    theta_deg: Any
    h_over_d: Any
    chi_per_cm2: Any
    Q_tilde: Any
    U_m_s: Any
    Q_kg_s: Any
    Fr: Any
    I_b: Any
    state: Any
    params: ModelParams
    h_m: Any = None
    friction: Any = None

    FIELDS = ("theta_deg", "h_over_d", "chi_per_cm2", "Q_tilde", "U_m_s", "Q_kg_s",
              "Fr", "I_b", "state", "h_m")

    def __getitem__(self, key: str) -> Any:
        if key not in self.FIELDS:
            raise KeyError(f"{key!r}; fields: {', '.join(self.FIELDS)}")
        return getattr(self, key)

    def keys(self) -> tuple[str, ...]:
        return self.FIELDS

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dictionary (lists for arrays, ``None`` for infinities)."""
        return {k: to_jsonable(getattr(self, k)) for k in self.FIELDS}


def _out(arr: np.ndarray, scalar_input: bool) -> Any:
    if scalar_input:
        item = arr.reshape(()).item() if arr.size == 1 else arr
        return np.float64(item) if isinstance(item, float) else item
    return arr


def predict(
    theta_deg: ArrayLike,
    h_over_d: ArrayLike | None = None,
    chi_per_cm2: ArrayLike = 0.0,
    *,
    h_m: ArrayLike | None = None,
    friction: str | None = None,
    friction_params: dict[str, float] | None = None,
    params: ModelParams | None = None,
    **overrides: float,
) -> Prediction:
    """Steady flow through a forest, in the units of the lab, broadcasting over arrays.

    Parameters
    ----------
    theta_deg : array_like
        Slope θ [degrees], 0 < θ < 90.
    h_over_d : array_like
        Layer thickness in grain diameters h/d, > 0 (give this or ``h_m``).
    chi_per_cm2 : array_like
        Pillar density χ [cm⁻²], 0 ≤ χ D² < 1.
    h_m : array_like, optional
        Layer thickness h [m], > 0, in place of ``h_over_d`` (field thicknesses).
    friction : str, optional
        A registered friction law (:func:`pillarflow.laws.law_names`; default ``mu_i``, the
        paper's model, solved by the exact cubic).
    friction_params : dict, optional
        The law's parameters by their public names (e.g. ``{"mu": 0.2, "xi_m_s2": 1000}``);
        missing ones take their defaults for the model parameters.
    params : ModelParams, optional
        Base parameters (default :data:`~pillarflow.params.PAPER`); a fit result's
        ``.params`` can be passed here.
    **overrides
        Any of ``beta``, ``cd``, ``i0``, ``theta1_deg``, ``theta2_deg``,
        ``grain_diameter_m``, ``pillar_diameter_m``, ``phi``, ``rho_grain_kg_m3``,
        ``width_m``, ``g_m_s2`` (see :data:`~pillarflow.params.OVERRIDE_KEYS`).

    Returns
    -------
    Prediction
        ``Q_tilde``, ``U_m_s``, ``Q_kg_s``, ``Fr``, ``I_b`` and ``state`` (``steady``,
        ``arrested`` or ``accelerating``), with the inputs echoed (``h_m`` and ``h_over_d``
        both) and the friction law (``friction``: its name and parameter values).

    Examples
    --------
    >>> p = predict(29.5, 10.0, 0.51)
    >>> str(p.state), round(float(p.Q_tilde), 2)
    ('steady', 9.28)
    """
    base = PAPER if params is None else params
    p = apply_overrides(base, overrides)
    theta = check_range("theta_deg", theta_deg, 0.0, 90.0)
    if (h_over_d is None) == (h_m is None):
        raise ParameterError("give exactly one of h_over_d and h_m (the layer thickness); "
                             f"got h_over_d = {h_over_d!r}, h_m = {h_m!r}")
    if h_m is not None:
        hd = check_range("h_m", h_m, 0.0) / p.grains.diameter_m
    else:
        hd = check_range("h_over_d", h_over_d, 0.0)
    law = None
    if friction is not None or friction_params:
        from .laws import make_law

        law = make_law("mu_i" if friction is None else friction, p, **(friction_params or {}))
    chi_cm2 = check_range("chi_per_cm2", chi_per_cm2, 0.0, low_inclusive=True)
    broadcast_checked((("theta_deg", theta), ("h_over_d", hd), ("chi_per_cm2", chi_cm2)),
                      bytes_per_element=BYTES_PER_POINT, what="predict")
    big_d = p.drag.pillar_diameter_m
    overlap = chi_cm2 * PER_CM2 * big_d**2 >= 1.0
    if np.any(overlap):
        bad = float(np.asarray(chi_cm2)[overlap].ravel()[0]) if chi_cm2.ndim else float(chi_cm2)
        raise ParameterError(
            f"chi_per_cm2 = {bad!r} makes pillars of diameter {big_d:g} m overlap; "
            f"valid range: 0 <= chi_per_cm2 < {1.0 / (big_d**2 * PER_CM2):g}"
        )
    h = hd * p.grains.diameter_m if h_m is None else np.asarray(h_m, dtype=float)
    sol = solve_steady(np.radians(theta), h, chi_cm2 * PER_CM2, params=p,
                       law=None if law is not None and law.name == "mu_i"
                       and not friction_params else law)
    scalar_input = theta.ndim == 0 and hd.ndim == 0 and chi_cm2.ndim == 0
    shape = sol.U_m_s.shape
    return Prediction(
        theta_deg=_out(np.broadcast_to(theta, shape), scalar_input),
        h_over_d=_out(np.broadcast_to(hd, shape), scalar_input),
        chi_per_cm2=_out(np.broadcast_to(chi_cm2, shape), scalar_input),
        Q_tilde=_out(sol.Q_tilde, scalar_input),
        U_m_s=_out(sol.U_m_s, scalar_input),
        Q_kg_s=_out(sol.Q_kg_s, scalar_input),
        Fr=_out(sol.Fr, scalar_input),
        I_b=_out(sol.I_b, scalar_input),
        state=_out(sol.state, scalar_input),
        params=p,
        h_m=_out(sol.h_m, scalar_input),
        friction={"name": "mu_i" if law is None else law.name,
                  **(law.values() if law is not None else {})},
    )
