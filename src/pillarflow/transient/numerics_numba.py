"""numba kernels of the finite-volume scheme (the production path).

The scheme (documented in ``docs/transient.md``; the NumPy oracle
:mod:`pillarflow.transient.numerics_numpy` implements the same steps):

1. ghost cells (:func:`fill_ghosts`);
2. *held* cells: at rest (momentum exactly 0) with the driving force per unit area over ρ,
   ``|g h sinθ e_x − ∇(½ g cosθ h²)|`` (centred differences), not above the yield
   threshold ``g cosθ h (μ_s(h) + β χ D h)``;
3. fluxes: a face between two cells each held or dry (flags of the stage's start state) is
   *locked*: a wall for each side, which takes its own view — no mass flux; a held side
   takes the centred pressure ½(P_a + P_b) (what its held test balanced), a dry side the
   wall pressure of its own depth (≤ ½ g cosθ h_dry², nothing), never the held
   neighbour's, also when it gains mass through another face in the same stage
   (:func:`_locked`) — so that a layer at rest below its yield threshold keeps h exactly
   (HLL's numerical diffusion would otherwise spread it); every other face gets the HLL
   flux (Einfeldt speeds) of piecewise-constant (order 1) or MUSCL-limited (order 2;
   minmod or MC on h, u, v) states;
4. explicit flux update, then gravity g h sinθ with the updated h; then the friction and
   forest drag, implicit (backward Euler on |u|, by the friction law's ``solve``): they can
   stop a cell but never reverse its momentum, and hold it at rest while the driving is
   below the threshold; a dry cell (h ≤ h_dry) gets zero momentum;
5. order 2: SSP-RK2 (Heun) of two such Euler stages; a cell whose momentum the second
   stage set to zero stays at rest (its momentum is not averaged), and one whose averaged
   h is dry gets zero momentum.

The friction law enters only through its compiled scalar pieces
(:class:`pillarflow.laws.LawKernels`: ``prefactor``, ``mu_dmu``, ``mu_static``,
``solve_fast``, ``solve``), passed as arguments to :func:`step`; numba compiles one
specialisation of the kernel per law, with the law's formulas inlined.

Layout of a stage: one sweep over the rows; every pass along a row is a loop over 1-D
views (row slices and offset views for the neighbours). Per row: the primitives and inert
flags of the rows a face needs (a ring of four rows, :func:`_prepare_row`); the x-face
fluxes and the y-face fluxes above the row (the y faces below are kept from the previous
row in a ring of two); the explicit update; the implicit friction (:func:`_friction_row`);
the new cells (:func:`_write_row`) and their CFL rate. At first order the stage is done in
place (a cell's old value is read by no later face); at second order stage 1 writes the
work array ``q1`` and stage 2 the Heun average into ``q``. The work arrays are allocated
once (:func:`kernel_arrays`). Performance notes: ``docs/transient.md``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, typeof
from numba.core.typing.typeof import Purpose

from ..laws._kernels import JIT_OPTIONS as _JIT

# boundary codes (pillarflow.transient.boundaries.BC)
_PERIODIC, _WALL, _OUTFLOW, _INFLOW = 0, 1, 2, 3
NG = 2

# slots of the float parameter vector ``fp`` of step (see Solver)
F_DT, F_DX, F_DY, F_G, F_GC, F_GSIN, F_HDRY, F_QIN, F_HIN, F_BETA, F_CD = range(11)
N_FPAR = 11

# ``prim[slot]`` of a row (ring of four rows, slot = row & 3): velocities and wave speed
P_U, P_V, P_C = 0, 1, 2

# rows of the row buffers ``rows`` (each a 1-D buffer along x, indexed like a grid row)
XF = 0  # x-face fluxes of the current row: mass, x momentum, y momentum (XF..XF+2); the
#        x momentum is the one the cell left of the face (side a) takes
XB = 3  # x momentum flux the cell right of an x face (side b) takes (differs at locked faces)
YF = 4  # y-face fluxes above a row: YF + 4 (row & 1) + (0 mass, 1 x momentum, 2 y momentum
#        of the cell below (side a), 3 y momentum of the cell above (side b)); ring of two
HN, MXN, MYN = 12, 13, 14  # the row's cells after the explicit update
FAC = 15  # friction factor s h/|m| by which the momentum is scaled (0: dry or stopped)
OK = 16  # 1.0 where the law's solve_fast was accepted, 0.0 where solve must redo it
RATE = 17  # CFL rate of each written cell
SX = 18  # order 2: limited x slopes of h, u, v of the row (SX..SX+2)
SY = 21  # order 2: limited y slopes of h, u, v: SY + 3 (row & 1) .. + 2 (ring of two rows)
N_ROWS = 27


@njit(**_JIT)
def _yf(j):
    """First of the four rows of y-face fluxes above row j (ring of two rows)."""
    return YF + 4 * (j & 1)


@njit(**_JIT)
def _sy(r):
    """First of the three rows of y slopes of row r (ring of two rows)."""
    return SY + 3 * (r & 1)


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


@njit(**_JIT)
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


@njit(**_JIT)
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


@njit(**_JIT)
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


@njit(**_JIT)
def _held_row(hc, hw, he, hs, hn, mx, my, chid, ine, n, dx, dy, gc, g_sin, h_dry, two_d,
              beta, mu_static, p):
    """Adds the *held* flags (at rest, driving not above the yield threshold) to the dry
    flags ``ine`` of the cells of a row (views centred on the cells; w/e/s/n neighbours)."""
    for i in range(n):
        h = hc[i]
        px = g_sin * h - 0.25 * gc * (he[i] ** 2 - hw[i] ** 2) / dx
        py = 0.0
        if two_d:
            py = -0.25 * gc * (hn[i] ** 2 - hs[i] ** 2) / dy
        cc = chid[i]
        thr = gc * h * (mu_static(p, h, cc) + beta * cc * h)
        held = (h > h_dry) & (mx[i] == 0.0) & (my[i] == 0.0) & (px * px + py * py <= thr * thr)
        ine[i] = ine[i] | held


@njit(**_JIT)
def _prepare_row(q, prim, inert, r, chid, fp, two_d, mu_static, p):
    """Primitives u, v, c of row r into ring slot r & 3, and its *inert* flags (held at
    rest below the yield threshold, or dry): the faces between two inert cells are
    locked. Held flags are set on the interior rows (and, in 2D, the first ghost rows)."""
    nyt, nxt = q.shape[1], q.shape[2]
    gc = fp[F_GC]
    k = r & 3
    n_rest = _prim_row(q[0, r], q[1, r], q[2, r], prim[k, P_U], prim[k, P_V], prim[k, P_C],
                       inert[k], nxt, gc, fp[F_HDRY])
    held_lo, held_hi = (1, nyt - 1) if two_d else (NG, nyt - NG)
    if n_rest > 0 and held_lo <= r < held_hi:  # (no cell at rest: none is held)
        rs = r - 1 if two_d else r
        rn = r + 1 if two_d else r
        _held_row(q[0, r, 1:], q[0, r, 0:], q[0, r, 2:], q[0, rs, 1:], q[0, rn, 1:],
                  q[1, r, 1:], q[2, r, 1:], chid[r, 1:], inert[k, 1:], nxt - 2, fp[F_DX],
                  fp[F_DY], gc, fp[F_GSIN], fp[F_HDRY], two_d, fp[F_BETA], mu_static, p)


@njit(**_JIT)
def _locked(h0, h1, a0, a1, a2, lock, gc, h_dry):
    """The fluxes of a face from its HLL fluxes a0, a1, a2 and its ``lock`` flag (both
    sides held or dry at the start of the stage): (mass, normal momentum taken by side a,
    by side b, tangential momentum).

    A locked face is a wall for each side, which takes its own view: no mass or tangential
    flux; a held side takes the centred pressure ¼ g cosθ (h0² + h1²) (the pressure its
    held test balanced), a dry side the wall pressure of its own depth ½ g cosθ h²
    (≤ ½ g cosθ h_dry²: nothing), never the held neighbour's, also when it gains mass
    through another face in the same stage (``docs/transient.md``, "Held material").
    Branch-free."""
    pc = 0.25 * gc * (h0 * h0 + h1 * h1)
    pa = 0.5 * gc * h0 * h0 if h0 <= h_dry else pc
    pb = 0.5 * gc * h1 * h1 if h1 <= h_dry else pc
    return (0.0 if lock else a0, pa if lock else a1, pb if lock else a1,
            0.0 if lock else a2)


@njit(**_JIT)
def _faces1(ha, hb, ua, ub, va, vb, ca, cb, ia, ib, f0, f1, f1b, f2, n, gc, h_dry):
    """Order 1 fluxes (mass, normal momentum of side a, of side b, tangential momentum)
    across n faces between cells a (left/below) and b, from 1-D views of their h, normal
    and tangential velocities, c and inert flags; a face between two inert cells is
    locked (:func:`_locked`). Branch-free (the loop vectorises)."""
    for t in range(n):
        h0 = ha[t]
        h1 = hb[t]
        a0, a1, a2 = _hll(h0, ua[t], va[t], ca[t], h1, ub[t], vb[t], cb[t], gc)
        f0[t], f1[t], f1b[t], f2[t] = _locked(h0, h1, a0, a1, a2, ia[t] & ib[t], gc, h_dry)


@njit(**_JIT)
def _slopes(hm, h0, hp, um, u0, up, vm, v0, vp, sh, su, sv, n, limiter):
    """Limited slopes of h, u, v of n cells (1-D views of the cells and their two
    neighbours along the direction). Branch-free (vectorises)."""
    for t in range(n):
        sh[t] = _slope(hm[t], h0[t], hp[t], limiter)
        su[t] = _slope(um[t], u0[t], up[t], limiter)
        sv[t] = _slope(vm[t], v0[t], vp[t], limiter)


@njit(**_JIT)
def _faces2(ha, hb, ua, ub, va, vb, sha, shb, sua, sub, sva, svb, ia, ib, f0, f1, f1b, f2, n,
            gc, h_dry):
    """Order 2 form of :func:`_faces1`: the MUSCL states from the limited slopes of the
    cells (computed once per cell by :func:`_slopes`)."""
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
        f0[t], f1[t], f1b[t], f2[t] = _locked(h0, h1, a0, a1, a2, ia[t] & ib[t], gc, h_dry)


@njit(**_JIT)
def _xfluxes(q, prim, inert, rows, j, gc, h_dry, order, limiter):
    """Fluxes across the x faces of row j into rows[XF:XF+3] and rows[XB] (face i | i+1 at
    index i, from NG−1 to NG+nx−1)."""
    nx = q.shape[2] - 2 * NG
    k = j & 3
    s = NG - 1
    h = q[0, j]
    u = prim[k, P_U]
    v = prim[k, P_V]
    if order == 2:
        _slopes(h[s - 1:], h[s:], h[s + 1:], u[s - 1:], u[s:], u[s + 1:], v[s - 1:], v[s:],
                v[s + 1:], rows[SX, s:], rows[SX + 1, s:], rows[SX + 2, s:], nx + 2, limiter)
        _faces2(h[s:], h[s + 1:], u[s:], u[s + 1:], v[s:], v[s + 1:], rows[SX, s:],
                rows[SX, s + 1:], rows[SX + 1, s:], rows[SX + 1, s + 1:], rows[SX + 2, s:],
                rows[SX + 2, s + 1:], inert[k, s:], inert[k, s + 1:], rows[XF, s:],
                rows[XF + 1, s:], rows[XB, s:], rows[XF + 2, s:], nx + 1, gc, h_dry)
    else:
        _faces1(h[s:], h[s + 1:], u[s:], u[s + 1:], v[s:], v[s + 1:], prim[k, P_C, s:],
                prim[k, P_C, s + 1:], inert[k, s:], inert[k, s + 1:], rows[XF, s:],
                rows[XF + 1, s:], rows[XB, s:], rows[XF + 2, s:], nx + 1, gc, h_dry)


@njit(**_JIT)
def _yslopes(q, prim, rows, r, limiter):
    """Limited y slopes of h, u, v of the cells of row r into rows[_sy(r):_sy(r)+3]."""
    nx = q.shape[2] - 2 * NG
    b = _sy(r)
    km, k, kp = (r - 1) & 3, r & 3, (r + 1) & 3
    s = NG
    _slopes(q[0, r - 1, s:], q[0, r, s:], q[0, r + 1, s:], prim[km, P_U, s:], prim[k, P_U, s:],
            prim[kp, P_U, s:], prim[km, P_V, s:], prim[k, P_V, s:], prim[kp, P_V, s:],
            rows[b, s:], rows[b + 1, s:], rows[b + 2, s:], nx, limiter)


@njit(**_JIT)
def _yfluxes(q, prim, inert, rows, j, gc, h_dry, order):
    """Fluxes across the y faces above the cells of row j into rows[_yf(j):_yf(j)+4]
    (mass, x momentum, y momentum of the cell below, of the cell above). Order 2: from the
    y slopes of rows j and j+1."""
    nx = q.shape[2] - 2 * NG
    o = _yf(j)
    k, k1 = j & 3, (j + 1) & 3
    s = NG
    # the normal velocity is v, the tangential u
    if order == 2:
        b = _sy(j)
        b1 = _sy(j + 1)
        _faces2(q[0, j, s:], q[0, j + 1, s:], prim[k, P_V, s:], prim[k1, P_V, s:],
                prim[k, P_U, s:], prim[k1, P_U, s:], rows[b, s:], rows[b1, s:],
                rows[b + 2, s:], rows[b1 + 2, s:], rows[b + 1, s:], rows[b1 + 1, s:],
                inert[k, s:], inert[k1, s:], rows[o, s:], rows[o + 2, s:], rows[o + 3, s:],
                rows[o + 1, s:], nx, gc, h_dry)
    else:
        _faces1(q[0, j, s:], q[0, j + 1, s:], prim[k, P_V, s:], prim[k1, P_V, s:],
                prim[k, P_U, s:], prim[k1, P_U, s:], prim[k, P_C, s:], prim[k1, P_C, s:],
                inert[k, s:], inert[k1, s:], rows[o, s:], rows[o + 2, s:], rows[o + 3, s:],
                rows[o + 1, s:], nx, gc, h_dry)


@njit(**_JIT)
def _inflow_face(rows, fp, bc):
    """Replaces the upslope x-face flux by the inflow's (an ``inflow`` boundary with
    q_in > 0: mass q_in, momentum q_in²/h_in + ½ g cosθ h_in²)."""
    q_in = fp[F_QIN]
    if bc[0] == _INFLOW and q_in > 0.0:
        h_in = fp[F_HIN]
        rows[XF, NG - 1] = q_in
        p_in = q_in * (q_in / h_in) + 0.5 * fp[F_GC] * h_in * h_in
        rows[XF + 1, NG - 1] = p_in
        rows[XB, NG - 1] = p_in
        rows[XF + 2, NG - 1] = 0.0


@njit(**_JIT)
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


@njit(**_JIT)
def _explicit_update(q, rows, j, fp, two_d):
    """The explicit step of the cells of row j (x fluxes, y fluxes below and above,
    gravity) into rows[HN], rows[MXN], rows[MYN]."""
    nx = q.shape[2] - 2 * NG
    dt = fp[F_DT]
    s = NG - 1
    ya = _yf(j)
    yb = _yf(j - 1)
    # a cell takes the side-b momentum flux of its lower face and the side-a one of its
    # upper face (they differ at locked faces, _locked)
    _explicit_row(q[0, j, NG:], q[1, j, NG:], q[2, j, NG:], rows[XF, s:], rows[XF, NG:],
                  rows[XB, s:], rows[XF + 1, NG:], rows[XF + 2, s:], rows[XF + 2, NG:],
                  rows[yb, NG:], rows[yb + 1, NG:], rows[yb + 3, NG:], rows[ya, NG:],
                  rows[ya + 1, NG:], rows[ya + 2, NG:], rows[HN, NG:], rows[MXN, NG:],
                  rows[MYN, NG:], nx, dt / fp[F_DX], dt / fp[F_DY], dt * fp[F_GSIN], two_d)


@njit(**_JIT)
def _redo_friction_row(hn_b, mx_b, my_b, uo, vo, chid, fac_b, ok_b, n, dt, gc, g, beta, cd,
                       prefactor, mu_dmu, mu_static, solve, p):
    """The law's safeguarded ``solve`` for the cells of a row whose ``solve_fast`` was not
    accepted (same warm start)."""
    for t in range(n):
        if ok_b[t] == 0.0:
            h = hn_b[t]
            mx = mx_b[t]
            my = my_b[t]
            m = math.sqrt(mx * mx + my * my)
            u = uo[t]
            v = vo[t]
            s = solve(mu_dmu, mu_static, p, h, m, dt, gc, prefactor(p, h, gc, g), chid[t],
                      beta, cd, math.sqrt(u * u + v * v))
            fac_b[t] = s * h / m


@njit(**_JIT)
def _friction_row(prim, rows, chid, j, fp, prefactor, mu_dmu, mu_static, solve, solve_row, p):
    """Implicit friction and forest drag of the cells of row j: the factor by which their
    momentum is scaled into rows[FAC]."""
    nx = rows.shape[1] - 2 * NG
    k = j & 3
    dt = fp[F_DT]
    gc = fp[F_GC]
    g = fp[F_G]
    beta = fp[F_BETA]
    cd = fp[F_CD]
    hn_b, mx_b, my_b = rows[HN, NG:], rows[MXN, NG:], rows[MYN, NG:]
    uo, vo, chid_j = prim[k, P_U, NG:], prim[k, P_V, NG:], chid[j, NG:]
    nbad = solve_row(p, hn_b, mx_b, my_b, uo, vo, chid_j, rows[FAC, NG:], rows[OK, NG:], nx,
                     fp[F_HDRY], dt, gc, g, beta, cd)
    if nbad > 0:
        _redo_friction_row(hn_b, mx_b, my_b, uo, vo, chid_j, rows[FAC, NG:], rows[OK, NG:],
                           nx, dt, gc, g, beta, cd, prefactor, mu_dmu, mu_static, solve, p)


@njit(**_JIT)
def _write_row(hn_b, mx_b, my_b, fac_b, d0, d1, d2, rate_b, n, average, want_rate, h_dry, gc,
               rdx, rdy, two_d):
    """Writes the new cells of a row (``average``: the Heun average with the stopped-cell
    rule; a cell written with h ≤ h_dry gets zero momentum, so that no dry cell carries
    any) and, if ``want_rate``, the CFL rate of each written cell into ``rate_b`` (0 for a
    dry cell). Branch-free (vectorises)."""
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
            # the average of a dry and a barely wet stage can be dry: no hidden momentum
            dry = hn <= h_dry
            nu = 0.0 if dry else nu
            nv = 0.0 if dry else nv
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


@njit(**_JIT)
def _write_cells(rows, dst, j, fp, average, want_rate, two_d):
    """The new cells of row j into dst (see :func:`_write_row`); returns their largest
    CFL rate (0 unless ``want_rate``; a NaN rate is ignored)."""
    nx = rows.shape[1] - 2 * NG
    _write_row(rows[HN, NG:], rows[MXN, NG:], rows[MYN, NG:], rows[FAC, NG:], dst[0, j, NG:],
               dst[1, j, NG:], dst[2, j, NG:], rows[RATE, NG:], nx, average, want_rate,
               fp[F_HDRY], fp[F_GC], 1.0 / fp[F_DX], 1.0 / fp[F_DY], two_d)
    rate = 0.0
    if want_rate:
        for i in range(NG, NG + nx):
            a = rows[RATE, i]
            if a > rate:
                rate = a
    return rate


@njit(**_JIT)
def _start_sweep(q, prim, inert, rows, chid, fp, order, limiter, two_d, mu_static, p):
    """Prepares the rows below the first interior row (and, in 2D, the y faces below it);
    returns the next row to prepare."""
    if not two_d:
        _prepare_row(q, prim, inert, NG, chid, fp, two_d, mu_static, p)
        return NG + 1
    reach = 2 if order == 2 else 1  # rows beyond j whose primitives a y face needs
    for r in range(NG - reach, NG + reach):
        _prepare_row(q, prim, inert, r, chid, fp, two_d, mu_static, p)
    if order == 2:
        _yslopes(q, prim, rows, NG - 1, limiter)
        _yslopes(q, prim, rows, NG, limiter)
    _yfluxes(q, prim, inert, rows, NG - 1, fp[F_GC], fp[F_HDRY], order)
    return NG + reach


@njit(**_JIT)
def _stage(q, dst, average, want_rate, prim, inert, rows, chid, fp, bc, order, limiter,
           two_d, prefactor, mu_dmu, mu_static, solve_fast, solve, solve_row, p):
    """One forward-Euler stage of q, written into dst (``average``: dst ← ½(dst + new),
    the Heun step, with the stopped-cell rule). dst may be q itself at first order.

    Returns (Σ_rows upslope mass flux, Σ_rows downslope mass flux, CFL rate of the
    written state or 0 unless ``want_rate``)."""
    nx, ny = q.shape[2] - 2 * NG, q.shape[1] - 2 * NG
    gc = fp[F_GC]
    h_dry = fp[F_HDRY]
    fill_ghosts(q, bc, two_d)
    reach = 2 if order == 2 else 1
    r_next = _start_sweep(q, prim, inert, rows, chid, fp, order, limiter, two_d, mu_static, p)
    f_lo = 0.0
    f_hi = 0.0
    rate = 0.0
    for j in range(NG, NG + ny):
        while two_d and r_next <= j + reach:
            _prepare_row(q, prim, inert, r_next, chid, fp, two_d, mu_static, p)
            r_next += 1
        _xfluxes(q, prim, inert, rows, j, gc, h_dry, order, limiter)
        _inflow_face(rows, fp, bc)
        f_lo += rows[XF, NG - 1]
        f_hi += rows[XF, NG + nx - 1]
        if two_d:
            if order == 2:
                _yslopes(q, prim, rows, j + 1, limiter)
            _yfluxes(q, prim, inert, rows, j, gc, h_dry, order)
        _explicit_update(q, rows, j, fp, two_d)
        _friction_row(prim, rows, chid, j, fp, prefactor, mu_dmu, mu_static, solve, solve_row, p)
        rate = max(rate, _write_cells(rows, dst, j, fp, average, want_rate, two_d))
    return f_lo, f_hi, rate


@njit(**_JIT)
def step(q, q1, prim, inert, rows, chid, fp, bc, order, limiter, two_d, prefactor, mu_dmu,
         mu_static, solve_fast, solve, solve_row, p):
    """One time step in place on q: forward Euler (order 1) or SSP-RK2 (order 2).

    Parameters
    ----------
    q : ndarray (3, ny+4, nx+4)
        h [m], hu, hv [m²/s] with two ghost layers; updated in place.
    q1, prim, inert, rows : ndarray
        Work arrays of :func:`kernel_arrays`.
    chid : ndarray (ny+4, nx+4)
        χ D [1/m] with ghosts.
    fp : ndarray (N_FPAR,)
        dt, dx, dy, g, g cosθ, g sinθ, h_dry, q_in, h_in, β, C_d (slots ``F_*``).
    bc : ndarray of int64 (4,)
        Boundary codes x_lo, x_hi, y_lo, y_hi.
    order, limiter, two_d : int, int, bool
        1 or 2; 0 minmod, 1 MC; 2D or 1D.
    prefactor, mu_dmu, mu_static, solve_fast, solve, solve_row : numba functions
        The friction law's compiled pieces (:class:`pillarflow.laws.LawKernels`, in its
        order); the kernel runs ``solve_row`` on each row, then ``solve`` where it left
        cells (``solve_fast`` is its scalar form, for other kernels).
    p : ndarray
        The law's parameter vector.

    Returns
    -------
    f_lo, f_hi, rate : float
        The time-weighted sums over rows of the mass fluxes through the upslope and
        downslope faces [m²/s], and the CFL rate max((|u|+c)/dx + (|v|+c)/dy) of the new
        state [1/s].
    """
    if order == 1:
        return _stage(q, q, False, True, prim, inert, rows, chid, fp, bc, 1, limiter, two_d,
                      prefactor, mu_dmu, mu_static, solve_fast, solve, solve_row, p)
    f_lo, f_hi, _ = _stage(q, q1, False, False, prim, inert, rows, chid, fp, bc, 2, limiter,
                           two_d, prefactor, mu_dmu, mu_static, solve_fast, solve, solve_row, p)
    g_lo, g_hi, rate = _stage(q1, q, True, True, prim, inert, rows, chid, fp, bc, 2, limiter,
                              two_d, prefactor, mu_dmu, mu_static, solve_fast, solve, solve_row, p)
    return 0.5 * (f_lo + g_lo), 0.5 * (f_hi + g_hi), rate


def step_entry(*args):
    """The compiled entry point of :func:`step` for the types of ``args`` (compiled, or
    loaded from the disk cache, on first use).

    Calling it skips numba's type dispatch of each call, which for the six function-typed
    arguments costs about 0.1 ms (more than a whole step of a small grid); later calls must
    pass arguments of the same types (the same law, C-contiguous writable float64 arrays of
    the same dimensions).
    """
    sig = tuple(typeof(a, Purpose.argument) for a in args)
    if sig not in step.overloads:
        step.compile(sig)
    return step.overloads[sig].entry_point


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
    """Work arrays of :func:`step` for a field shape (ny+4, nx+4), in the order of its
    arguments: the stage-1 state ``q1``; the ring of four rows of primitives ``prim``
    (slots P_U, P_V, P_C) and of inert flags ``inert``; the row buffers ``rows`` (named
    rows XF, XB, YF, HN, MXN, MYN, FAC, OK, RATE, SX, SY of this module)."""
    nxt = shape[1]
    return {"q1": np.zeros((3, *shape)), "prim": np.zeros((4, 3, nxt)),
            "inert": np.zeros((4, nxt), dtype=np.bool_), "rows": np.zeros((N_ROWS, nxt))}
