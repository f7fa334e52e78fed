"""numba kernels of the finite-volume scheme (the production path).

The scheme (documented in ``docs/transient.md``; the NumPy oracle
:mod:`pillarflow.transient.numerics_numpy` implements the same steps):

1. ghost cells (:func:`fill_ghosts`);
2. *held* cells: at rest (momentum exactly 0) with the driving force per unit area over ρ,
   ``|g h sinθ e_x − ∇(½ g cosθ h²)|`` (centred differences), not above the yield
   threshold ``g cosθ h (μ_s(h) + β χ D h)``;
3. fluxes: a face between two cells each held or dry is *locked* — no mass flux and the
   centred pressure ½(P_L + P_R) — so that a layer at rest below its yield threshold keeps
   h exactly (HLL's numerical diffusion would otherwise spread it); every other face gets
   the HLL flux (Einfeldt speeds) of piecewise-constant (order 1) or MUSCL-limited
   (order 2; minmod or MC on h, u, v) states;
4. explicit flux update, then gravity g h sinθ with the updated h; then the friction and
   forest drag, implicit (backward Euler on |u|, solved by safeguarded Newton): they can
   stop a cell but never reverse its momentum, and hold it at rest while the driving is
   below the threshold;
5. order 2: SSP-RK2 (Heun) of two such Euler stages; a cell whose momentum the second
   stage set to zero stays at rest (its momentum is not averaged).

The formula of each friction law is the scalar form of the physics functions
(:mod:`pillarflow.physics`); ``tests/unit/transient`` asserts that both agree.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_JIT = {"cache": True, "error_model": "numpy"}

# boundary codes (pillarflow.transient.boundaries.BC)
_PERIODIC, _WALL, _OUTFLOW, _INFLOW = 0, 1, 2, 3
NG = 2


@njit(**_JIT)
def law_factor(kind, p, h, gc, g):
    """The speed-independent factor of law ``kind`` at thickness h (computed once per
    cell): a = I_b/|u| for μ(I), 1/√(g cosθ h) for Pouliquen–Forterre, g/(g cosθ ξ h) for
    Voellmy."""
    if kind == 0:
        return 2.5 * p[3] / math.sqrt(p[4] * gc * h * h * h)
    if kind == 1:
        return 1.0 / math.sqrt(gc * h)
    if kind == 3:
        return g / (gc * p[1] * h)
    return 0.0


@njit(**_JIT)
def mu_law_f(kind, p, h, s, a, chid):
    """(μ, dμ/d|u|) of law ``kind`` at thickness h and speed s, with a = law_factor."""
    if kind == 0:  # mu(I), I = a s, a = 5 d / (2 sqrt(phi g cos h^3))
        den = a * s + p[2]
        dmu = p[1] - p[0]
        return p[0] + dmu * (a * s) / den, dmu * a * p[2] / (den * den)
    if kind == 1:  # Pouliquen-Forterre: mu_stop(h beta / max(Fr, beta)), Fr = a s
        t1 = p[0] + p[4] * chid
        fr = s * a
        if fr <= p[3]:
            return (h * t1 + p[2] * p[1]) / (h + p[2]), 0.0
        hp = h * p[3] / fr
        den = hp + p[2]
        return (hp * t1 + p[2] * p[1]) / den, (hp / s) * p[2] * (p[1] - t1) / (den * den)
    if kind == 2:  # Coulomb
        return p[0], 0.0
    # Voellmy: mu + s^2 g / (g cos xi h)
    return p[0] + a * s * s, 2.0 * a * s


@njit(**_JIT)
def mu_law(kind, p, h, s, gc, g, chid):
    """(μ, dμ/d|u|) of law ``kind`` at thickness h and speed s (gc = g cos θ)."""
    return mu_law_f(kind, p, h, s, law_factor(kind, p, h, gc, g), chid)


@njit(**_JIT)
def mu_static(kind, p, h, chid):
    """Static friction μ_s(h): the yield threshold of a layer at rest."""
    if kind == 1:
        t1 = p[0] + p[4] * chid
        return (h * t1 + p[2] * p[1]) / (h + p[2])
    return p[0]


@njit(**_JIT)
def friction_speed(kind, p, h, m, dt, gc, g, chid, beta, cd, s_guess=-1.0):
    """New speed s ≥ 0 solving h s + dt τ(s) = m (m = |momentum| after the explicit step).

    τ(s) = g cosθ h (μ(h, s) + β χD h) + C_d χD h s² is the friction plus forest drag per
    unit area over ρ. Returns 0 when m ≤ dt τ(0) (the flow stops, never reverses).
    ``s_guess`` (e.g. the speed before the step) starts the Newton iteration when it lies
    inside the bracket [0, m/h].
    """
    tau0 = gc * h * (mu_static(kind, p, h, chid) + beta * chid * h)
    if m <= dt * tau0:
        return 0.0
    a = law_factor(kind, p, h, gc, g)
    lo = 0.0
    hi = m / h
    if 0.0 < s_guess < hi:
        s = s_guess
    else:
        mu, dmu = mu_law_f(kind, p, h, hi, a, chid)
        tau = gc * h * (mu + beta * chid * h) + cd * chid * h * hi * hi
        s = hi - dt * tau / h
        if s <= lo:
            s = 0.5 * hi
    for _ in range(80):
        mu, dmu = mu_law_f(kind, p, h, s, a, chid)
        tau = gc * h * (mu + beta * chid * h) + cd * chid * h * s * s
        f = h * s + dt * tau - m
        if f > 0.0:
            hi = s
        else:
            lo = s
        fp = h + dt * (gc * h * dmu + 2.0 * cd * chid * h * s)
        s_new = s - f / fp
        if s_new < lo or s_new > hi:
            s_new = 0.5 * (lo + hi)
        if abs(s_new - s) <= 1e-14 * s_new or hi - lo <= 1e-16 * hi:
            return s_new
        s = s_new
    return s


@njit(**_JIT)
def _src_index(kind, lo, k, n):
    if lo:
        if kind == _PERIODIC:
            return n + NG - 1 - k
        if kind == _OUTFLOW:
            return NG
        return NG + k
    if kind == _PERIODIC:
        return NG + k
    if kind == _OUTFLOW:
        return n + NG - 1
    return n + NG - 1 - k


@njit(**_JIT)
def fill_ghosts(q, bc, two_d):
    """Fill the ghost layers of q (3, ny+4, nx+4) in place (rules of ``boundaries``)."""
    nyt, nxt = q.shape[1], q.shape[2]
    nx, ny = nxt - 2 * NG, nyt - 2 * NG
    for c in range(3):
        for side in range(2):
            kind = bc[side]
            sign = -1.0 if (c == 1 and (kind == _WALL or kind == _INFLOW)) else 1.0
            for k in range(NG):
                dst = NG - 1 - k if side == 0 else nx + NG + k
                src = _src_index(kind, side == 0, k, nx)
                for j in range(nyt):
                    q[c, j, dst] = sign * q[c, j, src]
        for side in range(2):
            kind = bc[2 + side] if two_d else _OUTFLOW
            sign = -1.0 if (c == 2 and (kind == _WALL or kind == _INFLOW)) else 1.0
            for k in range(NG):
                dst = NG - 1 - k if side == 0 else ny + NG + k
                src = _src_index(kind, side == 0, k, ny)
                for i in range(nxt):
                    q[c, dst, i] = sign * q[c, src, i]


@njit(**_JIT)
def _slope(a, b, c, limiter):
    dl = b - a
    dr = c - b
    if dl * dr <= 0.0:
        return 0.0
    if limiter == 0:  # minmod
        return dl if abs(dl) < abs(dr) else dr
    # monotonized central
    m = min(2.0 * abs(dl), 2.0 * abs(dr), 0.5 * abs(dl + dr))
    return m if dl > 0.0 else -m


@njit(**_JIT)
def _vel(m, h, h_dry):
    return m / h if h > h_dry else 0.0


@njit(**_JIT)
def _hll(hl, ul, vl, cl, hr, ur, vr, cr, gc):
    """HLL flux (mass, normal momentum, tangential momentum) with Einfeldt speeds;
    c = √(g cosθ h) of each side."""
    sl = min(ul - cl, ur - cr)
    sr = max(ul + cl, ur + cr)
    f0l = hl * ul
    f0r = hr * ur
    f1l = hl * ul * ul + 0.5 * gc * hl * hl
    f1r = hr * ur * ur + 0.5 * gc * hr * hr
    f2l = hl * ul * vl
    f2r = hr * ur * vr
    if sl >= 0.0:
        return f0l, f1l, f2l
    if sr <= 0.0:
        return f0r, f1r, f2r
    if sr - sl <= 0.0:
        return 0.0, 0.0, 0.0
    inv = 1.0 / (sr - sl)
    ss = sl * sr
    return ((sr * f0l - sl * f0r + ss * (hr - hl)) * inv,
            (sr * f1l - sl * f1r + ss * (hr * ur - hl * ul)) * inv,
            (sr * f2l - sl * f2r + ss * (hr * vr - hl * vl)) * inv)


@njit(**_JIT)
def _held(q, held, chid, dx, dy, gc, g_sin, h_dry, kind, p, beta, two_d):
    nyt, nxt = q.shape[1], q.shape[2]
    j0, j1 = (1, nyt - 1) if two_d else (NG, nyt - NG)
    for j in range(nyt):
        for i in range(nxt):
            held[j, i] = False
    for j in range(j0, j1):
        for i in range(1, nxt - 1):
            h = q[0, j, i]
            if h <= h_dry or q[1, j, i] != 0.0 or q[2, j, i] != 0.0:
                continue
            px = g_sin * h - 0.25 * gc * (q[0, j, i + 1] ** 2 - q[0, j, i - 1] ** 2) / dx
            py = 0.0
            if two_d:
                py = -0.25 * gc * (q[0, j + 1, i] ** 2 - q[0, j - 1, i] ** 2) / dy
            c = chid[j, i]
            thr = gc * h * (mu_static(kind, p, h, c) + beta * c * h)
            held[j, i] = px * px + py * py <= thr * thr


@njit(**_JIT)
def _primitives(q, pr, gc, h_dry):
    """u, v (0 in dry cells) and c = √(g cosθ h) of every cell, ghosts included."""
    nyt, nxt = q.shape[1], q.shape[2]
    for j in range(nyt):
        for i in range(nxt):
            h = q[0, j, i]
            if h > h_dry:
                inv = 1.0 / h
                pr[0, j, i] = q[1, j, i] * inv
                pr[1, j, i] = q[2, j, i] * inv
            else:
                pr[0, j, i] = 0.0
                pr[1, j, i] = 0.0
            pr[2, j, i] = math.sqrt(gc * h)


@njit(**_JIT)
def _face(q, pr, held, ja, ia, jb, ib, jm, im, jp, ip, normal, tang, gc, h_dry, order,
          limiter):
    """Flux across the face between cells a (left/below) and b; m, p: their outer
    neighbours (a's upwind and b's downwind cell) for the reconstruction."""
    ha = q[0, ja, ia]
    hb = q[0, jb, ib]
    if (held[ja, ia] or ha <= h_dry) and (held[jb, ib] or hb <= h_dry):
        return 0.0, 0.25 * gc * (ha * ha + hb * hb), 0.0
    n = normal - 1
    t = tang - 1
    ua = pr[n, ja, ia]
    ub = pr[n, jb, ib]
    va = pr[t, ja, ia]
    vb = pr[t, jb, ib]
    if order == 2:
        hm = q[0, jm, im]
        hp = q[0, jp, ip]
        hl = ha + 0.5 * _slope(hm, ha, hb, limiter)
        hr = hb - 0.5 * _slope(ha, hb, hp, limiter)
        ul = ua + 0.5 * _slope(pr[n, jm, im], ua, ub, limiter)
        ur = ub - 0.5 * _slope(ua, ub, pr[n, jp, ip], limiter)
        vl = va + 0.5 * _slope(pr[t, jm, im], va, vb, limiter)
        vr = vb - 0.5 * _slope(va, vb, pr[t, jp, ip], limiter)
        return _hll(hl, ul, vl, math.sqrt(gc * hl), hr, ur, vr, math.sqrt(gc * hr), gc)
    return _hll(ha, ua, va, pr[2, ja, ia], hb, ub, vb, pr[2, jb, ib], gc)


@njit(**_JIT)
def euler_stage(q, out, fx, gy, held, pr, chid, dt, dx, dy, g, sin_t, cos_t, h_dry, order,
                limiter, two_d, bc, q_in, h_in, kind, p, beta, cd):
    """One forward-Euler stage q → out (interiors); returns the summed mass fluxes
    (Σ over rows of h u) through the upslope and the downslope faces [m²/s]."""
    gc = g * cos_t
    g_sin = g * sin_t
    nyt, nxt = q.shape[1], q.shape[2]
    nx, ny = nxt - 2 * NG, nyt - 2 * NG
    fill_ghosts(q, bc, two_d)
    _primitives(q, pr, gc, h_dry)
    _held(q, held, chid, dx, dy, gc, g_sin, h_dry, kind, p, beta, two_d)
    for j in range(NG, NG + ny):
        for i in range(NG - 1, NG + nx):
            f0, f1, f2 = _face(q, pr, held, j, i, j, i + 1, j, i - 1, j, i + 2, 1, 2, gc, h_dry,
                               order, limiter)
            fx[0, j, i] = f0
            fx[1, j, i] = f1
            fx[2, j, i] = f2
    if bc[0] == _INFLOW and q_in > 0.0:
        u_in = q_in / h_in
        for j in range(NG, NG + ny):
            fx[0, j, NG - 1] = q_in
            fx[1, j, NG - 1] = q_in * u_in + 0.5 * gc * h_in * h_in
            fx[2, j, NG - 1] = 0.0
    if two_d:
        for j in range(NG - 1, NG + ny):
            for i in range(NG, NG + nx):
                f0, f2, f1 = _face(q, pr, held, j, i, j + 1, i, j - 1, i, j + 2, i, 2, 1, gc,
                                   h_dry, order, limiter)
                gy[0, j, i] = f0
                gy[1, j, i] = f1
                gy[2, j, i] = f2
    rx = dt / dx
    ry = dt / dy
    for j in range(NG, NG + ny):
        for i in range(NG, NG + nx):
            hn = q[0, j, i] - rx * (fx[0, j, i] - fx[0, j, i - 1])
            mx = q[1, j, i] - rx * (fx[1, j, i] - fx[1, j, i - 1])
            my = q[2, j, i] - rx * (fx[2, j, i] - fx[2, j, i - 1])
            if two_d:
                hn -= ry * (gy[0, j, i] - gy[0, j - 1, i])
                mx -= ry * (gy[1, j, i] - gy[1, j - 1, i])
                my -= ry * (gy[2, j, i] - gy[2, j - 1, i])
            mx += dt * g_sin * hn  # gravity with the updated h, consistent with friction
            out[0, j, i] = hn
            if hn <= h_dry:
                out[1, j, i] = 0.0
                out[2, j, i] = 0.0
                continue
            m = math.sqrt(mx * mx + my * my)
            if m == 0.0:
                out[1, j, i] = 0.0
                out[2, j, i] = 0.0
                continue
            h_old = q[0, j, i]
            s_old = -1.0
            if h_old > h_dry:
                s_old = math.sqrt(q[1, j, i] ** 2 + q[2, j, i] ** 2) / h_old
            s = friction_speed(kind, p, hn, m, dt, gc, g, chid[j, i], beta, cd, s_old)
            fac = s * hn / m
            out[1, j, i] = mx * fac
            out[2, j, i] = my * fac
    f_lo = 0.0
    f_hi = 0.0
    for j in range(NG, NG + ny):
        f_lo += fx[0, j, NG - 1]
        f_hi += fx[0, j, NG + nx - 1]
    return f_lo, f_hi


@njit(**_JIT)
def ssp_step(q, q1, q2, fx, gy, held, pr, chid, dt, dx, dy, g, sin_t, cos_t, h_dry, order,
             limiter, two_d, bc, q_in, h_in, kind, p, beta, cd):
    """One time step in place on q: forward Euler (order 1) or SSP-RK2 (order 2).

    Returns the time-weighted mass fluxes through the upslope and downslope faces."""
    f_lo, f_hi = euler_stage(q, q1, fx, gy, held, pr, chid, dt, dx, dy, g, sin_t, cos_t, h_dry,
                             order, limiter, two_d, bc, q_in, h_in, kind, p, beta, cd)
    nyt, nxt = q.shape[1], q.shape[2]
    if order == 1:
        for c in range(3):
            for j in range(NG, nyt - NG):
                for i in range(NG, nxt - NG):
                    q[c, j, i] = q1[c, j, i]
        return f_lo, f_hi
    g_lo, g_hi = euler_stage(q1, q2, fx, gy, held, pr, chid, dt, dx, dy, g, sin_t, cos_t, h_dry,
                             order, limiter, two_d, bc, q_in, h_in, kind, p, beta, cd)
    for j in range(NG, nyt - NG):
        for i in range(NG, nxt - NG):
            q[0, j, i] = 0.5 * (q[0, j, i] + q2[0, j, i])
            if q2[1, j, i] == 0.0 and q2[2, j, i] == 0.0:
                # stopped by friction in the last stage: stays stopped (the Heun average
                # alone would only halve the momentum each step, never reaching rest)
                q[1, j, i] = 0.0
                q[2, j, i] = 0.0
            else:
                q[1, j, i] = 0.5 * (q[1, j, i] + q2[1, j, i])
                q[2, j, i] = 0.5 * (q[2, j, i] + q2[2, j, i])
    return 0.5 * (f_lo + g_lo), 0.5 * (f_hi + g_hi)


@njit(**_JIT)
def max_rate(q, dx, dy, gc, h_dry, two_d):
    """max over the interior of (|u| + c)/dx (+ (|v| + c)/dy in 2D), c = √(g cosθ h)."""
    nyt, nxt = q.shape[1], q.shape[2]
    r = 0.0
    for j in range(NG, nyt - NG):
        for i in range(NG, nxt - NG):
            h = q[0, j, i]
            if h <= h_dry:
                continue
            c = math.sqrt(gc * h)
            a = (abs(q[1, j, i] / h) + c) / dx
            if two_d:
                a += (abs(q[2, j, i] / h) + c) / dy
            if a > r:
                r = a
    return r


def kernel_arrays(shape: tuple[int, int]) -> dict[str, np.ndarray]:
    """Work arrays of a step for a field shape (with ghosts)."""
    return {"q1": np.zeros((3, *shape)), "q2": np.zeros((3, *shape)),
            "fx": np.zeros((3, *shape)), "gy": np.zeros((3, *shape)),
            "held": np.zeros(shape, dtype=np.bool_), "pr": np.zeros((3, *shape))}
