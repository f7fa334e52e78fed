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
   forest drag, implicit (backward Euler on |u|, solved by safeguarded Newton or, for
   μ(I), Halley on the equivalent cubic): they can
   stop a cell but never reverse its momentum, and hold it at rest while the driving is
   below the threshold;
5. order 2: SSP-RK2 (Heun) of two such Euler stages; a cell whose momentum the second
   stage set to zero stays at rest (its momentum is not averaged).

The formula of each friction law is the scalar form of the physics functions
(:mod:`pillarflow.physics`); ``tests/unit/transient`` asserts that both agree.

Implementation (for speed, one core): one numba call per time step
(:data:`STEP_KERNELS`), specialised at compile time on the friction law and the order
(constant arguments, one compiled variant each), so that the law's formula is inlined
in the cell loop with no dispatch. Each Euler stage is a single sweep over the rows, and
every pass along a row is a loop over 1-D contiguous views (row slices, offset views for
the neighbours, indices from 0, no carried dependence, branches written as selects), so
that LLVM vectorises it (SIMD). Per row: the primitives (u, v, c) and the dry flags into
a ring of four row buffers, and the held flags where a cell is at rest; at order 2 the
limited slopes of h, u, v once per cell (x: the row; y: a ring of two rows); the x-face
fluxes and the y-face fluxes above the row (HLL, branch-free; the y faces below are
kept from the previous row in a ring of two rows of y fluxes); the explicit update and
gravity into row buffers; the implicit friction; the new cells with the Heun average
(order 2) and their CFL rate (returned for the next ``stable_dt``). For μ(I) the
implicit friction is the positive root of a cubic: two unconditional Halley steps from
the previous speed (or from the bracket bound when that speed is 0 or outside the
bracket), vectorised over the row, then the stopping test of the safeguarded
Halley iteration :func:`_fspeed_mu_i`; the rare cells where a step leaves the bracket
or the test fails are redone by that scalar solve. The other laws use safeguarded
Newton (scalar). At first order the stage is done in place (a cell's old value is read
by no later face); at second order stage 1 writes the work array ``q1`` and stage 2
writes the Heun average straight into ``q``. No array is allocated per step, and the
kernels are compiled without NRT (the row views then cost no reference counting).
Fast-math flags keep NaN/inf semantics (no ``nnan``/``ninf``): results agree with the
oracle to round-off.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numba.core import options as _numba_options

from .._numba_cache import cache_option

# fast-math without 'nnan'/'ninf': NaN and infinities keep their IEEE meaning
_FM = {"nsz", "arcp", "contract", "afn"}
# no NRT: nothing here allocates, and the row views of the sweep then cost no reference
# counting calls (about 90 views per row and stage)
# no NRT: nothing in the kernels allocates, and row views then cost no reference counting;
# ``_nrt`` is a private numba option, so it is only passed where this numba knows it
_NO_NRT = {"_nrt": False} if "_nrt" in vars(_numba_options.DefaultOptions) else {}
_JIT = {"cache": cache_option(__file__), "error_model": "numpy", "fastmath": _FM, **_NO_NRT}
_INL = _JIT  # LLVM inlines these small kernels; numba-IR inlining compiles far slower

# boundary codes (pillarflow.transient.boundaries.BC)
_PERIODIC, _WALL, _OUTFLOW, _INFLOW = 0, 1, 2, 3
NG = 2

# slots of the float parameter vector of step_kernel (see Solver)
F_DT, F_DX, F_DY, F_G, F_GC, F_GSIN, F_HDRY, F_QIN, F_HIN, F_BETA, F_CD = range(11)
N_FPAR = 11


@njit(**_INL)
def _lfac(kind, p0, p1, p2, p3, p4, h, gc, g):
    if kind == 0:
        return 2.5 * p3 / math.sqrt(p4 * gc * h * h * h)
    if kind == 1:
        return 1.0 / math.sqrt(gc * h)
    if kind == 3:
        return g / (gc * p1 * h)
    return 0.0


@njit(**_INL)
def _mu(kind, p0, p1, p2, p3, p4, h, s, a, chid):
    if kind == 0:  # mu(I), I = a s, a = 5 d / (2 sqrt(phi g cos h^3))
        r = 1.0 / (a * s + p2)
        dmu = p1 - p0
        return p0 + dmu * (a * s) * r, dmu * a * p2 * (r * r)
    if kind == 1:  # Pouliquen-Forterre: mu_stop(h beta / max(Fr, beta)), Fr = a s
        t1 = p0 + p4 * chid
        fr = s * a
        if fr <= p3:
            return (h * t1 + p2 * p1) / (h + p2), 0.0
        hp = h * p3 / fr
        r = 1.0 / (hp + p2)
        return (hp * t1 + p2 * p1) * r, (hp / s) * p2 * (p1 - t1) * (r * r)
    if kind == 2:  # Coulomb
        return p0, 0.0
    # Voellmy: mu + s^2 g / (g cos xi h)
    return p0 + a * s * s, 2.0 * a * s


@njit(**_INL)
def _mus(kind, p0, p1, p2, p3, p4, h, chid):
    if kind == 1:
        t1 = p0 + p4 * chid
        return (h * t1 + p2 * p1) / (h + p2)
    return p0


@njit(**_INL)
def _mu_i_cubic(mu1, mu2, i0, h, m, dt, gc, a, chid, beta, cd):
    """τ(0) and the coefficients of the μ(I) friction cubic of :func:`_fspeed_mu_i`:
    (τ0, C0, K, c3, c2, c1, c0·I0) with P(s) = c3 s³ + c2 s² + c1 s + C0 I0."""
    tau0 = gc * h * (mu1 + beta * chid * h)
    c0 = dt * tau0 - m
    k = dt * cd * chid * h
    d = dt * gc * h * (mu2 - mu1)
    return tau0, c0, k, k * a, k * i0 + h * a, h * i0 + (c0 + d) * a, c0 * i0


@njit(**_INL)
def _fspeed_mu_i(mu1, mu2, i0, h, m, dt, gc, a, chid, beta, cd, s_guess):
    """Implicit μ(I) friction speed as the positive root of a cubic (Halley).

    h s + dt τ(s) = m with τ = g cosθ h (μ1 + Δμ a s/(a s + I0) + βχD h) + C_d χD h s²,
    multiplied by a s + I0 > 0, is P(s) = K a s³ + (K I0 + h a) s² + (h I0 + (C0 + D) a) s
    + C0 I0 = 0 with K = dt C_d χD h, D = dt g cosθ h Δμ, C0 = dt τ(0) − m < 0 (the cell
    moves): one positive root (Descartes), P < 0 below it and > 0 above, P convex on
    s > 0, and root ≤ −C0/h. Halley's iteration from the warm start (or the bound),
    safeguarded by the sign bracket; it stops when the predicted next correction
    |A| c³ (A = (P''/(2P'))² − P'''/(6P'), c the last step) is below round-off.
    """
    tau0, c0, k, c3, c2, c1, cc = _mu_i_cubic(mu1, mu2, i0, h, m, dt, gc, a, chid, beta, cd)
    if m <= dt * tau0:
        return 0.0
    lo = 0.0
    hi = -c0 / h
    if 0.0 < s_guess < hi:
        s = s_guess
    else:
        s = hi
        if k > 0.0:
            s = min(s, math.sqrt(-c0 / k))
    for _ in range(60):
        f = ((c3 * s + c2) * s + c1) * s + cc
        if f > 0.0:
            hi = s
        elif f < 0.0:
            lo = s
        else:
            return s
        df = (3.0 * c3 * s + 2.0 * c2) * s + c1
        d2 = 6.0 * c3 * s + 2.0 * c2
        den = 2.0 * df * df - f * d2
        if df > 0.0 and den > 0.0:
            c = 2.0 * f * df / den
            s_new = s - c
            if not (lo < s_new < hi):
                s_new = 0.5 * (lo + hi)
                c = 0.0
        else:
            s_new = 0.5 * (lo + hi)
            c = 0.0
        ac = abs(s_new - s)
        if ac <= 1e-14 * s_new or hi - lo <= 1e-16 * hi:
            return s_new
        # predicted next correction |A| c^3 below 1e-16 s: s_new is the root to round-off
        if c != 0.0 and (d2 * d2 + 4.0 * c3 * abs(df)) * (ac * ac * ac) <= 4e-16 * df * df * s_new:
            return s_new
        s = s_new
    return s


@njit(**_INL)
def _fspeed(kind, p0, p1, p2, p3, p4, h, m, dt, gc, a, chid, beta, cd, s_guess):
    """The implicit friction speed with the law factor ``a`` = _lfac (precomputed)."""
    if kind == 0:
        return _fspeed_mu_i(p0, p1, p2, h, m, dt, gc, a, chid, beta, cd, s_guess)
    tau0 = gc * h * (_mus(kind, p0, p1, p2, p3, p4, h, chid) + beta * chid * h)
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
        mu, dmu = _mu(kind, p0, p1, p2, p3, p4, h, hi, a, chid)
        tau = gch * (mu + bch) + cdh * hi * hi
        s = hi - dt * tau / h
        if s <= lo:
            s = 0.5 * hi
    c_prev = 0.0  # the previous Newton correction (0: none, or a bisection step)
    for _ in range(80):
        mu, dmu = _mu(kind, p0, p1, p2, p3, p4, h, s, a, chid)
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
        # quadratic convergence observed: the next correction would be about
        # |c|^3 / c_prev^2; below 1e-15 s it is round-off, so s_new is the root
        if c != 0.0 and c_prev != 0.0 and ac * ac * ac <= 1e-15 * s_new * c_prev * c_prev:
            return s_new
        c_prev = c
        s = s_new
    return s


@njit(**_INL)
def _unpack(p):
    """The law parameter vector as five scalars (missing ones 0)."""
    n = p.shape[0]
    return (p[0] if n > 0 else 0.0, p[1] if n > 1 else 0.0, p[2] if n > 2 else 0.0,
            p[3] if n > 3 else 0.0, p[4] if n > 4 else 0.0)


@njit(**_JIT)
def law_factor(kind, p, h, gc, g):
    """The speed-independent factor of law ``kind`` at thickness h (computed once per
    cell): a = I_b/|u| for μ(I), 1/√(g cosθ h) for Pouliquen–Forterre, g/(g cosθ ξ h) for
    Voellmy."""
    p0, p1, p2, p3, p4 = _unpack(p)
    return _lfac(kind, p0, p1, p2, p3, p4, h, gc, g)


@njit(**_JIT)
def mu_law_f(kind, p, h, s, a, chid):
    """(μ, dμ/d|u|) of law ``kind`` at thickness h and speed s, with a = law_factor."""
    p0, p1, p2, p3, p4 = _unpack(p)
    return _mu(kind, p0, p1, p2, p3, p4, h, s, a, chid)


@njit(**_JIT)
def mu_law(kind, p, h, s, gc, g, chid):
    """(μ, dμ/d|u|) of law ``kind`` at thickness h and speed s (gc = g cos θ)."""
    p0, p1, p2, p3, p4 = _unpack(p)
    return _mu(kind, p0, p1, p2, p3, p4, h, s, _lfac(kind, p0, p1, p2, p3, p4, h, gc, g),
               chid)


@njit(**_JIT)
def mu_static(kind, p, h, chid):
    """Static friction μ_s(h): the yield threshold of a layer at rest."""
    p0, p1, p2, p3, p4 = _unpack(p)
    return _mus(kind, p0, p1, p2, p3, p4, h, chid)


@njit(**_JIT)
def friction_speed(kind, p, h, m, dt, gc, g, chid, beta, cd, s_guess=-1.0):
    """New speed s ≥ 0 solving h s + dt τ(s) = m (m = |momentum| after the explicit step).

    τ(s) = g cosθ h (μ(h, s) + β χD h) + C_d χD h s² is the friction plus forest drag per
    unit area over ρ. Returns 0 when m ≤ dt τ(0) (the flow stops, never reverses).
    ``s_guess`` (e.g. the speed before the step) starts the safeguarded iteration (Halley
    on the cubic for μ(I), bracket [0, (m − dt τ(0))/h]; Newton otherwise, bracket
    [0, m/h]) when it lies inside the bracket.
    """
    p0, p1, p2, p3, p4 = _unpack(p)
    a = _lfac(kind, p0, p1, p2, p3, p4, h, gc, g)
    return _fspeed(kind, p0, p1, p2, p3, p4, h, m, dt, gc, a, chid, beta, cd, s_guess)


@njit(**_JIT)
def _src_index(kind, lo, k, n):
    # interior cells only, also for n < NG (boundaries._side_x has the same rule)
    if lo:
        if kind == _PERIODIC:
            return NG + (n - 1 - k) % n
        if kind == _OUTFLOW:
            return NG
        return NG + min(k, n - 1)
    if kind == _PERIODIC:
        return NG + k % n
    if kind == _OUTFLOW:
        return n + NG - 1
    return NG + max(n - 1 - k, 0)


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


@njit(**_INL)
def _slope(a, b, c, limiter):
    """Limited slope of the middle of three values (branch-free selects)."""
    dl = b - a
    dr = c - b
    if limiter == 0:  # minmod
        s = min(dl, dr) if dl > 0.0 else max(dl, dr)
    else:  # monotonized central
        m = min(2.0 * abs(dl), 2.0 * abs(dr), 0.5 * abs(dl + dr))
        s = m if dl > 0.0 else -m
    return 0.0 if dl * dr <= 0.0 else s


@njit(**_INL)
def _hll(hl, ul, vl, cl, hr, ur, vr, cr, gc):
    """HLL flux (mass, normal momentum, tangential momentum) with Einfeldt speeds;
    c = √(g cosθ h) of each side."""
    # branch-free: with sl clipped to <= 0 and sr to >= 0 the HLL formula is the upwind
    # flux when all waves go one way (so the face loop can be vectorised)
    sl = min(min(ul - cl, ur - cr), 0.0)
    sr = max(max(ul + cl, ur + cr), 0.0)
    f0l = hl * ul
    f0r = hr * ur
    f1l = hl * ul * ul + 0.5 * gc * hl * hl
    f1r = hr * ur * ur + 0.5 * gc * hr * hr
    f2l = hl * ul * vl
    f2r = hr * ur * vr
    den = sr - sl
    inv = 1.0 / den if den > 0.0 else 0.0
    ss = sl * sr
    return ((sr * f0l - sl * f0r + ss * (hr - hl)) * inv,
            (sr * f1l - sl * f1r + ss * (hr * ur - hl * ul)) * inv,
            (sr * f2l - sl * f2r + ss * (hr * vr - hl * vl)) * inv)


@njit(**_INL)
def _prim_row(h, mx, my, u, v, c, ine, n, gc, h_dry):
    """Primitives u, v, c = √(g cosθ h) of a row and its dry flags (1-D views); returns
    the number of wet cells at rest (momentum exactly 0: the candidates to be held)."""
    n_rest = 0
    for i in range(n):
        hh = h[i]
        dry = hh <= h_dry
        m1 = mx[i]
        m2 = my[i]
        inv = 1.0 / hh
        u[i] = 0.0 if dry else m1 * inv
        v[i] = 0.0 if dry else m2 * inv
        c[i] = math.sqrt(gc * hh)
        ine[i] = dry
        n_rest += 1 if (m1 == 0.0) & (m2 == 0.0) & (not dry) else 0
    return n_rest


@njit(**_INL)
def _held_row(hc, hw, he, hs, hn, mx, my, chid, ine, n, dx, dy, gc, g_sin, h_dry, two_d,
              kind, p0, p1, p2, p3, p4, beta):
    """Adds the *held* flags (at rest, driving not above the yield threshold) to the dry
    flags ``ine`` of the cells of a row (views centred on the cells; w/e/s/n neighbours)."""
    for i in range(n):
        h = hc[i]
        px = g_sin * h - 0.25 * gc * (he[i] ** 2 - hw[i] ** 2) / dx
        py = 0.0
        if two_d:
            py = -0.25 * gc * (hn[i] ** 2 - hs[i] ** 2) / dy
        cc = chid[i]
        thr = gc * h * (_mus(kind, p0, p1, p2, p3, p4, h, cc) + beta * cc * h)
        held = (h > h_dry) & (mx[i] == 0.0) & (my[i] == 0.0) & (px * px + py * py <= thr * thr)
        ine[i] = ine[i] | held


@njit(**_INL)
def _prep_row(q, prim, inert, r, held_lo, held_hi, chid, dx, dy, gc, g_sin, h_dry, kind, p,
              beta, two_d):
    """Primitives u, v, c = √(g cosθ h) of row r into ring slot r & 3, and its *inert*
    flags (held at rest below the yield threshold, or dry): the faces between two inert
    cells are locked."""
    p0, p1, p2, p3, p4 = _unpack(p)
    nxt = q.shape[2]
    k = r & 3
    n_rest = _prim_row(q[0, r], q[1, r], q[2, r], prim[k, 0], prim[k, 1], prim[k, 2],
                       inert[k], nxt, gc, h_dry)
    if n_rest > 0 and held_lo <= r < held_hi:  # (no cell at rest: none is held)
        rs = r - 1 if two_d else r
        rn = r + 1 if two_d else r
        _held_row(q[0, r, 1:], q[0, r, 0:], q[0, r, 2:], q[0, rs, 1:], q[0, rn, 1:],
                  q[1, r, 1:], q[2, r, 1:], chid[r, 1:], inert[k, 1:], nxt - 2, dx, dy, gc,
                  g_sin, h_dry, two_d, kind, p0, p1, p2, p3, p4, beta)


@njit(**_INL)
def _faces(ha, hb, hm, hp, ua, ub, um, up, va, vb, vm, vp, ca, cb, ia, ib, f0, f1, f2, n, gc,
           order, limiter):
    """Fluxes (mass, normal, tangential momentum) across n faces between cells a
    (left/below) and b, from 1-D views of their h, normal and tangential velocities, c and
    inert flags; m, p: a's upwind and b's downwind neighbours (order 2). A face between
    two inert cells is locked: no mass flux, the centred pressure. Branch-free (the
    loop vectorises)."""
    for t in range(n):
        h0 = ha[t]
        h1 = hb[t]
        if order == 2:
            hl = h0 + 0.5 * _slope(hm[t], h0, h1, limiter)
            hr = h1 - 0.5 * _slope(h0, h1, hp[t], limiter)
            u0 = ua[t]
            u1 = ub[t]
            ul = u0 + 0.5 * _slope(um[t], u0, u1, limiter)
            ur = u1 - 0.5 * _slope(u0, u1, up[t], limiter)
            v0 = va[t]
            v1 = vb[t]
            vl = v0 + 0.5 * _slope(vm[t], v0, v1, limiter)
            vr = v1 - 0.5 * _slope(v0, v1, vp[t], limiter)
            a0, a1, a2 = _hll(hl, ul, vl, math.sqrt(gc * hl), hr, ur, vr, math.sqrt(gc * hr),
                              gc)
        else:
            a0, a1, a2 = _hll(h0, ua[t], va[t], ca[t], h1, ub[t], vb[t], cb[t], gc)
        lock = ia[t] & ib[t]
        f0[t] = 0.0 if lock else a0
        f1[t] = 0.25 * gc * (h0 * h0 + h1 * h1) if lock else a1
        f2[t] = 0.0 if lock else a2


@njit(**_INL)
def _slopes(hm, h0, hp, um, u0, up, vm, v0, vp, sh, su, sv, n, limiter):
    """Limited slopes of h, u, v of n cells (1-D views of the cells and their two
    neighbours along the direction). Branch-free (vectorises)."""
    for t in range(n):
        sh[t] = _slope(hm[t], h0[t], hp[t], limiter)
        su[t] = _slope(um[t], u0[t], up[t], limiter)
        sv[t] = _slope(vm[t], v0[t], vp[t], limiter)


@njit(**_INL)
def _faces2(ha, hb, ua, ub, va, vb, sha, shb, sua, sub, sva, svb, ia, ib, f0, f1, f2, n, gc):
    """Order 2 form of :func:`_faces`: the MUSCL states from the precomputed limited
    slopes of the cells (``_slopes``; each slope is computed once, not once per face)."""
    for t in range(n):
        h0 = ha[t]
        h1 = hb[t]
        hl = h0 + 0.5 * sha[t]
        hr = h1 - 0.5 * shb[t]
        ul = ua[t] + 0.5 * sua[t]
        ur = ub[t] - 0.5 * sub[t]
        vl = va[t] + 0.5 * sva[t]
        vr = vb[t] - 0.5 * svb[t]
        a0, a1, a2 = _hll(hl, ul, vl, math.sqrt(gc * hl), hr, ur, vr, math.sqrt(gc * hr), gc)
        lock = ia[t] & ib[t]
        f0[t] = 0.0 if lock else a0
        f1[t] = 0.25 * gc * (h0 * h0 + h1 * h1) if lock else a1
        f2[t] = 0.0 if lock else a2


@njit(**_INL)
def _yslopes(q, prim, gyb, r, nx, limiter):
    """Limited y slopes of h, u, v of the cells of row r into gyb[b:b+3], b = 20 + 3 (r & 1)
    (a ring of two rows)."""
    b = 20 + 3 * (r & 1)
    km, k, kp = (r - 1) & 3, r & 3, (r + 1) & 3
    s = NG
    _slopes(q[0, r - 1, s:], q[0, r, s:], q[0, r + 1, s:], prim[km, 0, s:], prim[k, 0, s:],
            prim[kp, 0, s:], prim[km, 1, s:], prim[k, 1, s:], prim[kp, 1, s:], gyb[b, s:],
            gyb[b + 1, s:], gyb[b + 2, s:], nx, limiter)


@njit(**_INL)
def _yfaces(q, prim, inert, gyb, j, nx, gc, order, limiter):
    """Fluxes across the y faces above the cells of row j into gyb[o:o+3] (mass, x and y
    momentum), o = 0 for odd j, 6 for even j (a ring of two rows of y faces). Order 2:
    from the y slopes of rows j and j+1 (``_yslopes``)."""
    o = 0 if j & 1 else 6
    k, k1, km, k2 = j & 3, (j + 1) & 3, (j - 1) & 3, (j + 2) & 3
    s = NG
    if order == 2:
        b = 20 + 3 * (j & 1)
        b1 = 20 + 3 * ((j + 1) & 1)
        # normal velocity v (slope row b + 2), tangential u (b + 1)
        _faces2(q[0, j, s:], q[0, j + 1, s:], prim[k, 1, s:], prim[k1, 1, s:],
                prim[k, 0, s:], prim[k1, 0, s:], gyb[b, s:], gyb[b1, s:], gyb[b + 2, s:],
                gyb[b1 + 2, s:], gyb[b + 1, s:], gyb[b1 + 1, s:], inert[k, s:], inert[k1, s:],
                gyb[o, s:], gyb[o + 2, s:], gyb[o + 1, s:], nx, gc)
        return
    _faces(q[0, j, s:], q[0, j + 1, s:], q[0, j - 1, s:], q[0, j + 2, s:],
           prim[k, 1, s:], prim[k1, 1, s:], prim[km, 1, s:], prim[k2, 1, s:],
           prim[k, 0, s:], prim[k1, 0, s:], prim[km, 0, s:], prim[k2, 0, s:],
           prim[k, 2, s:], prim[k1, 2, s:], inert[k, s:], inert[k1, s:],
           gyb[o, s:], gyb[o + 2, s:], gyb[o + 1, s:], nx, gc, order, limiter)


@njit(**_INL)
def _explicit_row(h, m1, m2, fx0l, fx0r, fx1l, fx1r, fx2l, fx2r, gb0, gb1, gb2, ga0, ga1,
                  ga2, hn_b, mx_b, my_b, n, rx, ry, dtgs, two_d):
    """Explicit flux update and gravity of the cells of a row into buffers (gb, ga: the
    y fluxes below and above the row). Branch-free (vectorises)."""
    for t in range(n):
        hn = h[t] - rx * (fx0r[t] - fx0l[t])
        mx = m1[t] - rx * (fx1r[t] - fx1l[t])
        my = m2[t] - rx * (fx2r[t] - fx2l[t])
        if two_d:
            hn -= ry * (ga0[t] - gb0[t])
            mx -= ry * (ga1[t] - gb1[t])
            my -= ry * (ga2[t] - gb2[t])
        mx += dtgs * hn  # gravity with the updated h, consistent with friction
        hn_b[t] = hn
        mx_b[t] = mx
        my_b[t] = my


@njit(**_INL)
def _speeds_row(hn_b, mx_b, my_b, uo, vo, m_b, so_b, a_b, n, kind, p0, p1, p2, p3, p4, gc,
                g):
    """|momentum|, the old speed (warm start of the friction solve) and the law factor
    of the cells of a row. Branch-free (vectorises)."""
    for t in range(n):
        mx = mx_b[t]
        my = my_b[t]
        m_b[t] = math.sqrt(mx * mx + my * my)
        u = uo[t]
        v = vo[t]
        so_b[t] = math.sqrt(u * u + v * v)
        a_b[t] = _lfac(kind, p0, p1, p2, p3, p4, hn_b[t], gc, g)


@njit(**_INL)
def _halley_mu_i_row(hn_b, mx_b, my_b, uo, vo, chid, fac_b, ok_b, n, h_dry, mu1, mu2, i0, p3,
                     p4, dt, gc, beta, cd):
    """μ(I) friction of the cells of a row, vectorised: the cubic of :func:`_fspeed_mu_i`
    from the same warm start, two unconditional Halley steps, then its convergence test
    on the second step. ``ok_b`` is 0.0 (else 1.0) where a step left the bracket or the test
    failed (those cells are redone by the safeguarded scalar solve); elsewhere ``fac_b``
    is the factor s h / |m| (0: dry, at rest or stopped). Returns the number of cells
    to redo. Branch-free (vectorises)."""
    nbad = 0
    for t in range(n):
        h = hn_b[t]
        mx = mx_b[t]
        my = my_b[t]
        m = math.sqrt(mx * mx + my * my)
        u = uo[t]
        v = vo[t]
        s_guess = math.sqrt(u * u + v * v)
        a = _lfac(0, mu1, mu2, i0, p3, p4, h, gc, 0.0)
        cx = chid[t]
        tau0, c0, k, c3, c2, c1, cc = _mu_i_cubic(mu1, mu2, i0, h, m, dt, gc, a, cx, beta, cd)
        moving = (h > h_dry) & (m != 0.0) & (m > dt * tau0)
        hi = -c0 / h
        s0 = min(hi, math.sqrt(-c0 / k)) if k > 0.0 else hi
        s = s_guess if (0.0 < s_guess) & (s_guess < hi) else s0
        # Halley step 1
        f = ((c3 * s + c2) * s + c1) * s + cc
        df = (3.0 * c3 * s + 2.0 * c2) * s + c1
        d2 = 6.0 * c3 * s + 2.0 * c2
        den = 2.0 * df * df - f * d2
        s1 = s - 2.0 * f * df / den
        good = (df > 0.0) & (den > 0.0) & (0.0 < s1) & (s1 < hi)
        # Halley step 2 and the convergence test of _fspeed_mu_i
        f = ((c3 * s1 + c2) * s1 + c1) * s1 + cc
        df = (3.0 * c3 * s1 + 2.0 * c2) * s1 + c1
        d2 = 6.0 * c3 * s1 + 2.0 * c2
        den = 2.0 * df * df - f * d2
        s2 = s1 - 2.0 * f * df / den
        good = good & (df > 0.0) & (den > 0.0) & (0.0 < s2) & (s2 < hi)
        ac = abs(s2 - s1)
        conv = (ac <= 1e-14 * s2) | ((d2 * d2 + 4.0 * c3 * abs(df)) * (ac * ac * ac)
                                     <= 4e-16 * df * df * s2)
        fac_b[t] = s2 * h / m if moving else 0.0
        ok = good & conv
        bad = moving & (not ok)
        ok_b[t] = 0.0 if bad else 1.0
        nbad += 1 if bad else 0
    return nbad


@njit(**_INL)
def _friction_row(hn_b, m_b, so_b, a_b, chid, fac_b, n, h_dry, kind, p0, p1, p2, p3, p4, dt,
                  gc, beta, cd):
    """Implicit friction of the cells of a row: the factor s h / |m| by which the
    momentum is scaled (0 for a dry or stopped cell)."""
    for t in range(n):
        hn = hn_b[t]
        m = m_b[t]
        fac = 0.0
        if hn > h_dry and m != 0.0:
            # warm start: the speed before the step (0 for a dry cell: no start)
            s = _fspeed(kind, p0, p1, p2, p3, p4, hn, m, dt, gc, a_b[t], chid[t], beta, cd,
                        so_b[t])
            fac = s * hn / m
        fac_b[t] = fac


@njit(**_INL)
def _write_row(hn_b, mx_b, my_b, fac_b, d0, d1, d2, rate_b, n, average, want_rate, h_dry, gc,
               rdx, rdy, two_d):
    """Writes the new cells of a row (``average``: the Heun average with the stopped-cell
    rule) and, if ``want_rate``, the CFL rate of each written cell into ``rate_b`` (0 for
    a dry cell). Branch-free (vectorises)."""
    for t in range(n):
        fac = fac_b[t]
        hn = hn_b[t]
        stop = fac == 0.0  # dry, at rest, or stopped by friction
        nu = 0.0 if stop else mx_b[t] * fac
        nv = 0.0 if stop else my_b[t] * fac
        if average:
            hn = 0.5 * (d0[t] + hn)
            # stopped by friction in the last stage: stays stopped (the Heun average
            # alone would only halve the momentum each step)
            stopped = (nu == 0.0) & (nv == 0.0)
            nu = 0.0 if stopped else 0.5 * (d1[t] + nu)
            nv = 0.0 if stopped else 0.5 * (d2[t] + nv)
        d0[t] = hn
        d1[t] = nu
        d2[t] = nv
        if want_rate:
            c = math.sqrt(gc * hn)
            inv_h = 1.0 / hn
            a = (abs(nu) * inv_h + c) * rdx
            if two_d:
                a += (abs(nv) * inv_h + c) * rdy
            rate_b[t] = a if hn > h_dry else 0.0


@njit(**_INL)
def _stage(q, dst, average, want_rate, prim, inert, gyb, chid, fp, bc, order, limiter,
           two_d, kind, p):
    """One forward-Euler stage of q, written into dst (``average``: dst ← ½(dst + new),
    the Heun step, with the stopped-cell rule). dst may be q itself at first order.

    Returns (Σ_rows upslope mass flux, Σ_rows downslope mass flux, CFL rate of the
    written state or 0 unless ``want_rate``)."""
    dt = fp[F_DT]
    dx = fp[F_DX]
    dy = fp[F_DY]
    g = fp[F_G]
    gc = fp[F_GC]
    g_sin = fp[F_GSIN]
    h_dry = fp[F_HDRY]
    q_in = fp[F_QIN]
    h_in = fp[F_HIN]
    beta = fp[F_BETA]
    cd = fp[F_CD]
    p0, p1, p2, p3, p4 = _unpack(p)
    nyt, nxt = q.shape[1], q.shape[2]
    nx, ny = nxt - 2 * NG, nyt - 2 * NG
    fill_ghosts(q, bc, two_d)
    held_lo, held_hi = (1, nyt - 1) if two_d else (NG, nyt - NG)
    rx = dt / dx
    ry = dt / dy
    rdx = 1.0 / dx
    rdy = 1.0 / dy
    dtgs = dt * g_sin
    inflow = bc[0] == _INFLOW and q_in > 0.0
    fin0 = q_in
    fin1 = 0.0
    if inflow:
        fin1 = q_in * (q_in / h_in) + 0.5 * gc * h_in * h_in
    reach = 2 if order == 2 else 1  # rows beyond j whose primitives a y-face needs
    if two_d:
        r_next = NG - reach
        while r_next <= NG - 1 + reach:
            _prep_row(q, prim, inert, r_next, held_lo, held_hi, chid, dx, dy, gc, g_sin,
                      h_dry, kind, p, beta, two_d)
            r_next += 1
        if order == 2:
            _yslopes(q, prim, gyb, NG - 1, nx, limiter)
            _yslopes(q, prim, gyb, NG, nx, limiter)
        _yfaces(q, prim, inert, gyb, NG - 1, nx, gc, order, limiter)
    else:
        _prep_row(q, prim, inert, NG, held_lo, held_hi, chid, dx, dy, gc, g_sin, h_dry,
                  kind, p, beta, two_d)
        r_next = NG + 1
    f_lo = 0.0
    f_hi = 0.0
    rate = 0.0
    s = NG - 1  # first x face: between cells NG-1 and NG
    for j in range(NG, NG + ny):
        if two_d:
            while r_next <= j + reach:
                _prep_row(q, prim, inert, r_next, held_lo, held_hi, chid, dx, dy, gc, g_sin,
                          h_dry, kind, p, beta, two_d)
                r_next += 1
        k = j & 3
        oa = 0 if j & 1 else 6  # y faces above the row (and below: ob)
        ob = 6 - oa
        # fluxes of the row first (branch-free loops over 1-D views, vectorised): x faces
        # i | i+1 into gyb[3:6], y faces above the row into gyb[oa:oa+3]
        if order == 2:
            _slopes(q[0, j, s - 1:], q[0, j, s:], q[0, j, s + 1:], prim[k, 0, s - 1:],
                    prim[k, 0, s:], prim[k, 0, s + 1:], prim[k, 1, s - 1:], prim[k, 1, s:],
                    prim[k, 1, s + 1:], gyb[17, s:], gyb[18, s:], gyb[19, s:], nx + 2, limiter)
            _faces2(q[0, j, s:], q[0, j, s + 1:], prim[k, 0, s:], prim[k, 0, s + 1:],
                    prim[k, 1, s:], prim[k, 1, s + 1:], gyb[17, s:], gyb[17, s + 1:],
                    gyb[18, s:], gyb[18, s + 1:], gyb[19, s:], gyb[19, s + 1:], inert[k, s:],
                    inert[k, s + 1:], gyb[3, s:], gyb[4, s:], gyb[5, s:], nx + 1, gc)
        else:
            _faces(q[0, j, s:], q[0, j, s + 1:], q[0, j, s - 1:], q[0, j, s + 2:],
                   prim[k, 0, s:], prim[k, 0, s + 1:], prim[k, 0, s - 1:], prim[k, 0, s + 2:],
                   prim[k, 1, s:], prim[k, 1, s + 1:], prim[k, 1, s - 1:], prim[k, 1, s + 2:],
                   prim[k, 2, s:], prim[k, 2, s + 1:], inert[k, s:], inert[k, s + 1:],
                   gyb[3, s:], gyb[4, s:], gyb[5, s:], nx + 1, gc, order, limiter)
        if inflow:
            gyb[3, NG - 1] = fin0
            gyb[4, NG - 1] = fin1
            gyb[5, NG - 1] = 0.0
        f_lo += gyb[3, NG - 1]
        f_hi += gyb[3, NG + nx - 1]
        if two_d:
            if order == 2:
                _yslopes(q, prim, gyb, j + 1, nx, limiter)
            _yfaces(q, prim, inert, gyb, j, nx, gc, order, limiter)
        # explicit update (vectorised), implicit friction, write (vectorised)
        _explicit_row(q[0, j, NG:], q[1, j, NG:], q[2, j, NG:], gyb[3, s:], gyb[3, NG:],
                      gyb[4, s:], gyb[4, NG:], gyb[5, s:], gyb[5, NG:], gyb[ob, NG:],
                      gyb[ob + 1, NG:], gyb[ob + 2, NG:], gyb[oa, NG:], gyb[oa + 1, NG:],
                      gyb[oa + 2, NG:], gyb[9, NG:], gyb[10, NG:], gyb[11, NG:], nx, rx, ry,
                      dtgs, two_d)
        if kind == 0:
            nbad = _halley_mu_i_row(gyb[9, NG:], gyb[10, NG:], gyb[11, NG:],
                                    prim[k, 0, NG:], prim[k, 1, NG:], chid[j, NG:],
                                    gyb[15, NG:], gyb[12, NG:], nx, h_dry, p0, p1, p2, p3, p4,
                                    dt, gc, beta, cd)
            # the rare cells where the two vectorised steps did not converge: the
            # safeguarded scalar solve from the same warm start
            for i in range(NG, NG + nx if nbad > 0 else NG):
                if gyb[12, i] == 0.0:
                    hn = gyb[9, i]
                    mx = gyb[10, i]
                    my = gyb[11, i]
                    m = math.sqrt(mx * mx + my * my)
                    uo = prim[k, 0, i]
                    vo = prim[k, 1, i]
                    sg = _fspeed_mu_i(p0, p1, p2, hn, m, dt, gc,
                                      _lfac(0, p0, p1, p2, p3, p4, hn, gc, g), chid[j, i],
                                      beta, cd, math.sqrt(uo * uo + vo * vo))
                    gyb[15, i] = sg * hn / m
        else:
            _speeds_row(gyb[9, NG:], gyb[10, NG:], gyb[11, NG:], prim[k, 0, NG:],
                        prim[k, 1, NG:], gyb[12, NG:], gyb[13, NG:], gyb[14, NG:], nx, kind,
                        p0, p1, p2, p3, p4, gc, g)
            _friction_row(gyb[9, NG:], gyb[12, NG:], gyb[13, NG:], gyb[14, NG:],
                          chid[j, NG:], gyb[15, NG:], nx, h_dry, kind, p0, p1, p2, p3, p4, dt,
                          gc, beta, cd)
        _write_row(gyb[9, NG:], gyb[10, NG:], gyb[11, NG:], gyb[15, NG:], dst[0, j, NG:],
                   dst[1, j, NG:], dst[2, j, NG:], gyb[16, NG:], nx, average, want_rate, h_dry,
                   gc, rdx, rdy, two_d)
        if want_rate:
            for i in range(NG, NG + nx):
                a = gyb[16, i]
                if a > rate:  # (a NaN rate is ignored, as before)
                    rate = a
    return f_lo, f_hi, rate


@njit(**_JIT)
def _step(q, q1, prim, inert, gyb, chid, fp, bc, order, limiter, two_d, kind, p):
    """One time step in place on q: forward Euler (order 1) or SSP-RK2 (order 2).

    Called with constant ``order`` and ``kind`` by the per-law entry points of
    :data:`STEP_KERNELS`, so that numba compiles one specialisation per (law, order) with
    the law's formula inlined. Returns the time-weighted sums over rows of the mass fluxes
    through the upslope and downslope faces [m²/s], and the CFL rate
    max((|u|+c)/dx + (|v|+c)/dy) of the new state [1/s].
    """
    if order == 1:
        return _stage(q, q, False, True, prim, inert, gyb, chid, fp, bc, order, limiter,
                      two_d, kind, p)
    f_lo, f_hi, _ = _stage(q, q1, False, False, prim, inert, gyb, chid, fp, bc, order,
                           limiter, two_d, kind, p)
    g_lo, g_hi, rate = _stage(q1, q, True, True, prim, inert, gyb, chid, fp, bc, order,
                              limiter, two_d, kind, p)
    return 0.5 * (f_lo + g_lo), 0.5 * (f_hi + g_hi), rate


# one entry point per friction law (compiled on first use, cached): the law code and the
# order are constants inside, so no per-cell dispatch remains


@njit(**_JIT)
def _step_mu_i(q, q1, prim, inert, gyb, chid, fp, bc, order, limiter, two_d, p):
    if order == 1:
        return _step(q, q1, prim, inert, gyb, chid, fp, bc, 1, limiter, two_d, 0, p)
    return _step(q, q1, prim, inert, gyb, chid, fp, bc, 2, limiter, two_d, 0, p)


@njit(**_JIT)
def _step_pouliquen_forterre(q, q1, prim, inert, gyb, chid, fp, bc, order, limiter, two_d,
                             p):
    if order == 1:
        return _step(q, q1, prim, inert, gyb, chid, fp, bc, 1, limiter, two_d, 1, p)
    return _step(q, q1, prim, inert, gyb, chid, fp, bc, 2, limiter, two_d, 1, p)


@njit(**_JIT)
def _step_coulomb(q, q1, prim, inert, gyb, chid, fp, bc, order, limiter, two_d, p):
    if order == 1:
        return _step(q, q1, prim, inert, gyb, chid, fp, bc, 1, limiter, two_d, 2, p)
    return _step(q, q1, prim, inert, gyb, chid, fp, bc, 2, limiter, two_d, 2, p)


@njit(**_JIT)
def _step_voellmy(q, q1, prim, inert, gyb, chid, fp, bc, order, limiter, two_d, p):
    if order == 1:
        return _step(q, q1, prim, inert, gyb, chid, fp, bc, 1, limiter, two_d, 3, p)
    return _step(q, q1, prim, inert, gyb, chid, fp, bc, 2, limiter, two_d, 3, p)


STEP_KERNELS = (_step_mu_i, _step_pouliquen_forterre, _step_coulomb, _step_voellmy)
"""Step kernels by friction-law code: ``STEP_KERNELS[kind](q, q1, prim, inert, gyb, chid,
fp, bc, order, limiter, two_d, p)`` (see :func:`_step`)."""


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
    """Work arrays of a step for a field shape (with ghosts): the stage-1 state ``q1``,
    the ring of four rows of primitives ``prim`` and inert flags ``inert``, and the row
    buffers ``gyb``: rows 0-2 and 6-8 the ring of two rows of y-face fluxes, 3-5 the x-face
    fluxes of the row, 9-16 the explicit update, friction and rate of the row's cells,
    17-19 the x slopes and 20-25 the ring of two rows of y slopes (order 2)."""
    nxt = shape[1]
    return {"q1": np.zeros((3, *shape)), "prim": np.zeros((4, 3, nxt)),
            "inert": np.zeros((4, nxt), dtype=np.bool_), "gyb": np.zeros((26, nxt))}
