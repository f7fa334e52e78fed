"""Exact positive root of the steady balance with inertial drag (numba kernel).

In the variable x = I_b/I0 the balance tan θ − μ_b − βχhD − C_d χ D U²/(g cos θ) = 0
(arXiv:2303.01617 Eq. 8) reads, with A = tan θ − μ1 − βχhD, Δμ = μ2 − μ1,
U = I0 x / a, a = 5d/(2√(φ g h³ cos θ)) and k = C_d χ D I0² / (g cos θ a²):

.. math:: k x^3 + k x^2 + (\\Delta\\mu - A) x - A = 0 .

For A > 0 Descartes' rule gives exactly one positive root. The kernel takes the largest
real root of the depressed cubic from Cardano/Viète (trigonometric or hyperbolic form,
stable when p is large) and polishes it with Newton steps; the cubic is convex for
x > 0, so every Newton iterate after the first lies at or above the root and the
sequence decreases monotonically to it, to the last bit.
"""

from __future__ import annotations

import math

import numba
import numpy as np

STEADY = 0
ARRESTED = 1
ACCELERATING = 2


@numba.njit(cache=True, fastmath=False)
def _cardano_largest(p: float, q: float) -> float:
    """Largest real root of x³ + x² + p x − q = 0."""
    big_p = p - 1.0 / 3.0
    big_q = 2.0 / 27.0 - p / 3.0 - q
    if big_p > 0.0:
        s = math.sqrt(big_p / 3.0)
        arg = (1.5 * big_q / big_p) / s
        t = -2.0 * s * math.sinh(math.asinh(arg) / 3.0)
    elif big_p < 0.0:
        s = math.sqrt(-big_p / 3.0)
        arg = (1.5 * big_q / big_p) / s  # = (3Q/2P) sqrt(-3/P)
        if abs(arg) <= 1.0:
            t = 2.0 * s * math.cos(math.acos(arg) / 3.0)
        else:
            # one real root: t = -2 sign(Q) s cosh(acosh(|arg|)/3)
            t = -2.0 * math.copysign(1.0, big_q) * s * math.cosh(math.acosh(abs(arg)) / 3.0)
    else:
        t = -math.copysign(abs(big_q) ** (1.0 / 3.0), big_q)
    return t - 1.0 / 3.0


@numba.njit(cache=True, fastmath=False)
def positive_root(a_: float, dmu: float, k: float) -> tuple[float, int]:
    """Positive root x of k x³ + k x² + (dmu − A) x − A = 0, and the state code."""
    if not a_ > 0.0:
        return 0.0, ARRESTED
    if k == 0.0:
        if a_ >= dmu:
            return math.inf, ACCELERATING
        return a_ / (dmu - a_), STEADY
    # upper bounds of the root: k x^2 (1 + x) = A + (A - dmu) x <= A (1 + x)
    upper = math.sqrt(a_ / k)
    if dmu > a_:
        upper = min(upper, a_ / (dmu - a_))
    x = _cardano_largest((dmu - a_) / k, a_ / k)
    if not (x > 0.0 and x <= upper):
        x = upper
    b1 = dmu - a_
    for _ in range(60):
        f = ((k * x + k) * x + b1) * x - a_
        df = (3.0 * k * x + 2.0 * k) * x + b1
        if df <= 0.0:
            x = upper
            continue
        step = f / df
        x_new = x - step
        if x_new <= 0.0:
            x_new = 0.5 * x
        if abs(x_new - x) <= 1e-16 * x:
            x = x_new
            break
        x = x_new
    return x, STEADY


@numba.njit(cache=True, fastmath=False)
def solve_steady_kernel(
    tan_theta: np.ndarray,
    cos_theta: np.ndarray,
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
    u_out: np.ndarray,
    state_out: np.ndarray,
) -> None:
    """Steady velocity U [m/s] and state at every point of flat, equal-length arrays."""
    n = tan_theta.shape[0]
    for j in range(n):
        hj = h[j]
        c = cos_theta[j]
        a_ = tan_theta[j] - mu1 - beta * chi[j] * hj * pillar_d
        a_coef = 5.0 * grain_d / (2.0 * math.sqrt(phi * g * hj * hj * hj * c))
        k = cd * chi[j] * pillar_d * i0 * i0 / (g * c * a_coef * a_coef)
        x, st = positive_root(a_, dmu, k)
        u_out[j] = i0 * x / a_coef if st == STEADY else (0.0 if st == ARRESTED else math.inf)
        state_out[j] = st
