"""Tools shared by the compiled scalar pieces of the friction laws.

- :func:`law_kernel`: the ``numba.njit`` decorator of every law piece, with the options of
  the transient kernels and a deterministic numba identity (see below);
- :func:`newton_speed`: the implicit friction speed by safeguarded Newton, for any law given
  its ``mu_dmu`` and ``mu_static`` (the ``solve`` of the laws without a solve of their own);
- :func:`quadratic_speed`: the same in closed form for a τ quadratic in the speed;
- :func:`no_fast_solve`, :func:`no_fast_row`: the ``solve_fast`` and ``solve_row`` of a law
  without a vectorisable solve; :func:`row_speeds`, :func:`store_fast`: the common parts of
  a law's ``solve_row`` loop.

Identity and the disk cache: a jitted function passed as an argument to another jitted
function (the generic step kernel takes the law's pieces so) becomes part of that kernel's
type signature. numba gives each dispatcher a random identity per process, so the cached
kernels would never be found again; :func:`law_kernel` instead sets an identity derived
from the function's qualified name and the source of its module and of this module, so the
cache is reused across processes and invalidated when a law's source changes.
"""

from __future__ import annotations

import hashlib
import math
import sys
import uuid
from pathlib import Path

from numba import njit
from numba.core import options as _numba_options

from .._numba_cache import cache_option

# fast-math without 'nnan'/'ninf': NaN and infinities keep their IEEE meaning
FASTMATH = {"nsz", "arcp", "contract", "afn"}
# no NRT: nothing in the kernels allocates, and row views then cost no reference counting;
# ``_nrt`` is a private numba option, so it is only passed where this numba knows it
_NO_NRT = {"_nrt": False} if "_nrt" in vars(_numba_options.DefaultOptions) else {}
JIT_OPTIONS = {"cache": cache_option(__file__), "error_model": "numpy", "fastmath": FASTMATH,
               **_NO_NRT}
"""Options of every compiled kernel of the transient solver and of the law pieces."""

_THIS_SOURCE = Path(__file__).read_bytes()


def _stable_identity(dispatcher, module_name: str, qualname: str) -> None:
    module = sys.modules.get(module_name)
    path = getattr(module, "__file__", None)
    digest = hashlib.sha256(_THIS_SOURCE)
    if path is not None:
        digest.update(Path(path).read_bytes())
    name = f"pillarflow-law:{module_name}.{qualname}:{digest.hexdigest()}"
    set_uuid = getattr(dispatcher, "_set_uuid", None)
    if set_uuid is not None:  # (private numba API; without it only the disk cache suffers)
        set_uuid(str(uuid.uuid5(uuid.NAMESPACE_URL, name)))


def law_kernel(fn):
    """``numba.njit`` a law piece (options :data:`JIT_OPTIONS`) with a deterministic identity
    so that kernels specialised on it are cached on disk (module docstring)."""
    dispatcher = njit(**JIT_OPTIONS)(fn)
    _stable_identity(dispatcher, fn.__module__, fn.__qualname__)
    return dispatcher


def law_kernel_inline(fn):
    """:func:`law_kernel` with numba-level inlining (``inline="always"``) into the callers
    that name it as a global: for a ``solve_fast``, so that the loop of the law's
    ``solve_row`` holds the whole solve and LLVM vectorises it (a large function called per
    cell is otherwise not inlined by LLVM, and the loop stays scalar)."""
    dispatcher = njit(inline="always", **JIT_OPTIONS)(fn)
    _stable_identity(dispatcher, fn.__module__, fn.__qualname__)
    return dispatcher


@law_kernel
def no_fast_solve(p, h, m, dt, gc, a, chid, beta, cd, s_guess):
    """The ``solve_fast`` of a law without one: never accepted (``ok`` False)."""
    return 0.0, False


@njit(inline="always", **JIT_OPTIONS)
def row_speeds(mx, my, u, v):
    """|m| of the momentum after the explicit step and the speed before it (warm start)."""
    return math.sqrt(mx * mx + my * my), math.sqrt(u * u + v * v)


@njit(inline="always", **JIT_OPTIONS)
def store_fast(fac_b, ok_b, t, s, ok, h, m, h_dry):
    """Stores the result of a ``solve_fast`` for cell t of a row: the factor s h/|m| (0 for a
    dry cell or one at rest) and the flag ``ok_b`` (0.0: the cell moves and the solve was
    not accepted: ``solve`` redoes it). Returns 1 for such a cell, else 0. Branch-free."""
    moving = (h > h_dry) & (m != 0.0)
    fac_b[t] = s * h / m if moving else 0.0
    bad = moving & (not ok)
    ok_b[t] = 0.0 if bad else 1.0
    return 1 if bad else 0


@law_kernel
def no_fast_row(p, hn_b, mx_b, my_b, uo, vo, chid, fac_b, ok_b, n, h_dry, dt, gc, g, beta,
                cd):
    """The ``solve_row`` of a law without ``solve_fast``: every moving cell is left to
    ``solve`` (``ok_b`` 0.0). Returns their number."""
    nbad = 0
    for t in range(n):
        m, _ = row_speeds(mx_b[t], my_b[t], uo[t], vo[t])
        nbad += store_fast(fac_b, ok_b, t, 0.0, False, hn_b[t], m, h_dry)
    return nbad


@law_kernel
def newton_speed(mu_dmu, mu_static, p, h, m, dt, gc, a, chid, beta, cd, s_guess):
    """Implicit friction speed by safeguarded Newton.

    Solves h s + dt τ(s) = m for s ≥ 0, τ(s) = g cosθ h (μ(h, s) + β χD h) + C_d χD h s²
    (friction and forest drag per unit area over ρ; m = |hu| after the explicit step). The
    flow stops (s = 0) when m ≤ dt τ(0); f(s) = h s + dt τ(s) − m is then increasing for
    every law whose μ does not decrease with s, and Newton is kept inside the sign bracket
    [0, m/h] (bisection when a step leaves it). Warm start: ``s_guess`` inside the bracket,
    else one fixed-point step from the upper bound. Stops when the step is below 1e-14 s,
    the bracket below 1e-16 s, or the predicted next correction |c|³/c_prev² (quadratic
    convergence observed) below 1e-15 s.
    """
    tau0 = gc * h * (mu_static(p, h, chid) + beta * chid * h)
    if m <= dt * tau0:
        return 0.0
    lo = 0.0
    hi = m / h
    gch = gc * h
    bch = beta * chid * h
    cdh = cd * chid * h
    if 0.0 < s_guess < hi:
        s = s_guess
    else:
        mu, dmu = mu_dmu(p, h, hi, a, chid)
        tau = gch * (mu + bch) + cdh * hi * hi
        s = hi - dt * tau / h
        if s <= lo:
            s = 0.5 * hi
    c_prev = 0.0  # the previous Newton correction (0: none, or a bisection step)
    for _ in range(80):
        mu, dmu = mu_dmu(p, h, s, a, chid)
        tau = gch * (mu + bch) + cdh * s * s
        f = h * s + dt * tau - m
        if f > 0.0:
            hi = s
        else:
            lo = s
        fp = h + dt * (gch * dmu + 2.0 * cdh * s)
        c = f / fp
        s_new = s - c
        if s_new < lo or s_new > hi:
            s_new = 0.5 * (lo + hi)
            c = 0.0
        ac = abs(s_new - s)
        if ac <= 1e-14 * s_new or hi - lo <= 1e-16 * hi:
            return s_new
        if c != 0.0 and c_prev != 0.0 and ac * ac * ac <= 1e-15 * s_new * c_prev * c_prev:
            return s_new
        c_prev = c
        s = s_new
    return s


@njit(**JIT_OPTIONS)
def quadratic_speed(h, m, dt, tau0, b, k2):
    """Implicit friction speed of a law whose τ is quadratic in s, in closed form.

    h s + dt τ(s) − m = k2 s² + b s + c0 with c0 = dt τ(0) − m (τ0 = τ(0)); ``b`` > 0 is the
    coefficient of s (h plus any term of dt τ linear in s), ``k2`` ≥ 0 that of s². The
    positive root, in the form without cancellation, is s = −2 c0/(b + √(b² − 4 k2 c0))
    when c0 < 0; else the flow stops (s = 0). Returns (s, True): always accepted, as a
    ``solve_fast``.
    """
    c0 = dt * tau0 - m
    s = -2.0 * c0 / (b + math.sqrt(b * b - 4.0 * k2 * c0))
    return (0.0 if c0 >= 0.0 else s), True
