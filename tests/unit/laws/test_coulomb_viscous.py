"""The Coulomb-viscous law: added as one module, found by the registry, oracle == numba."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.optimize import brentq

from pillarflow import PAPER, solve_steady
from pillarflow.laws import get_law, law_names, make_law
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

G = 9.81


def test_the_registry_discovers_the_new_module():
    assert "coulomb_viscous" in law_names()
    assert "coulomb_viscous" in FRICTION_LAWS  # the transient solver's names too
    law = make_friction("coulomb_viscous", mu=0.3, nu_m2_s=2e-3)
    assert law.values() == {"mu": 0.3, "nu_m2_s": 2e-3}
    assert get_law("coulomb_viscous").__module__ == "pillarflow.laws.coulomb_viscous"


def test_pieces_equal_the_formula_written_here():
    law = make_law("coulomb_viscous", mu=0.25, nu_m2_s=4e-3)
    k, p = law.KERNELS, law.kernel_params()
    theta = math.radians(31.0)
    gc = G * math.cos(theta)
    for h in (1e-3, 5e-3, 0.2):
        a = k.prefactor(p, h, gc, G)
        for s in (0.0, 0.01, 0.4, 3.0):
            mu, dmu = k.mu_dmu(p, h, s, a, 0.7)
            assert mu == pytest.approx(0.25 + 3 * 4e-3 * s / (gc * h * h), rel=1e-14)
            assert dmu == pytest.approx(3 * 4e-3 / (gc * h * h), rel=1e-14)
            assert float(law.mu(np.array(h), np.array(s), theta_rad=theta, g_m_s2=G,
                                chi_d=np.array(0.7))) == pytest.approx(mu, rel=1e-14)
        assert k.mu_static(p, h, 0.7) == 0.25


def test_closed_form_friction_solve_equals_newton_and_brentq():
    law = make_law("coulomb_viscous", mu=0.3, nu_m2_s=1e-3)
    k, p = law.KERNELS, law.kernel_params()
    theta = math.radians(29.0)
    gc = G * math.cos(theta)
    beta, cd, chid, dt, h = 1.5, 3.0, 1.0, 0.01, 4e-3
    a = k.prefactor(p, h, gc, G)

    def resid(s, m):
        tau = gc * h * (0.3 + 3e-3 * s / (gc * h * h) + beta * chid * h) + cd * chid * h * s * s
        return h * s + dt * tau - m

    for m in (1e-6, 1e-4, 1e-3, 5e-3):
        fast, ok = k.solve_fast(p, h, m, dt, gc, a, chid, beta, cd, -1.0)
        newton = k.solve(k.mu_dmu, k.mu_static, p, h, m, dt, gc, a, chid, beta, cd, -1.0)
        assert ok
        if resid(0.0, m) >= 0:
            assert fast == newton == 0.0
        else:
            ref = brentq(resid, 0.0, m / h, args=(m,), xtol=1e-16, rtol=1e-15)
            assert fast == pytest.approx(ref, rel=1e-12)
            assert newton == pytest.approx(ref, rel=1e-12)


def _run(backend, order, dims):
    theta = math.radians(28.0)
    if dims == 2:
        grid = Grid(nx=16, ny=6, length_m=0.1, width_m=0.04, dims=2)
        x, y = np.meshgrid(grid.x_m, grid.y_m)
        h = 0.004 * np.exp(-((x - 0.03) ** 2 + (y - 0.02) ** 2) / 0.01**2)
    else:
        grid = Grid(nx=30, length_m=0.1, width_m=0.37)
        h = 0.004 * np.exp(-((grid.x_m - 0.03) ** 2) / 0.01**2)
    solver = Solver(grid, theta_rad=theta,
                    friction=make_friction("coulomb_viscous", mu=0.3, nu_m2_s=1e-4),
                    forest=ForestField.region(grid, 5000.0, 2e-3, x_range_m=(0.05, 0.1)),
                    boundaries=Boundaries(x_lo="inflow", x_hi="outflow"),
                    scheme=SchemeOptions(order=order, backend=backend))
    state = State.from_fields(grid, h, 0.05)
    fluxes = []
    for _ in range(8):
        dt = solver.stable_dt(state, inflow_h_m=0.003, inflow_q_m2_s=3e-4)
        fluxes.append(solver.step(state, dt, inflow_q_m2_s=3e-4, inflow_h_m=0.003))
    return state.q[(slice(None), *grid.interior)], np.array(fluxes)


@pytest.mark.parametrize(("order", "dims"), [(1, 1), (2, 2)])
def test_numba_equals_numpy_oracle(order, dims):
    qa, fa = _run("numba", order, dims)
    qb, fb = _run("numpy", order, dims)
    assert np.abs(qb[1]).max() > 0  # something moves
    scale = np.abs(qa).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(qa - qb) <= 1e-12 * scale)
    assert np.allclose(fa, fb, rtol=1e-12, atol=0)


def test_steady_nusselt_film_and_brentq_with_forest():
    # mu = 0, no forest: the Nusselt film U = g sin(theta) h^2 / (3 nu)
    law = make_law("coulomb_viscous", mu=0.0, nu_m2_s=0.05)
    th, h = math.radians(20.0), 0.3
    sol = solve_steady(th, h, 0.0, law=law)
    assert float(sol.U_m_s) == pytest.approx(G * math.sin(th) * h * h / (3 * 0.05), rel=1e-14)
    # with a Coulomb term and a forest: brentq on the balance written here
    law = make_law("coulomb_viscous", mu=0.3, nu_m2_s=1e-3)
    big_d, beta, cd = PAPER.drag.pillar_diameter_m, PAPER.drag.beta, PAPER.drag.cd
    for th_deg, h, chi in ((30.0, 5e-3, 2000.0), (35.0, 2e-2, 500.0)):
        th = math.radians(th_deg)

        def f(u, th=th, h=h, chi=chi):
            return (math.sin(th) - 0.3 * math.cos(th) - 3e-3 * u / (G * h * h)
                    - beta * chi * h * big_d * math.cos(th) - cd * chi * big_d * u * u / G)

        ref = brentq(f, 0.0, 1e3, xtol=1e-15, rtol=1e-15)
        assert float(solve_steady(th, h, chi, law=law).U_m_s) == pytest.approx(ref, rel=1e-12)
    assert str(solve_steady(math.radians(15.0), 5e-3, 0.0, law=law).state) == "arrested"


def test_predict_cli_knows_the_new_law():
    run = [sys.executable, "-m", "pillarflow.cli", "predict"]
    out = subprocess.run(run + ["--help"], capture_output=True, text=True, check=True).stdout
    assert "--nu-m2-s" in out and "coulomb_viscous" in out
    res = subprocess.run(run + ["--friction", "coulomb_viscous", "--mu", "0", "--nu-m2-s",
                                "0.05", "--theta-deg", "20", "--h-m", "0.3", "--json"],
                         capture_output=True, text=True, check=True)
    doc = json.loads(res.stdout)
    th = math.radians(20.0)
    assert doc["U_m_s"] == pytest.approx(G * math.sin(th) * 0.09 / 0.15, rel=1e-14)
    assert doc["friction"] == {"name": "coulomb_viscous", "mu": 0.0, "nu_m2_s": 0.05}
