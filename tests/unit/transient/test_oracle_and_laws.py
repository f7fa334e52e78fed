"""numba kernels against the NumPy oracle; friction kernels against the physics functions."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from pillarflow import PAPER, ParameterError
from pillarflow.transient import (
    FRICTION_LAWS,
    Boundaries,
    ForestField,
    Grid,
    SchemeOptions,
    Solver,
    State,
    make_friction,
)


def _run(backend, law, order, dims, limiter):
    theta = math.radians(28.0)
    if dims == 2:
        grid = Grid(nx=20, ny=8, length_m=0.1, width_m=0.04, dims=2)
        x, y = np.meshgrid(grid.x_m, grid.y_m)
        h = 0.004 * np.exp(-((x - 0.03) ** 2 + (y - 0.02) ** 2) / 0.01**2)
    else:
        grid = Grid(nx=30, length_m=0.1, width_m=0.37)
        h = 0.004 * np.exp(-((grid.x_m - 0.03) ** 2) / 0.01**2)
    solver = Solver(grid, theta_rad=theta, friction=make_friction(law),
                    forest=ForestField.region(grid, 5000.0, 2e-3, x_range_m=(0.05, 0.1)),
                    boundaries=Boundaries(x_lo="inflow", x_hi="outflow"),
                    scheme=SchemeOptions(order=order, backend=backend, limiter=limiter))
    state = State.from_fields(grid, h, 0.01)
    fluxes = []
    for _ in range(5):
        dt = solver.stable_dt(state, inflow_h_m=0.003, inflow_q_m2_s=3e-4)
        fluxes.append(solver.step(state, dt, inflow_q_m2_s=3e-4, inflow_h_m=0.003))
    return state.q[(slice(None), *grid.interior)], np.array(fluxes)


@pytest.mark.parametrize("law", sorted(FRICTION_LAWS))
@pytest.mark.parametrize(("order", "dims", "limiter"),
                         [(1, 1, "minmod"), (2, 1, "mc"), (1, 2, "minmod"), (2, 2, "minmod"),
                          (2, 2, "mc")])
def test_numba_equals_numpy_oracle(law, order, dims, limiter):
    qa, fa = _run("numba", law, order, dims, limiter)
    qb, fb = _run("numpy", law, order, dims, limiter)
    scale = np.abs(qa).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(qa - qb) <= 1e-12 * scale)
    assert np.allclose(fa, fb, rtol=1e-12, atol=0)


@pytest.mark.parametrize("law", sorted(FRICTION_LAWS))
@pytest.mark.parametrize(("order", "limiter"), [(1, "minmod"), (2, "minmod"), (2, "mc")])
def test_numba_equals_oracle_on_a_flowing_periodic_layer(law, order, limiter):
    # every cell moving (the vectorised friction path of the kernel, not only the heap's
    # edge cases), with a forest on half the plane and a perturbed thickness
    grid = Grid(nx=24, ny=10, length_m=0.12, width_m=0.05, dims=2)
    x, y = np.meshgrid(grid.x_m, grid.y_m)
    h = 4.5e-3 * (1 + 0.2 * np.sin(2 * np.pi * x / 0.12) * np.cos(2 * np.pi * y / 0.05))
    out = []
    for backend in ("numba", "numpy"):
        solver = Solver(grid, theta_rad=math.radians(29.5), friction=make_friction(law),
                        forest=ForestField.region(grid, 5100.0, 2e-3, x_range_m=(0.06, 0.12)),
                        boundaries=Boundaries.periodic(),
                        scheme=SchemeOptions(order=order, backend=backend, limiter=limiter))
        state = State.from_fields(grid, h, 0.15, 0.01)
        for _ in range(20):
            solver.step(state, 0.5 * solver.stable_dt(state))
        out.append(state.q[(slice(None), *grid.interior)])
    scale = np.abs(out[1]).max(axis=(1, 2), keepdims=True)
    assert np.abs(out[1][1]).min() > 0  # the layer is flowing everywhere
    assert np.all(np.abs(out[0] - out[1]) <= 1e-12 * scale)


@pytest.mark.parametrize("law", sorted(FRICTION_LAWS))
def test_kernel_friction_equals_physics_functions(law):
    f = make_friction(law)
    k, p = f.KERNELS, f.kernel_params()
    theta = math.radians(29.0)
    g = 9.81
    gc = g * math.cos(theta)
    chid = 0.8
    for h in (1e-4, 2e-3, 8e-3):
        s = np.array([0.0, 1e-3, 0.05, 0.3, 2.0])
        ref = f.mu(np.full(s.shape, h), s, theta_rad=theta, g_m_s2=g, chi_d=np.full(s.shape,
                                                                                     chid))
        dref = f.dmu_dspeed(np.full(s.shape, h), s, theta_rad=theta, g_m_s2=g,
                            chi_d=np.full(s.shape, chid))
        a = k.prefactor(p, h, gc, g)
        got = np.array([k.mu_dmu(p, h, si, a, chid) for si in s])
        assert np.allclose(got[:, 0], ref, rtol=1e-13, atol=0)
        assert np.allclose(got[:, 1], dref, rtol=1e-10, atol=1e-14)
        assert k.mu_static(p, h, chid) == pytest.approx(
            float(f.mu_static(np.array(h), chi_d=np.array(chid))), rel=1e-14)


@pytest.mark.parametrize("law", sorted(FRICTION_LAWS))
def test_implicit_friction_root_against_brentq_and_never_reverses(law):
    f = make_friction(law)
    k, p = f.KERNELS, f.kernel_params()
    theta = math.radians(29.0)
    g = 9.81
    gc = g * math.cos(theta)
    beta, cd, chid, dt, h = 1.5, 3.0, 1.0, 0.01, 4e-3

    def tau(s):
        mu = float(f.mu(np.array(h), np.array(s), theta_rad=theta, g_m_s2=g,
                        chi_d=np.array(chid)))
        return gc * h * (mu + beta * chid * h) + cd * chid * h * s * s

    a = k.prefactor(p, h, gc, g)
    for m in (1e-7, 1e-5, 1e-4, 1e-3, 5e-3):
        s = k.solve(k.mu_dmu, k.mu_static, p, h, m, dt, gc, a, chid, beta, cd, -1.0)
        s_fast, ok = k.solve_fast(p, h, m, dt, gc, a, chid, beta, cd, -1.0)
        assert s >= 0.0  # never reverses
        if m <= dt * tau(0.0):
            assert s == 0.0  # stops
            assert not ok or s_fast == 0.0
        else:
            ref = brentq(lambda x, m=m: h * x + dt * tau(x) - m, 0.0, m / h, xtol=1e-16,
                         rtol=1e-15)
            assert s == pytest.approx(ref, rel=1e-11)
            if ok:  # an accepted fast solve is the same root
                assert s_fast == pytest.approx(ref, rel=1e-11)


def test_bad_friction_name_lists_choices():
    with pytest.raises(ParameterError, match="valid choices") as err:
        make_friction("glue")
    for name in FRICTION_LAWS:
        assert name in str(err.value)


def test_pouliquen_forterre_hstop_is_papers_law():
    from pillarflow.physics import hstop

    f = make_friction("pouliquen_forterre")
    p = PAPER
    for theta_deg in (24.0, 27.0, 30.0, 33.0):
        th = math.radians(theta_deg)
        hs = float(hstop(th, tan_theta1=p.friction.mu1, tan_theta2=p.friction.mu2,
                         lambda_=p.stopping.lambda_, grain_diameter_m=p.grains.diameter_m))
        # at h_stop the static friction equals tan(theta)
        assert float(f.mu_static(np.array(hs), chi_d=np.array(0.0))) == pytest.approx(
            math.tan(th), rel=1e-12)
