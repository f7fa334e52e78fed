"""Plain NumPy implementation of the scheme of :mod:`~pillarflow.transient.numerics_numba`.

Kept as the test oracle: array slicing instead of loops, the friction laws evaluated
through their vectorised physics methods (``law.mu``, ``law.dmu_dspeed``,
``law.mu_static``, which call :mod:`pillarflow.physics`) rather than their compiled pieces,
the implicit friction by a vectorised safeguarded Newton for every law, and the forest drag
through :func:`pillarflow.physics.forest_drag_per_area`. :func:`ssp_step` does what
:func:`pillarflow.transient.numerics_numba.step` does, with the law as an object and the
forest as the two fields χ [m⁻²] and D [m].
"""

from __future__ import annotations

import math

import numpy as np

from ..physics import forest_drag_per_area
from .boundaries import BC, fill_ghosts
from .grid import NG


def _slope(a, b, c, limiter):
    dl = b - a
    dr = c - b
    if limiter == 0:
        s = np.where(np.abs(dl) < np.abs(dr), dl, dr)
    else:
        m = np.minimum(np.minimum(2 * np.abs(dl), 2 * np.abs(dr)), 0.5 * np.abs(dl + dr))
        s = np.where(dl > 0, m, -m)
    return np.where(dl * dr <= 0, 0.0, s)


def _vel(m, h, h_dry):
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(h > h_dry, m / h, 0.0)


def _hll(hl, ul, vl, hr, ur, vr, gc):
    cl = np.sqrt(gc * hl)
    cr = np.sqrt(gc * hr)
    sl = np.minimum(ul - cl, ur - cr)
    sr = np.maximum(ul + cl, ur + cr)
    fl = (hl * ul, hl * ul * ul + 0.5 * gc * hl * hl, hl * ul * vl)
    fr = (hr * ur, hr * ur * ur + 0.5 * gc * hr * hr, hr * ur * vr)
    ql = (hl, hl * ul, hl * vl)
    qr = (hr, hr * ur, hr * vr)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / (sr - sl)
        out = []
        for a, b, c, d in zip(fl, fr, ql, qr, strict=True):
            mid = (sr * a - sl * b + sl * sr * (d - c)) * inv
            out.append(np.where(sl >= 0, a, np.where(sr <= 0, b,
                                                     np.where(sr - sl <= 0, 0.0, mid))))
    return out


def _faces(q, held, axis, gc, h_dry, order, limiter):
    """Fluxes at the faces between consecutive cells along ``axis`` (1: y, 2: x),
    for the faces NG-1+½ … n+NG-1+½ (all rows/columns of q): ([mass, x momentum,
    y momentum] as taken by the cell before the face, the normal momentum flux taken by
    the cell after it)."""
    normal, tang = (1, 2) if axis == 2 else (2, 1)
    n = q.shape[axis] - 2 * NG

    def take(a, start):
        idx = [slice(None)] * a.ndim
        idx[axis - (3 - a.ndim)] = slice(start, start + n + 1)
        return a[tuple(idx)]

    h = q[0]
    un = _vel(q[normal], h, h_dry)
    ut = _vel(q[tang], h, h_dry)
    ha, hb = take(h, NG - 1), take(h, NG)
    if order == 2:
        hm, hp = take(h, NG - 2), take(h, NG + 1)
        hl = ha + 0.5 * _slope(hm, ha, hb, limiter)
        hr = hb - 0.5 * _slope(ha, hb, hp, limiter)
        ua, ub, um, up = (take(un, s) for s in (NG - 1, NG, NG - 2, NG + 1))
        va, vb, vm, vp = (take(ut, s) for s in (NG - 1, NG, NG - 2, NG + 1))
        ul = ua + 0.5 * _slope(um, ua, ub, limiter)
        ur = ub - 0.5 * _slope(ua, ub, up, limiter)
        vl = va + 0.5 * _slope(vm, va, vb, limiter)
        vr = vb - 0.5 * _slope(va, vb, vp, limiter)
    else:
        hl, hr = ha, hb
        ul, ur = take(un, NG - 1), take(un, NG)
        vl, vr = take(ut, NG - 1), take(ut, NG)
    f_mass, f_norm, f_tang = _hll(hl, ul, vl, hr, ur, vr, gc)
    ka, kb = take(held, NG - 1), take(held, NG)
    dry_a, dry_b = ha <= h_dry, hb <= h_dry
    lock = (ka | dry_a) & (kb | dry_b)
    # a locked face is a wall for each side, which takes its own view: a held side the
    # centred pressure (what its held test balanced), a dry side the wall pressure of its
    # own depth, never the held neighbour's
    p_c = 0.25 * gc * (ha * ha + hb * hb)
    f_mass = np.where(lock, 0.0, f_mass)
    f_norm_b = np.where(lock, np.where(dry_b, 0.5 * gc * hb * hb, p_c), f_norm)
    f_norm = np.where(lock, np.where(dry_a, 0.5 * gc * ha * ha, p_c), f_norm)
    f_tang = np.where(lock, 0.0, f_tang)
    out = [f_mass, None, None]
    out[normal], out[tang] = f_norm, f_tang
    return out, f_norm_b


def _held(q, chi, d_field, dx, dy, gc, g_sin, h_dry, law, beta, two_d):
    h = q[0]
    held = np.zeros(h.shape, dtype=bool)
    c = (slice(1, -1), slice(1, -1)) if two_d else (slice(NG, -NG), slice(1, -1))
    hc = h[c]
    px = g_sin * hc - 0.25 * gc * (h[c[0], 2:] ** 2 - h[c[0], :-2] ** 2) / dx
    if two_d:
        py = -0.25 * gc * (h[2:, 1:-1] ** 2 - h[:-2, 1:-1] ** 2) / dy
    else:
        py = 0.0 * px
    chid = chi[c] * d_field[c]
    with np.errstate(invalid="ignore", divide="ignore"):
        mus = law.mu_static(np.where(hc > h_dry, hc, 1.0), chi_d=chid)
    thr = gc * hc * (mus + beta * chid * hc)
    rest = (hc > h_dry) & (q[1][c] == 0) & (q[2][c] == 0)
    held[c] = rest & (px * px + py * py <= thr * thr)
    return held


def _tau(law, h, s, *, theta_rad, g, chi, d_field, beta, cd):
    """Basal friction + forest drag per unit area over ρ, and its derivative in s."""
    chid = chi * d_field
    gc = g * math.cos(theta_rad)
    mu = law.mu(h, s, theta_rad=theta_rad, g_m_s2=g, chi_d=chid)
    drag = forest_drag_per_area(h, s, chi_m2=chi, theta_rad=theta_rad, beta=beta, cd=cd,
                                rho_kg_m3=1.0, pillar_diameter_m=d_field, g_m_s2=g)
    dmu = law.dmu_dspeed(h, s, theta_rad=theta_rad, g_m_s2=g, chi_d=chid)
    return gc * h * mu + drag, gc * h * dmu + 2.0 * cd * chid * h * s


def friction_speed(law, h, m, dt, *, theta_rad, g, chi, d_field, beta, cd):
    """Vectorised safeguarded Newton for h s + dt τ(s) = m (see the numba kernel)."""
    gc = g * math.cos(theta_rad)
    chid = chi * d_field
    tau0 = gc * h * (law.mu_static(h, chi_d=chid) + beta * chid * h)
    moving = m > dt * tau0
    s_out = np.zeros_like(h)
    if not np.any(moving):
        return s_out
    h, m, chi, d_field = h[moving], m[moving], chi[moving], d_field[moving]
    kw = {"theta_rad": theta_rad, "g": g, "chi": chi, "d_field": d_field, "beta": beta,
          "cd": cd}
    lo = np.zeros_like(h)
    hi = m / h
    tau, _ = _tau(law, h, hi, **kw)
    s = hi - dt * tau / h
    s = np.where(s <= lo, 0.5 * hi, s)
    active = np.ones(h.shape, dtype=bool)
    for _ in range(80):
        tau, dtau = _tau(law, h, s, **kw)
        f = h * s + dt * tau - m
        hi = np.where(active & (f > 0), s, hi)
        lo = np.where(active & (f <= 0), s, lo)
        s_new = s - f / (h + dt * dtau)
        s_new = np.where((s_new >= lo) & (s_new <= hi), s_new, 0.5 * (lo + hi))
        done = (np.abs(s_new - s) <= 1e-14 * s_new) | (hi - lo <= 1e-16 * hi)
        s = np.where(active, s_new, s)
        active &= ~done
        if not np.any(active):
            break
    s_out[moving] = s
    return s_out


def _count_dry(diag, h, mx, my, h_dry, area):
    """Adds to ``diag`` the momentum of the cells with h ≤ h_dry that the dry rule sets to
    zero: ``dry_momentum_m4_s`` (Σ |h u| A, times ρ: kg m/s) and ``dry_momentum_max_m2_s``
    (the largest |h u| of such a cell)."""
    dry = h <= h_dry
    m = np.hypot(mx, my)[dry]
    diag["dry_momentum_m4_s"] = diag.get("dry_momentum_m4_s", 0.0) + float(np.sum(m)) * area
    diag["dry_momentum_max_m2_s"] = max(diag.get("dry_momentum_max_m2_s", 0.0),
                                        float(np.max(m, initial=0.0)))


def euler_stage(q, chi, d_field, dt, dx, dy, g, theta_rad, h_dry, order, limiter, two_d,
                codes, q_in, h_in, law, beta, cd, diag=None):
    """One forward-Euler stage; returns (new state, upslope flux sum, downslope flux sum).

    ``diag``: a dict that receives the momentum the dry rule removes (:func:`_count_dry`).
    """
    sin_t, cos_t = math.sin(theta_rad), math.cos(theta_rad)
    gc, g_sin = g * cos_t, g * sin_t
    fill_ghosts(q, codes, 2 if two_d else 1)
    held = _held(q, chi, d_field, dx, dy, gc, g_sin, h_dry, law, beta, two_d)
    rows = slice(NG, q.shape[1] - NG)
    cols = slice(NG, q.shape[2] - NG)
    fx, fxb = _faces(q[:, rows, :], held[rows, :], 2, gc, h_dry, order, limiter)
    if codes[0] == BC.INFLOW and q_in > 0:
        fx[0][:, 0] = q_in
        fx[1][:, 0] = fxb[:, 0] = q_in * (q_in / h_in) + 0.5 * gc * h_in * h_in
        fx[2][:, 0] = 0.0
    out = q.copy()
    # a cell takes the side-b normal momentum flux of its lower face (they differ from the
    # side-a one at locked faces only)
    lower_x = [fx[0], fxb, fx[2]]
    new = [q[c, rows, cols] - dt / dx * (fx[c][:, 1:] - lower_x[c][:, :-1]) for c in range(3)]
    if two_d:
        gy, gyb = _faces(q[:, :, cols], held[:, cols], 1, gc, h_dry, order, limiter)
        lower_y = [gy[0], gy[1], gyb]
        for c in range(3):
            new[c] = new[c] - dt / dy * (gy[c][1:, :] - lower_y[c][:-1, :])
    new[1] = new[1] + dt * g_sin * new[0]
    hn, mx, my = new
    m = np.sqrt(mx * mx + my * my)
    if diag is not None:  # the momentum the dry rule removes (no friction involved)
        _count_dry(diag, hn, mx, my, h_dry, dx * dy)
    wet = (hn > h_dry) & (m > 0)
    s = np.zeros_like(hn)
    s[wet] = friction_speed(law, hn[wet], m[wet], dt, theta_rad=theta_rad, g=g,
                            chi=chi[rows, cols][wet], d_field=d_field[rows, cols][wet],
                            beta=beta, cd=cd)
    with np.errstate(divide="ignore", invalid="ignore"):
        fac = np.where(wet, s * hn / m, 0.0)
    out[0, rows, cols] = hn
    out[1, rows, cols] = mx * fac
    out[2, rows, cols] = my * fac
    return out, float(np.sum(fx[0][:, 0])), float(np.sum(fx[0][:, -1]))


def ssp_step(q, chi, d_field, dt, dx, dy, g, theta_rad, h_dry, order, limiter, two_d, codes,
             q_in, h_in, law, beta, cd, diag=None):
    """One step in place on q (forward Euler or SSP-RK2); returns the weighted fluxes.

    A cell whose (averaged) h is dry, h ≤ h_dry, ends with zero momentum; ``diag`` (a dict)
    receives the momentum so removed (:func:`_count_dry`).
    """
    args = (chi, d_field, dt, dx, dy, g, theta_rad, h_dry, order, limiter, two_d, codes,
            q_in, h_in, law, beta, cd, diag)
    q1, f_lo, f_hi = euler_stage(q, *args)
    inner = (slice(None), slice(NG, q.shape[1] - NG), slice(NG, q.shape[2] - NG))
    if order == 1:
        q[inner] = q1[inner]
        return f_lo, f_hi
    q2, g_lo, g_hi = euler_stage(q1, *args)
    q[inner] = 0.5 * (q[inner] + q2[inner])
    stopped = (q2[1] == 0) & (q2[2] == 0)
    stopped[:NG, :] = stopped[-NG:, :] = False
    stopped[:, :NG] = stopped[:, -NG:] = False
    q[1][stopped] = 0.0
    q[2][stopped] = 0.0
    # the average of a dry and a barely wet stage can be dry: no hidden momentum
    inner_h = q[(0, *inner[1:])]
    if diag is not None:
        _count_dry(diag, inner_h, q[(1, *inner[1:])], q[(2, *inner[1:])], h_dry, dx * dy)
    dry = np.zeros(q.shape[1:], dtype=bool)
    dry[inner[1:]] = inner_h <= h_dry
    q[1][dry] = 0.0
    q[2][dry] = 0.0
    return 0.5 * (f_lo + g_lo), 0.5 * (f_hi + g_hi)
