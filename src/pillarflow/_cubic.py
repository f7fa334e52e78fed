"""Exact positive root of the steady balance with inertial drag (numba kernel).

In the variable x = I_b/I0 the balance tan θ − μ_b − βχhD − C_d χ D U²/(g cos θ) = 0
(arXiv:2303.01617 Eq. 6) reads, with A = tan θ − μ1 − βχhD, Δμ = μ2 − μ1,
U = I0 x / a, a = 5d/(2√(φ g h³ cos θ)) and k = C_d χ D I0² / (g cos θ a²):

.. math:: f(x) = k x^3 + k x^2 + (\\Delta\\mu - A) x - A = 0 .

For A > 0 Descartes' rule gives exactly one positive root; for A ≤ 0 there is none (the
layer is arrested). With k = 0 the root is the paper's closed form x = A/(Δμ − A)
(Eq. 7), which exists only for A < Δμ.

The root is bracketed in closed form: each of the three positive terms of f is at most
A, so x* ≤ min(√(A/k), ∛(A/k), A/(Δμ−A)) when Δμ ≥ A (and x* ≤ min(s, ∛((A+(A−Δμ)s)/k)),
s = √(A/k), otherwise); when Δμ ≥ A the largest term is at least A/3, so the bound is
within a factor 3 of the root. f is convex on x > 0, so Halley's iteration started from
this upper bound converges in a few steps (one to four for most points, at most about
ten); a final Newton step polishes the last bit. (A ≤ 0 has no positive root because Δμ > 0, which
:class:`pillarflow.params.MuI` enforces.) The kernel also evaluates I_b = I0 x, Q̃ and Fr
inline rather than through :mod:`pillarflow.physics`, for speed; the tests check them
against the physics functions.
The result agrees with a bracketed scalar root finder to ~1e-15 (tests/verification).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ._numba_cache import cache_option

STEADY = 0
ARRESTED = 1
ACCELERATING = 2

# fast-math without 'nnan'/'ninf': infinities (accelerating states) must survive.
_FM = {"nsz", "arcp", "contract", "afn"}
_CACHE = cache_option(__file__)  # numba cache, or a fallback when it cannot write one


@numba.njit(cache=_CACHE, error_model="numpy", fastmath=_FM)
def _halley_step(x: float, a_: float, b1: float, k: float) -> tuple[float, float]:
    """One safeguarded Halley step on f(x) = k x³ + k x² + b1 x − A; returns (x, step)."""
    f = ((k * x + k) * x + b1) * x - a_
    df = (3.0 * k * x + 2.0 * k) * x + b1
    d2 = 6.0 * k * x + 2.0 * k
    den = 2.0 * df * df - f * d2
    step = 2.0 * f * df / den if den > 0.0 else f / df
    x_new = x - step
    if x_new <= 0.0:
        x_new = 0.5 * x
    return x_new, step


@numba.njit(cache=_CACHE, error_model="numpy", fastmath=_FM)
def positive_root(a_: float, dmu: float, k: float) -> tuple[float, int]:
    """Positive root x of k x³ + k x² + (dmu − A) x − A = 0, and the state code."""
    if not a_ > 0.0:
        return 0.0, ARRESTED
    b1 = dmu - a_
    if k > 0.0:
        s = math.sqrt(a_ / k)
        if b1 > 0.0:
            x = min(s, a_ / b1)
        else:
            x = s
        if x > 1.0:
            # cube-root bound, only where it can be the tightest (x > 1)
            x = min(x, np.cbrt((a_ + max(-b1, 0.0) * s) / k))
        if not x < math.inf:
            return math.inf, ACCELERATING
    elif b1 > 0.0:
        return a_ / b1, STEADY
    else:
        return math.inf, ACCELERATING
    # Four Halley steps without a convergence test (from within a factor 3 of the root they
    # reach it for almost every point, and a loop without data-dependent exits runs faster),
    # then more steps only where the last one was still not negligible.
    step = 0.0
    for _ in range(4):
        x, step = _halley_step(x, a_, b1, k)
    n_more = 0
    while abs(step) > 1e-14 * x and n_more < 60:
        x, step = _halley_step(x, a_, b1, k)
        n_more += 1
    f = ((k * x + k) * x + b1) * x - a_
    df = (3.0 * k * x + 2.0 * k) * x + b1
    if df > 0.0:
        x -= f / df
    return x, STEADY


@numba.njit(cache=_CACHE, error_model="numpy", fastmath=_FM)
def solve_steady_kernel(
    theta: np.ndarray,
    h: np.ndarray,
    chi: np.ndarray,
    mu1: float,
    dmu: float,
    i0: float,
    beta: float,
    cd: float,
    pillar_d: float,
    grain_d: float,
    phi: float,
    g: float,
    rho_w: float,
    u_out: np.ndarray,
    q_tilde_out: np.ndarray,
    q_out: np.ndarray,
    fr_out: np.ndarray,
    ib_out: np.ndarray,
    state_out: np.ndarray,
) -> None:
    """Steady U [m/s], Q̃, Q [kg/s], Fr, I_b and state at every point of flat arrays.

    ``rho_w`` is ρW (bulk density times width) so that Q = ρ W h U.
    """
    n = theta.shape[0]
    q_scale = 1.0 / (math.sqrt(g) * grain_d**1.5)
    for j in range(n):
        hj = h[j]
        c = math.cos(theta[j])
        a_ = math.tan(theta[j]) - mu1 - beta * chi[j] * hj * pillar_d
        root = math.sqrt(phi * g * hj * hj * hj * c)
        a_coef = 2.5 * grain_d / root
        k = cd * chi[j] * pillar_d * i0 * i0 / (g * c * a_coef * a_coef)
        x, st = positive_root(a_, dmu, k)
        if st == STEADY:
            u = i0 * x / a_coef
            ib = i0 * x
            if not u < math.inf:  # overflow at absurd sizes: no finite steady state
                st = ACCELERATING
                u = math.inf
                ib = math.inf
        elif st == ARRESTED:
            u = 0.0
            ib = 0.0
        else:
            u = math.inf
            ib = math.inf
        u_out[j] = u
        q_tilde_out[j] = u * hj * q_scale
        q_out[j] = rho_w * hj * u
        fr_out[j] = u / math.sqrt(g * hj * c)
        ib_out[j] = ib
        state_out[j] = st
