"""numba kernels of the terrain solver: finite volumes in the horizontal projection
(first order, or MUSCL + SSP-RK2 at order 2), parallel over rows, restricted to the cells
where the flow is.

State per cell (volume per unit map area and horizontal momentum per unit map area):
H = h / cos θ, (M_x, M_y) = H (u_x, u_y), with h the bed-normal thickness and (u_x, u_y)
the horizontal projection of the bed-tangent velocity. Equations (``docs/terrain.md``):

.. math::
    \\partial_t H + \\nabla\\cdot(H \\mathbf u_H) = 0

    \\partial_t (H\\mathbf u_H) + \\nabla\\cdot(H \\mathbf u_H\\otimes\\mathbf u_H
        + T P) = -c^2 H \\lambda_+ \\nabla z
        - \\frac{\\tau}{\\rho c}\\frac{\\mathbf u_H}{|\\mathbf u|}

with c = cos θ, P = ½ K g c h² · c² ... written per cell as P = ½ K g c³ H², T the metric
tensor of :mod:`~pillarflow.terrain.geometry`, |u| the tangent speed
|u|² = |u_H|² + (∇z·u_H)², and τ the basal friction plus forest drag per bed area.

One step (in :func:`advance`), three passes over the active rows (``prange``; each pass
writes only its own rows' cells or faces, so the result does not depend on the thread
count):

1. primitives u_x, u_y, P and celerities of the cells that faces will read, and their
   *inert* flags: dry (H ≤ h_dry) or *held*: at rest (momentum exactly 0) and, with all
   its faces locked, the explicit momentum M* of one step would be stopped by the implicit
   friction (c k |M*| ≤ dt τ(0), k = |u|/|u_H| along M*);
2. face fluxes: a face between two inert cells is *locked* (no mass flux, the centred
   pressure T ½(P_L + P_R), no slope transport); every other face gets the HLL flux (Davis
   speeds u ∓ √(K g c³ T_nn H), T_nn of each cell) and its slope-transport terms G_L, G_R;
   the domain edge lets mass out, never in;
3. update: a held cell whose four faces are locked keeps its state bitwise; every other
   cell takes the explicit flux update, the bed reaction −c² H λ₊ ∇z with the new H and
   the normal acceleration λ = g − D/(dt H), D the slope transport of its faces
   (:func:`_hll_g`; hydrostatic plus centripetal: the projection of the
   transported 3-D momentum onto the bed, which cannot raise the kinetic energy; λ < 0:
   detached, no reaction, tangent momentum capped at the transported one), then the
   implicit friction and drag with the normal stress ρ h c λ₊ (backward Euler on the
   tangent speed: stops, never reverses), the front-speed cap of thin cells
   (:data:`H_THIN_M`), detrainment and breakage, and its peaks, arrival time, energies
   and CFL rate.

Per-row sums (kinetic energy, dissipated energies, outflow, CFL rate, wet bounds) are
reduced serially in row order.

Order 2 (:func:`_heun_step`): the same passes twice, with minmod slopes (:func:`_slopes`)
and MUSCL face states (:func:`_fluxes2`) and the update without bookkeeping, then the Heun
average q = ½(q⁰ + q²) with the bookkeeping (:func:`_heun_book`); the active bounds are
widened by two cells.

Friction laws enter as the compiled scalar pieces of the friction-law registry
(``docs/architecture.md``: ``prefactor``, ``mu_dmu``, ``mu_static``, ``solve_fast``,
``solve``; ``solve`` only where ``solve_fast`` declines), passed as
arguments so numba specialises the kernel per law; with rasters of μ and ξ
(``use_raster``) the Voellmy law is solved per cell in closed form instead.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .._numba_cache import cache_option

_FM = {"nsz", "arcp", "contract", "afn"}
_JIT = {"cache": cache_option(__file__), "error_model": "numpy", "fastmath": _FM}

# slots of the float parameter vector
(F_DT, F_DX, F_G, F_HDRY, F_BETA, F_CD, F_HCAP, F_RHO, F_MOR, F_KDET, F_HARR, F_T,
 F_CFL, F_HTHIN, F_KEP, F_SKEP, F_CRATE, F_CURV) = range(18)
N_FPAR = 18
"""Slots F_KEP: earth-pressure coefficient K (the pressure is K ½ g c³ H²); F_SKEP: √K
(celerities); F_CRATE: max(1, √K), the celerity factor of the CFL rate (so that K = 0 still
takes the time step of K = 1); F_CURV: 1 with the centripetal part of the normal stress, 0
without (``curvature = "none"``)."""

N_FLUX = 5
"""Components of the face arrays FX, FY: mass, x- and y-momentum (normal and tangential in
:func:`_hll_g`), and the two slope-transport terms G_L, G_R of :func:`_face_row` from which
the cell update builds the centripetal impulse."""

G_FLOOR = 1e-9
"""The normal acceleration handed to the friction laws is at least ``G_FLOOR`` g (a
detached layer has none; the laws' prefactors divide by it)."""

H_THIN_M = 0.01
"""Cells thinner than this before a step get the front-speed cap (:func:`_front_speed_cap`):
the first-order update can give a cell that is just being wetted a momentum out of all
proportion to its mass (a speed of 10⁴ m/s once on the Norwegian path with μ(I), whose
friction does not grow with the speed at small h); a front cannot outrun the Ritter speed
|u| + 2c of the flow that feeds it. The cause of those speeds was a dry cell taking the
centred pressure of a locked face as momentum (fixed in :func:`_update`); since then the cap
hardly acts (the largest speeds on the Norwegian paths are the same without it) and stays
as a guard."""

# rows of the per-row reduction array
R_RATE, R_KE, R_EBED, R_EFOR, R_OUT, R_WLO, R_WHI, R_DET, R_SB, R_SF, R_SD = range(11)
N_ROWRED = 11


@njit(inline="always", **_JIT)
def _edge_flux(h, un, vt, p, tnn, ttn, outward, inert):
    """Flux through a domain-edge face from its one cell: the physical flux if the cell
    moves out through it (``outward`` = +1 for the high edge, −1 for the low edge), a wall
    (pressure only) otherwise."""
    if (not inert) and un * outward > 0.0:
        f0 = h * un
        return f0, f0 * un + tnn * p, f0 * vt + ttn * p
    return 0.0, tnn * p, ttn * p


@njit(inline="always", **_JIT)
def _tau0(mu_static, p, use_raster, mu_r, h, gc, chid, beta):
    mus = mu_r if use_raster else mu_static(p, h, chid)
    return gc * h * (mus + beta * chid * h)


@njit(parallel=True, **_JIT)
def _prims(H, MX, MY, U, V, P, CX, CY, INERT, geo_c, px, py, gc3, sgx, sgy, fx_txx, fx_txy,
           fy_tyy, fy_txy, nbd, mu_r, r0, r1, plo, phi, fp, mu_static, p, use_raster):
    """Per cell: u_x, u_y, P = ½ K g c³ H², the celerities √(K g c³ T_xx H), √(K g c³ T_yy H)
    and the inert flag (dry, or held: at rest and stopped by friction with its faces
    locked; the neighbours' P from their H)."""
    ny, nx = H.shape
    dt = fp[F_DT]
    dx = fp[F_DX]
    g = fp[F_G]
    h_dry = fp[F_HDRY]
    beta = fp[F_BETA]
    hk = 0.5 * fp[F_KEP]
    skep = fp[F_SKEP]
    k = dt / dx
    for r in prange(r0, r1):
        for i in range(plo[r], phi[r]):
            hh = H[r, i]
            mx0 = MX[r, i]
            my0 = MY[r, i]
            pc = hk * gc3[r, i] * hh * hh
            P[r, i] = pc
            sh = skep * math.sqrt(hh)
            CX[r, i] = sgx[r, i] * sh
            CY[r, i] = sgy[r, i] * sh
            if hh <= h_dry:
                U[r, i] = 0.0
                V[r, i] = 0.0
                INERT[r, i] = 1
                continue
            inv = 1.0 / hh
            U[r, i] = mx0 * inv
            V[r, i] = my0 * inv
            if mx0 != 0.0 or my0 != 0.0:
                INERT[r, i] = 0
                continue
            pw = pc
            pe = pc
            pn = pc
            ps = pc
            if i > 0:
                pw = 0.5 * (hk * gc3[r, i - 1] * H[r, i - 1] ** 2 + pc)
            if i < nx - 1:
                pe = 0.5 * (hk * gc3[r, i + 1] * H[r, i + 1] ** 2 + pc)
            if r > 0:
                pn = 0.5 * (hk * gc3[r - 1, i] * H[r - 1, i] ** 2 + pc)
            if r < ny - 1:
                ps = 0.5 * (hk * gc3[r + 1, i] * H[r + 1, i] ** 2 + pc)
            c = geo_c[r, i]
            gc2h = g * c * c * hh
            mx = -k * ((fx_txx[r, i + 1] * pe - fx_txx[r, i] * pw)
                       + (fy_txy[r + 1, i] * ps - fy_txy[r, i] * pn)) - dt * gc2h * px[r, i]
            my = -k * ((fx_txy[r, i + 1] * pe - fx_txy[r, i] * pw)
                       + (fy_tyy[r + 1, i] * ps - fy_tyy[r, i] * pn)) - dt * gc2h * py[r, i]
            q2 = mx * mx + my * my
            held = True
            if q2 > 0.0:
                pm = px[r, i] * mx + py[r, i] * my
                tau0 = _tau0(mu_static, p, use_raster, mu_r[r, i], c * hh, g * c, nbd[r, i],
                             beta)
                held = c * math.sqrt(q2 + pm * pm) <= dt * tau0
            INERT[r, i] = 1 if held else 0


@njit(inline="always", **_JIT)
def _hll_g(hl, ul, vl, pl, cl, hr, ur, vr, pr, cr, tnn, ttn, dpn, dpt):
    """HLL flux (mass, normal, tangential momentum) across a face with normal velocities u,
    tangential v, pressures P = ½ g c³ H², celerities c and the face tensor components
    T_nn, T_tn, and the slope-transport terms of the face (``docs/terrain.md``, curvature),
    sharing the speeds s_L, s_R: with Δp = p_R − p_L (``dpn``, ``dpt``: its normal and
    tangential components),

    G_L = h_R (Δp·u_R) s_L (s_R − u_R)/(s_R − s_L),
    G_R = −h_L (Δp·u_L) s_R (u_L − s_L)/(s_R − s_L),

    the HLL flux of the vertical momentum H w (w = p·u_H, the bed-tangent vertical velocity of
    each side) minus p_L (for G_L) or p_R (for G_R) dotted into the HLL flux of the advected
    horizontal momentum. Summed over a cell's faces they give how far the momentum brought
    in is from the cell's tangent plane (0 on a plane, or at rest)."""
    sl = min(min(ul - cl, ur - cr), 0.0)
    sr = max(max(ul + cl, ur + cr), 0.0)
    f0l = hl * ul
    f0r = hr * ur
    f1l = f0l * ul + tnn * pl
    f1r = f0r * ur + tnn * pr
    f2l = f0l * vl + ttn * pl
    f2r = f0r * vr + ttn * pr
    den = sr - sl
    inv = 1.0 / den if den > 0.0 else 0.0
    ss = sl * sr
    gl = hr * (dpn * ur + dpt * vr) * sl * (sr - ur) * inv
    gr = -hl * (dpn * ul + dpt * vl) * sr * (ul - sl) * inv
    return ((sr * f0l - sl * f0r + ss * (hr - hl)) * inv,
            (sr * f1l - sl * f1r + ss * (f0r - f0l)) * inv,
            (sr * f2l - sl * f2r + ss * (hr * vr - hl * vl)) * inv, gl, gr)


@njit(**_JIT)
def _face_row(hl, ul, vl, pl, cl, il, hr, ur, vr, pr, cr, ir, tnn, ttn, dpn, dpt,
              f0, f1, f2, f3, f4, n):
    """Fluxes (mass, normal, tangential momentum) and slope-transport terms
    (:func:`_hll_g`) of n interior faces from 1-D views of the cells on their two
    sides: HLL, or locked (no mass flux, the centred pressure, no slope transport) between
    two inert cells. ``dpn``, ``dpt``: the jumps of the bed slope across the faces, normal
    and tangential to them.
    Branch-free, so that LLVM can vectorise the loop."""
    for k in range(n):
        a0, a1, a2, g3, g4 = _hll_g(hl[k], ul[k], vl[k], pl[k], cl[k], hr[k], ur[k], vr[k],
                                    pr[k], cr[k], tnn[k], ttn[k], dpn[k], dpt[k])
        locked = (il[k] == 1) & (ir[k] == 1)
        pm = 0.5 * (pl[k] + pr[k])
        f0[k] = 0.0 if locked else a0
        f1[k] = tnn[k] * pm if locked else a1
        f2[k] = ttn[k] * pm if locked else a2
        f3[k] = 0.0 if locked else g3
        f4[k] = 0.0 if locked else g4


@njit(parallel=True, **_JIT)
def _fluxes(H, U, V, P, CX, CY, INERT, fx_txx, fx_txy, fy_tyy, fy_txy, DPF, FX, FY, lo, hi,
            r0, r1, rowred):
    """x-faces of rows r0..r1−1 (faces lo[r]..hi[r]) and y-faces r0..r1 (face j between
    rows j−1 and j over the union of both rows' bounds); edge outflow into rowred[R_OUT]."""
    ny, nx = H.shape
    for j in prange(r0, r1 + 1):
        out = 0.0
        if j < r1:
            r = j
            a = lo[r]
            b = hi[r]
            if b > a:
                if a == 0:
                    f0, f1, f2 = _edge_flux(H[r, 0], U[r, 0], V[r, 0], P[r, 0], fx_txx[r, 0],
                                            fx_txy[r, 0], -1.0, INERT[r, 0] == 1)
                    FX[0, r, 0] = f0
                    FX[1, r, 0] = f1
                    FX[2, r, 0] = f2
                    FX[3, r, 0] = 0.0
                    FX[4, r, 0] = 0.0
                    out -= f0
                if b == nx:
                    i = nx - 1
                    f0, f1, f2 = _edge_flux(H[r, i], U[r, i], V[r, i], P[r, i], fx_txx[r, nx],
                                            fx_txy[r, nx], 1.0, INERT[r, i] == 1)
                    FX[0, r, nx] = f0
                    FX[1, r, nx] = f1
                    FX[2, r, nx] = f2
                    FX[3, r, nx] = 0.0
                    FX[4, r, nx] = 0.0
                    out += f0
                fa = max(a, 1)
                fb = min(b, nx - 1) + 1  # interior faces fa..fb-1
                if fb > fa:
                    la = fa - 1
                    lb = fb - 1
                    _face_row(H[r, la:lb], U[r, la:lb], V[r, la:lb], P[r, la:lb],
                              CX[r, la:lb], INERT[r, la:lb], H[r, fa:fb], U[r, fa:fb],
                              V[r, fa:fb], P[r, fa:fb], CX[r, fa:fb], INERT[r, fa:fb],
                              fx_txx[r, fa:fb], fx_txy[r, fa:fb], DPF[0, r, fa:fb],
                              DPF[1, r, fa:fb], FX[0, r, fa:fb],
                              FX[1, r, fa:fb], FX[2, r, fa:fb], FX[3, r, fa:fb],
                              FX[4, r, fa:fb], fb - fa)
        # y-faces of row j: between rows j-1 (north) and j (south)
        a = nx
        b = 0
        if j > r0 and hi[j - 1] > lo[j - 1]:
            a = min(a, lo[j - 1])
            b = max(b, hi[j - 1])
        if j < r1 and hi[j] > lo[j]:
            a = min(a, lo[j])
            b = max(b, hi[j])
        if b <= a:
            rowred[R_OUT, j] = out
            continue
        if j == 0 or j == ny:
            q = 0 if j == 0 else ny - 1
            sgn = -1.0 if j == 0 else 1.0
            for i in range(a, b):
                f0, f2, f1 = _edge_flux(H[q, i], V[q, i], U[q, i], P[q, i], fy_tyy[j, i],
                                        fy_txy[j, i], sgn, INERT[q, i] == 1)
                FY[0, j, i] = f0
                FY[1, j, i] = f1
                FY[2, j, i] = f2
                FY[3, j, i] = 0.0
                FY[4, j, i] = 0.0
                out += sgn * f0
        else:
            n = j - 1
            _face_row(H[n, a:b], V[n, a:b], U[n, a:b], P[n, a:b], CY[n, a:b], INERT[n, a:b],
                      H[j, a:b], V[j, a:b], U[j, a:b], P[j, a:b], CY[j, a:b], INERT[j, a:b],
                      fy_tyy[j, a:b], fy_txy[j, a:b], DPF[2, j, a:b], DPF[3, j, a:b],
                      FY[0, j, a:b], FY[2, j, a:b], FY[1, j, a:b], FY[3, j, a:b],
                      FY[4, j, a:b], b - a)
        rowred[R_OUT, j] = out


@njit(inline="always", **_JIT)
def _minmod(a, b, c):
    """Minmod-limited slope of the middle of three values."""
    dl = b - a
    dr = c - b
    if dl * dr <= 0.0:
        return 0.0
    return min(dl, dr) if dl > 0.0 else max(dl, dr)


@njit(parallel=True, **_JIT)
def _slopes(H, U, V, SX, SY, r0, r1, plo, phi, h_dry):
    """Minmod slopes (per cell, one cell apart) of H, u_x, u_y along x (SX) and y (SY) for
    the MUSCL reconstruction of order 2; zero in dry cells and on the domain edge."""
    ny, nx = H.shape
    for r in prange(r0, r1):
        for i in range(plo[r], phi[r]):
            wet = H[r, i] > h_dry
            if wet and 0 < i < nx - 1:
                SX[0, r, i] = _minmod(H[r, i - 1], H[r, i], H[r, i + 1])
                SX[1, r, i] = _minmod(U[r, i - 1], U[r, i], U[r, i + 1])
                SX[2, r, i] = _minmod(V[r, i - 1], V[r, i], V[r, i + 1])
            else:
                SX[0, r, i] = 0.0
                SX[1, r, i] = 0.0
                SX[2, r, i] = 0.0
            if wet and 0 < r < ny - 1:
                SY[0, r, i] = _minmod(H[r - 1, i], H[r, i], H[r + 1, i])
                SY[1, r, i] = _minmod(U[r - 1, i], U[r, i], U[r + 1, i])
                SY[2, r, i] = _minmod(V[r - 1, i], V[r, i], V[r + 1, i])
            else:
                SY[0, r, i] = 0.0
                SY[1, r, i] = 0.0
                SY[2, r, i] = 0.0


@njit(**_JIT)
def _face_row2(hl, ul, vl, pl, il, shl, sul, svl, gl, cgl, hr, ur, vr, pr, ir, shr, sur, svr,
               gr, cgr, tnn, ttn, dpn, dpt, kep, skep, f0, f1, f2, f3, f4, n):
    """As :func:`_face_row` with MUSCL states: h ± ½ slope, u ± ½ slope (normal and
    tangential), P = K ½ g c³ h², c = √(K g c³ T_nn h) of the reconstructed h (``g``: g c³,
    ``cg``: √(g c³ T_nn) of each cell, ``kep``: K, ``skep``: √K); locked faces keep the
    cells' centred pressure."""
    hk = 0.5 * kep
    for k in range(n):
        a = hl[k] + 0.5 * shl[k]
        b = hr[k] - 0.5 * shr[k]
        ua = ul[k] + 0.5 * sul[k]
        va = vl[k] + 0.5 * svl[k]
        ub = ur[k] - 0.5 * sur[k]
        vb = vr[k] - 0.5 * svr[k]
        ca = skep * cgl[k] * math.sqrt(a)
        cb = skep * cgr[k] * math.sqrt(b)
        a0, a1, a2, g3, g4 = _hll_g(a, ua, va, hk * gl[k] * a * a, ca, b, ub, vb,
                                    hk * gr[k] * b * b, cb, tnn[k], ttn[k], dpn[k], dpt[k])
        locked = (il[k] == 1) & (ir[k] == 1)
        pm = 0.5 * (pl[k] + pr[k])
        f0[k] = 0.0 if locked else a0
        f1[k] = tnn[k] * pm if locked else a1
        f2[k] = ttn[k] * pm if locked else a2
        f3[k] = 0.0 if locked else g3
        f4[k] = 0.0 if locked else g4


@njit(parallel=True, **_JIT)
def _fluxes2(H, U, V, P, CX, CY, INERT, SX, SY, gc3, sgx, sgy, fx_txx, fx_txy, fy_tyy,
             fy_txy, DPF, FX, FY, lo, hi, r0, r1, rowred, kep, skep):
    """:func:`_fluxes` with the MUSCL states of order 2 at interior faces (the domain edge
    takes the cell's own state)."""
    ny, nx = H.shape
    for j in prange(r0, r1 + 1):
        out = 0.0
        if j < r1:
            r = j
            a = lo[r]
            b = hi[r]
            if b > a:
                if a == 0:
                    f0, f1, f2 = _edge_flux(H[r, 0], U[r, 0], V[r, 0], P[r, 0], fx_txx[r, 0],
                                            fx_txy[r, 0], -1.0, INERT[r, 0] == 1)
                    FX[0, r, 0] = f0
                    FX[1, r, 0] = f1
                    FX[2, r, 0] = f2
                    FX[3, r, 0] = 0.0
                    FX[4, r, 0] = 0.0
                    out -= f0
                if b == nx:
                    i = nx - 1
                    f0, f1, f2 = _edge_flux(H[r, i], U[r, i], V[r, i], P[r, i], fx_txx[r, nx],
                                            fx_txy[r, nx], 1.0, INERT[r, i] == 1)
                    FX[0, r, nx] = f0
                    FX[1, r, nx] = f1
                    FX[2, r, nx] = f2
                    FX[3, r, nx] = 0.0
                    FX[4, r, nx] = 0.0
                    out += f0
                fa = max(a, 1)
                fb = min(b, nx - 1) + 1
                if fb > fa:
                    la = fa - 1
                    lb = fb - 1
                    _face_row2(H[r, la:lb], U[r, la:lb], V[r, la:lb], P[r, la:lb],
                               INERT[r, la:lb], SX[0, r, la:lb], SX[1, r, la:lb],
                               SX[2, r, la:lb], gc3[r, la:lb], sgx[r, la:lb],
                               H[r, fa:fb], U[r, fa:fb], V[r, fa:fb], P[r, fa:fb],
                               INERT[r, fa:fb], SX[0, r, fa:fb], SX[1, r, fa:fb],
                               SX[2, r, fa:fb], gc3[r, fa:fb], sgx[r, fa:fb],
                               fx_txx[r, fa:fb], fx_txy[r, fa:fb], DPF[0, r, fa:fb],
                               DPF[1, r, fa:fb], kep, skep,
                               FX[0, r, fa:fb], FX[1, r, fa:fb], FX[2, r, fa:fb],
                               FX[3, r, fa:fb], FX[4, r, fa:fb], fb - fa)
        a = nx
        b = 0
        if j > r0 and hi[j - 1] > lo[j - 1]:
            a = min(a, lo[j - 1])
            b = max(b, hi[j - 1])
        if j < r1 and hi[j] > lo[j]:
            a = min(a, lo[j])
            b = max(b, hi[j])
        if b <= a:
            rowred[R_OUT, j] = out
            continue
        if j == 0 or j == ny:
            q = 0 if j == 0 else ny - 1
            sgn = -1.0 if j == 0 else 1.0
            for i in range(a, b):
                f0, f2, f1 = _edge_flux(H[q, i], V[q, i], U[q, i], P[q, i], fy_tyy[j, i],
                                        fy_txy[j, i], sgn, INERT[q, i] == 1)
                FY[0, j, i] = f0
                FY[1, j, i] = f1
                FY[2, j, i] = f2
                FY[3, j, i] = 0.0
                FY[4, j, i] = 0.0
                out += sgn * f0
        else:
            n = j - 1
            _face_row2(H[n, a:b], V[n, a:b], U[n, a:b], P[n, a:b], INERT[n, a:b],
                       SY[0, n, a:b], SY[2, n, a:b], SY[1, n, a:b], gc3[n, a:b], sgy[n, a:b],
                       H[j, a:b], V[j, a:b], U[j, a:b], P[j, a:b], INERT[j, a:b],
                       SY[0, j, a:b], SY[2, j, a:b], SY[1, j, a:b], gc3[j, a:b], sgy[j, a:b],
                       fy_tyy[j, a:b], fy_txy[j, a:b], DPF[2, j, a:b], DPF[3, j, a:b], kep,
                       skep, FY[0, j, a:b], FY[2, j, a:b], FY[1, j, a:b],
                       FY[3, j, a:b], FY[4, j, a:b], b - a)
        rowred[R_OUT, j] = out


@njit(parallel=True, **_JIT)
def _copy_active(H, MX, MY, H0, MX0, MY0, lo, hi, r0, r1):
    for r in prange(r0, r1):
        for i in range(lo[r], hi[r]):
            H0[r, i] = H[r, i]
            MX0[r, i] = MX[r, i]
            MY0[r, i] = MY[r, i]


@njit(parallel=True, **_JIT)
def _heun_book(H, MX, MY, H0, MX0, MY0, geo_c, px, py, sgx, sgy, hmax, smax, tarr, lo, hi,
               r0, r1, rowred, fp):
    """Order 2: q = ½(q⁰ + q²) (SSP-RK2), a cell the second stage stopped stays at rest;
    then the peaks, arrival times, kinetic energy, CFL rate and wet bounds."""
    nx = H.shape[1]
    dx = fp[F_DX]
    h_dry = fp[F_HDRY]
    harr = fp[F_HARR]
    crate = fp[F_CRATE]
    t_new = fp[F_T] + fp[F_DT]
    for r in prange(r0, r1):
        rate = 0.0
        ke = 0.0
        wlo = nx
        whi = 0
        for i in range(lo[r], hi[r]):
            hn = 0.5 * (H0[r, i] + H[r, i])
            H[r, i] = hn
            if (MX[r, i] == 0.0 and MY[r, i] == 0.0) or hn <= h_dry:
                MX[r, i] = 0.0
                MY[r, i] = 0.0
            else:
                MX[r, i] = 0.5 * (MX0[r, i] + MX[r, i])
                MY[r, i] = 0.5 * (MY0[r, i] + MY[r, i])
            mx = MX[r, i]
            my = MY[r, i]
            h = geo_c[r, i] * hn
            if h > hmax[r, i]:
                hmax[r, i] = h
            if hn > h_dry:
                pm = px[r, i] * mx + py[r, i] * my
                s = math.sqrt(mx * mx + my * my + pm * pm) / hn
                wlo = min(wlo, i)
                whi = i + 1
                ke += hn * s * s
                if s > smax[r, i]:
                    smax[r, i] = s
                if h > harr and math.isnan(tarr[r, i]):
                    tarr[r, i] = t_new
                rate = max(rate, (abs(mx) + abs(my)) / hn
                           + crate * math.sqrt(hn) * (sgx[r, i] + sgy[r, i]))
        rowred[R_RATE, r] = rate / dx
        rowred[R_KE, r] = ke
        rowred[R_WLO, r] = wlo
        rowred[R_WHI, r] = whi


@njit(inline="always", **_JIT)
def _raster_voellmy_speed(h, m, dt, gc, g, mu_c, xi_c, chid, beta, cde):
    """Closed-form implicit Voellmy speed with per-cell μ, ξ: h s + dt (τ0 + Q s²) = m,
    τ0 = gc h (μ + β χD h), Q = g/ξ + C_d,e χD h; 0 when m ≤ dt τ0."""
    tau0 = gc * h * (mu_c + beta * chid * h)
    r = m - dt * tau0
    if r <= 0.0:
        return 0.0
    q = g / xi_c + cde * chid * h
    return 2.0 * r / (h + math.sqrt(h * h + 4.0 * dt * q * r))


@njit(inline="always", **_JIT)
def _front_speed_cap(U, V, CX, CY, r, i, ny, nx, gdt):
    """Largest horizontal speed a thin cell may take (the old state's U, V, CX, CY): its own
    speed plus one step of gravity, or the Ritter front speed |u| + 2c of a neighbour."""
    cap = math.sqrt(U[r, i] ** 2 + V[r, i] ** 2) + gdt
    if i > 0:
        cap = max(cap, math.sqrt(U[r, i - 1] ** 2 + V[r, i - 1] ** 2) + 2.0 * CX[r, i - 1])
    if i < nx - 1:
        cap = max(cap, math.sqrt(U[r, i + 1] ** 2 + V[r, i + 1] ** 2) + 2.0 * CX[r, i + 1])
    if r > 0:
        cap = max(cap, math.sqrt(U[r - 1, i] ** 2 + V[r - 1, i] ** 2) + 2.0 * CY[r - 1, i])
    if r < ny - 1:
        cap = max(cap, math.sqrt(U[r + 1, i] ** 2 + V[r + 1, i] ** 2) + 2.0 * CY[r + 1, i])
    return cap


@njit(parallel=True, **_JIT)
def _update(H, MX, MY, U, V, CX, CY, INERT, FX, FY, geo_c, px, py, sgx, sgy, nbd, diam, mu_r,
            xi_r, hmax, smax, tarr, detr, broken, lo, hi, r0, r1, rowred, fp,
            prefactor, mu_dmu, mu_static, solve_fast, solve, p, use_raster, book, wgt):
    """The cell update (module docstring, pass 3). ``book``: also the peaks, arrival times,
    kinetic energy, CFL rate and wet bounds (False in the stages of order 2, where the Heun
    average does them); ``wgt`` weights the booked energies and detrainment (½ per stage)."""
    ny, nx = H.shape
    dt = fp[F_DT]
    dx = fp[F_DX]
    g = fp[F_G]
    h_dry = fp[F_HDRY]
    beta = fp[F_BETA]
    cd = fp[F_CD]
    hcap = fp[F_HCAP]
    rho = fp[F_RHO]
    mor = fp[F_MOR]
    kdet = fp[F_KDET]
    harr = fp[F_HARR]
    h_thin = fp[F_HTHIN]
    curv = fp[F_CURV]
    crate = fp[F_CRATE]
    t_new = fp[F_T] + dt
    k = dt / dx
    area0 = dx * dx
    for r in prange(r0, r1):
        rate = 0.0
        ke = 0.0
        ebed = 0.0
        efor = 0.0
        vdet = 0.0
        wlo = nx
        whi = 0
        for i in range(lo[r], hi[r]):
            if INERT[r, i] == 1:
                locked = ((i == 0 or INERT[r, i - 1] == 1)
                          and (i == nx - 1 or INERT[r, i + 1] == 1)
                          and (r == 0 or INERT[r - 1, i] == 1)
                          and (r == ny - 1 or INERT[r + 1, i] == 1))
                if locked:
                    hh = H[r, i]
                    if book and hh > h_dry:
                        wlo = min(wlo, i)
                        whi = i + 1
                        rate = max(rate, crate * math.sqrt(hh) * (sgx[r, i] + sgy[r, i]))
                    continue
            c = geo_c[r, i]
            ho = H[r, i]
            mxo = MX[r, i]
            myo = MY[r, i]
            hn = ho - k * ((FX[0, r, i + 1] - FX[0, r, i]) + (FY[0, r + 1, i] - FY[0, r, i]))
            if hn < 0.0:
                hn = 0.0
            mx = MX[r, i] - k * ((FX[1, r, i + 1] - FX[1, r, i]) + (FY[1, r + 1, i] - FY[1, r, i]))
            my = MY[r, i] - k * ((FX[2, r, i + 1] - FX[2, r, i]) + (FY[2, r + 1, i] - FY[2, r, i]))
            if ho <= h_dry:
                # a cell dry before the step takes no momentum through a locked face: no
                # mass crosses it, and its centred pressure ½(P_L + P_R) is there to balance
                # the held neighbour, not to push an empty cell (that momentum, divided by
                # the few µm wetted from an open face, gave 2.5e3 m/s on the Norwegian path)
                if i > 0 and INERT[r, i - 1] == 1:
                    mx -= k * FX[1, r, i]
                    my -= k * FX[2, r, i]
                if i < nx - 1 and INERT[r, i + 1] == 1:
                    mx += k * FX[1, r, i + 1]
                    my += k * FX[2, r, i + 1]
                if r > 0 and INERT[r - 1, i] == 1:
                    mx -= k * FY[1, r, i]
                    my -= k * FY[2, r, i]
                if r < ny - 1 and INERT[r + 1, i] == 1:
                    mx += k * FY[1, r + 1, i]
                    my += k * FY[2, r + 1, i]
            H[r, i] = hn
            if hn <= h_dry:
                MX[r, i] = 0.0
                MY[r, i] = 0.0
                if book and c * hn > hmax[r, i]:
                    hmax[r, i] = c * hn
                continue
            # bed reaction (docs/terrain.md, "Curvature"): the 3-D momentum (M*, W*) brought
            # in, W* = p·M* + D − dt g H with D the slope transport of the faces, loses its
            # component along the bed normal n = c(−p, 1): M = M* − dt c² H λ p with the
            # normal acceleration λ = g − D/(dt H) (hydrostatic plus centripetal). The
            # projection can only lower |(M, W)|. λ < 0: the layer leaves the bed (no pull,
            # no friction); its tangent momentum is capped at the 3-D one it brought in
            dcur = -k * curv * ((FX[3, r, i + 1] - FX[4, r, i])
                                + (FY[3, r + 1, i] - FY[4, r, i]))
            wn = dcur - dt * g * hn  # (W* − p·M*): −dt H λ
            if wn < 0.0:
                gc2 = c * c * wn
                mx += gc2 * px[r, i]
                my += gc2 * py[r, i]
                gcn = -c * wn / (dt * hn)  # c λ: normal stress / (ρ h)
            else:
                pmo = px[r, i] * mx + py[r, i] * my
                et = mx * mx + my * my + pmo * pmo
                e3 = mx * mx + my * my + (pmo + wn) * (pmo + wn)
                if et > e3:
                    fac = math.sqrt(e3 / et)
                    mx *= fac
                    my *= fac
                gcn = 0.0
            gcn = max(gcn, G_FLOOR * g)
            q2 = mx * mx + my * my
            h = c * hn
            gc = gcn
            chid = nbd[r, i]
            s = 0.0
            vel = 0.0
            if q2 > 0.0:
                # tangent momentum h s* = c |M*| k, k = √(1 + (p·M*)²/|M*|²)
                pm = px[r, i] * mx + py[r, i] * my
                mt = c * math.sqrt(q2 + pm * pm)
                cde = cd if h <= hcap else cd * hcap / h
                if use_raster:
                    s = _raster_voellmy_speed(h, mt, dt, gc, g, mu_r[r, i], xi_r[r, i], chid,
                                              beta, cde)
                    mu_b = mu_r[r, i] + (g * s * s / xi_r[r, i]) / (gc * h)
                else:
                    # warm start: the previous tangent speed (|M| k/H, k of this step)
                    s_guess = -1.0
                    if ho > h_dry:
                        s_guess = mt * math.sqrt((mxo * mxo + myo * myo) / q2) / (c * ho)
                    a = prefactor(p, h, gc, g)
                    s, ok = solve_fast(p, h, mt, dt, gc, a, chid, beta, cde, s_guess)
                    if not ok:
                        s = solve(mu_dmu, mu_static, p, h, mt, dt, gc, a, chid, beta, cde,
                                  s_guess)
                    mu_b = mu_dmu(p, h, s, a, chid)[0]
                # work of friction and drag over the step (per map area dx², so h A_bed =
                # H dx²): backward Euler dt τ(s) s, split into its bed and forest parts; a
                # cell that stops loses its ½ h s*², split in the ratio of τ(0)'s parts
                fb = gc * mu_b
                ff = gc * beta * chid * h + cde * chid * s * s
                if s > 0.0:
                    w = s * dt * hn
                    ebed += w * fb
                    efor += w * ff
                elif fb + ff > 0.0:
                    e_stop = 0.5 * mt * mt / (c * h) / (fb + ff)
                    ebed += e_stop * fb
                    efor += e_stop * ff
                if ho < h_thin and s > 0.0:
                    s = min(s, _front_speed_cap(U, V, CX, CY, r, i, ny, nx, g * dt) * mt
                            / (c * math.sqrt(q2)))
                if s > 0.0 and kdet > 0.0 and chid > 0.0:
                    dh = min(dt * kdet / (rho * s), h)
                    vdet += dh / c
                    efor += 0.5 * dh / c * s * s
                    detr[r, i] += wgt * dh
                    h -= dh
                    hn = h / c
                    H[r, i] = hn
                if hn <= h_dry:
                    s = 0.0
                inv = c / mt
                scale = hn * s * inv  # |M| = H s / k
                MX[r, i] = mx * scale
                MY[r, i] = my * scale
                vel = (abs(mx) + abs(my)) * s * inv
            else:
                MX[r, i] = 0.0
                MY[r, i] = 0.0
            if mor > 0.0 and chid > 0.0 and not broken[r, i]:
                d = diam[r, i]
                if d > 0.0 and 0.5 * rho * s * s * d * h * h > mor * math.pi * d * d * d / 32.0:
                    broken[r, i] = True
                    nbd[r, i] = 0.0
            if not book:
                continue
            if h > hmax[r, i]:
                hmax[r, i] = h
            if hn > h_dry:
                wlo = min(wlo, i)
                whi = i + 1
                ke += hn * s * s
                if s > smax[r, i]:
                    smax[r, i] = s
                if h > harr and math.isnan(tarr[r, i]):
                    tarr[r, i] = t_new
                rate = max(rate, vel + crate * math.sqrt(hn) * (sgx[r, i] + sgy[r, i]))
        rowred[R_EBED, r] = wgt * ebed * area0
        rowred[R_EFOR, r] = wgt * efor * area0
        rowred[R_DET, r] = wgt * vdet * area0
        if book:
            rowred[R_RATE, r] = rate / dx
            rowred[R_KE, r] = ke
            rowred[R_WLO, r] = wlo
            rowred[R_WHI, r] = whi


@njit(**_JIT)
def active_bounds(rowred, lo, hi, plo, phi, nx, d):
    """Active column bounds of each row for the next step: the wet bounds of rows r−d..r+d
    widened by d cells (material moves at most one cell per Euler stage at CFL ≤ 0.5; d =
    the number of stages), and the primitive bounds (d more cells around: the faces' and
    the slopes' neighbours). Returns (r0, r1, p0, p1): the active rows and the rows whose
    primitives are needed."""
    ny = lo.shape[0]
    r0 = ny
    r1 = 0
    for r in range(ny):
        a = nx
        b = 0
        for q in range(max(r - d, 0), min(r + d + 1, ny)):
            wl = int(rowred[R_WLO, q])
            wh = int(rowred[R_WHI, q])
            if wh > wl:
                a = min(a, wl)
                b = max(b, wh)
        if b > a:
            lo[r] = max(a - d, 0)
            hi[r] = min(b + d, nx)
            r0 = min(r0, r)
            r1 = r + 1
        else:
            lo[r] = 0
            hi[r] = 0
    p0 = max(r0 - d, 0)
    p1 = min(r1 + d, ny)
    for r in range(ny):
        a = nx
        b = 0
        for q in range(max(r - d, 0), min(r + d + 1, ny)):
            if hi[q] > lo[q]:
                a = min(a, lo[q])
                b = max(b, hi[q])
        if b > a:
            plo[r] = max(a - d, 0)
            phi[r] = min(b + d, nx)
        else:
            plo[r] = 0
            phi[r] = 0
    return r0, r1, p0, p1


@njit(**_JIT)
def wet_bounds(H, h_dry, rowred):
    """Wet column bounds of every row (for the first step)."""
    ny, nx = H.shape
    for r in range(ny):
        wlo = nx
        whi = 0
        for i in range(nx):
            if H[r, i] > h_dry:
                wlo = min(wlo, i)
                whi = i + 1
        rowred[R_WLO, r] = wlo
        rowred[R_WHI, r] = whi


@njit(**_JIT)
def initial_rate(H, MX, MY, sgx, sgy, dx, h_dry):
    """CFL rate max((|u_x| + c_x + |u_y| + c_y)/dx) of a state."""
    ny, nx = H.shape
    rate = 0.0
    for r in range(ny):
        for i in range(nx):
            hh = H[r, i]
            if hh > h_dry:
                rate = max(rate, (abs(MX[r, i]) + abs(MY[r, i])) / hh
                           + math.sqrt(hh) * (sgx[r, i] + sgy[r, i]))
    return rate / dx


@njit(**_JIT)
def advance(H, MX, MY, U, V, P, CX, CY, INERT, FX, FY, geo_c, px, py, txx, txy, tyy, fx_txx,
            fx_txy, fy_tyy, fy_txy, gc3, sgx, sgy, nbd, diam, mu_r, xi_r, hmax, smax, tarr,
            detr, broken, lo, hi, plo, phi, rowred, fp, acc, rec, t_chunk, t_end, ke_frac,
            max_steps, prefactor, mu_dmu, mu_static, solve_fast, solve, p, use_raster, order,
            H0, MX0, MY0, SX, SY, DPF):
    """Steps until the time passes ``t_chunk`` (the step is not shortened for it), reaches
    ``t_end``, the kinetic energy falls below ``ke_frac`` of its peak, the grid empties, or
    ``max_steps`` (the record buffer) is full.

    ``acc`` (float64[8]): t, rate, ke_peak, e_bed, e_forest, v_out, v_det, cell_updates;
    ``rec`` (5, max_steps): t, ke (Σ H s², times ½ρ dx² outside), v_out, v_det, n_active.
    Returns (n_steps, code): 0 running, 1 kinetic-energy stop, 2 t_end, 3 empty.

    ``order`` 1: one Euler step; 2: SSP-RK2 (Heun) of two Euler stages with MUSCL (minmod)
    states, using the copies ``H0, MX0, MY0`` and the slopes ``SX, SY``.
    """
    ny, nx = H.shape
    dx = fp[F_DX]
    cfl = fp[F_CFL]
    n = 0
    code = 0
    while n < max_steps:
        t = acc[0]
        rate = acc[1]
        r0, r1, p0, p1 = active_bounds(rowred, lo, hi, plo, phi, nx, order)
        if r1 <= r0 or rate <= 0.0:
            code = 3
            break
        dt = cfl / rate
        if t + dt >= t_end:
            dt = t_end - t
        fp[F_DT] = dt
        fp[F_T] = t
        if order == 2:
            vout = _heun_step(H, MX, MY, U, V, P, CX, CY, INERT, FX, FY, geo_c, px, py,
                              fx_txx, fx_txy, fy_tyy, fy_txy, gc3, sgx, sgy, nbd, diam, mu_r,
                              xi_r, hmax, smax, tarr, detr, broken, lo, hi, plo, phi, r0, r1,
                              p0, p1, rowred, fp, prefactor, mu_dmu, mu_static, solve_fast,
                              solve, p, use_raster, H0, MX0, MY0, SX, SY, DPF)
        else:
            vout = _euler_step(H, MX, MY, U, V, P, CX, CY, INERT, FX, FY, geo_c, px, py,
                               fx_txx, fx_txy, fy_tyy, fy_txy, gc3, sgx, sgy, nbd, diam, mu_r,
                               xi_r, hmax, smax, tarr, detr, broken, lo, hi, plo, phi, r0, r1,
                               p0, p1, rowred, fp, prefactor, mu_dmu, mu_static, solve_fast,
                               solve, p, use_raster, DPF)
        rate = 0.0
        ke = 0.0
        eb = 0.0
        ef = 0.0
        vd = 0.0
        ncell = 0
        for r in range(r0, r1):
            rate = max(rate, rowred[R_RATE, r])
            ke += rowred[R_KE, r]
            eb += rowred[R_EBED, r]
            ef += rowred[R_EFOR, r]
            vd += rowred[R_DET, r]
            ncell += hi[r] - lo[r]
        t = t + dt if dt < t_end - t else t_end
        acc[0] = t
        acc[1] = rate
        acc[3] += eb
        acc[4] += ef
        acc[5] += vout * dt * dx
        acc[6] += vd
        acc[7] += ncell
        rec[0, n] = t
        rec[1, n] = ke
        rec[2, n] = acc[5]
        rec[3, n] = acc[6]
        rec[4, n] = ncell
        n += 1
        if ke > acc[2]:
            acc[2] = ke
        if acc[2] > 0.0 and ke < ke_frac * acc[2]:
            code = 1
            break
        if t >= t_end:
            code = 2
            break
        if t >= t_chunk:
            break
    return n, code


@njit(**_JIT)
def _euler_step(H, MX, MY, U, V, P, CX, CY, INERT, FX, FY, geo_c, px, py, fx_txx, fx_txy,
                fy_tyy, fy_txy, gc3, sgx, sgy, nbd, diam, mu_r, xi_r, hmax, smax, tarr, detr,
                broken, lo, hi, plo, phi, r0, r1, p0, p1, rowred, fp, prefactor, mu_dmu,
                mu_static, solve_fast, solve, p, use_raster, DPF):
    """One first-order step (three passes); returns the edge outflow Σ f [m²/s]."""
    ny, nx = H.shape
    _prims(H, MX, MY, U, V, P, CX, CY, INERT, geo_c, px, py, gc3, sgx, sgy, fx_txx, fx_txy,
           fy_tyy, fy_txy, nbd, mu_r, p0, p1, plo, phi, fp, mu_static, p, use_raster)
    _fluxes(H, U, V, P, CX, CY, INERT, fx_txx, fx_txy, fy_tyy, fy_txy, DPF, FX, FY, lo, hi,
            r0, r1, rowred)
    vout = 0.0
    for j in range(r0, r1 + 1):
        vout += rowred[R_OUT, j]
    for j in range(ny):
        rowred[R_WLO, j] = nx
        rowred[R_WHI, j] = 0
    _update(H, MX, MY, U, V, CX, CY, INERT, FX, FY, geo_c, px, py, sgx, sgy, nbd, diam,
            mu_r, xi_r, hmax, smax, tarr, detr, broken, lo, hi, r0, r1, rowred, fp,
            prefactor, mu_dmu, mu_static, solve_fast, solve, p, use_raster, True, 1.0)
    return vout


@njit(**_JIT)
def _heun_step(H, MX, MY, U, V, P, CX, CY, INERT, FX, FY, geo_c, px, py, fx_txx, fx_txy,
               fy_tyy, fy_txy, gc3, sgx, sgy, nbd, diam, mu_r, xi_r, hmax, smax, tarr, detr,
               broken, lo, hi, plo, phi, r0, r1, p0, p1, rowred, fp, prefactor, mu_dmu,
               mu_static, solve_fast, solve, p, use_raster, H0, MX0, MY0, SX, SY, DPF):
    """One step of order 2: two Euler stages with MUSCL states, then the Heun average and
    the bookkeeping; energies, outflow and detrainment are the mean of the two stages'."""
    ny, nx = H.shape
    _copy_active(H, MX, MY, H0, MX0, MY0, lo, hi, r0, r1)
    vout = 0.0
    for r in range(r0, r1):
        rowred[R_SB, r] = 0.0
        rowred[R_SF, r] = 0.0
        rowred[R_SD, r] = 0.0
    for _stage in range(2):
        _prims(H, MX, MY, U, V, P, CX, CY, INERT, geo_c, px, py, gc3, sgx, sgy, fx_txx,
               fx_txy, fy_tyy, fy_txy, nbd, mu_r, p0, p1, plo, phi, fp, mu_static, p,
               use_raster)
        _slopes(H, U, V, SX, SY, p0, p1, plo, phi, fp[F_HDRY])
        _fluxes2(H, U, V, P, CX, CY, INERT, SX, SY, gc3, sgx, sgy, fx_txx, fx_txy, fy_tyy,
                 fy_txy, DPF, FX, FY, lo, hi, r0, r1, rowred, fp[F_KEP], fp[F_SKEP])
        for j in range(r0, r1 + 1):
            vout += 0.5 * rowred[R_OUT, j]
        _update(H, MX, MY, U, V, CX, CY, INERT, FX, FY, geo_c, px, py, sgx, sgy, nbd, diam,
                mu_r, xi_r, hmax, smax, tarr, detr, broken, lo, hi, r0, r1, rowred, fp,
                prefactor, mu_dmu, mu_static, solve_fast, solve, p, use_raster, False, 0.5)
        for r in range(r0, r1):
            rowred[R_SB, r] += rowred[R_EBED, r]
            rowred[R_SF, r] += rowred[R_EFOR, r]
            rowred[R_SD, r] += rowred[R_DET, r]
    for r in range(r0, r1):
        rowred[R_EBED, r] = rowred[R_SB, r]
        rowred[R_EFOR, r] = rowred[R_SF, r]
        rowred[R_DET, r] = rowred[R_SD, r]
    for j in range(ny):
        rowred[R_WLO, j] = nx
        rowred[R_WHI, j] = 0
    _heun_book(H, MX, MY, H0, MX0, MY0, geo_c, px, py, sgx, sgy, hmax, smax, tarr, lo, hi,
               r0, r1, rowred, fp)
    return vout


def work_arrays(shape: tuple[int, int]) -> dict[str, np.ndarray]:
    """Work arrays of :func:`advance` for a grid of ``shape`` = (ny, nx)."""
    ny, nx = shape
    return {
        "U": np.zeros(shape), "V": np.zeros(shape), "P": np.zeros(shape),
        "CX": np.zeros(shape), "CY": np.zeros(shape),
        "INERT": np.ones(shape, dtype=np.int8),
        "FX": np.zeros((N_FLUX, ny, nx + 1)), "FY": np.zeros((N_FLUX, ny + 1, nx)),
        "lo": np.zeros(ny, dtype=np.int64), "hi": np.zeros(ny, dtype=np.int64),
        "plo": np.zeros(ny, dtype=np.int64), "phi": np.zeros(ny, dtype=np.int64),
        "rowred": np.zeros((N_ROWRED, ny + 1)),
        "H0": np.zeros(shape), "MX0": np.zeros(shape), "MY0": np.zeros(shape),
        "SX": np.zeros((3, ny, nx)), "SY": np.zeros((3, ny, nx)),
    }
