"""The friction-law registry: discovery, declarations, parameters, errors."""

import math

import numpy as np
import pytest

from pillarflow import PAPER, ParameterError
from pillarflow.laws import FrictionLawBase, LawKernels, get_law, law_names, make_law
from pillarflow.transient import FRICTION_LAWS, make_friction

BUILT_IN = {"mu_i", "pouliquen_forterre", "coulomb", "voellmy"}


def test_registry_discovers_every_law_module():
    names = law_names()
    assert BUILT_IN <= set(names)
    assert list(names) == sorted(names)
    assert set(FRICTION_LAWS) == set(names)  # the transient names come from the registry


@pytest.mark.parametrize("name", law_names())
def test_declaration_is_complete(name):
    cls = get_law(name)
    assert issubclass(cls, FrictionLawBase) and cls.name == name
    assert isinstance(cls.KERNELS, LawKernels)
    law = make_law(name)
    p = law.kernel_params()
    assert p.dtype == np.float64 and p.ndim == 1 and p.flags.c_contiguous
    # every parameter has a unit, a help text and a default inside its valid range
    for par in cls.PARAMS:
        assert par.unit and par.help
        par.check(par.default_for(PAPER))
    # values() inverts from_values()
    again = cls.from_values(PAPER, **law.values())
    assert np.allclose(again.kernel_params(), p, rtol=1e-14, atol=0)


@pytest.mark.parametrize("name", law_names())
def test_out_of_range_and_unknown_parameters_are_refused(name):
    cls = get_law(name)
    for par in cls.PARAMS:
        bad = par.low - 1.0 if math.isfinite(par.low) else par.high + 1.0
        with pytest.raises(ParameterError, match=par.name):
            make_law(name, **{par.name: bad})
        with pytest.raises(ParameterError, match="valid range"):
            make_law(name, **{par.name: float("nan")})
    with pytest.raises(ParameterError, match="valid parameters"):
        make_law(name, no_such_parameter_m=1.0)


def test_unknown_law_lists_the_valid_names():
    with pytest.raises(ParameterError, match="valid choices") as err:
        get_law("glue")
    for name in law_names():
        assert name in str(err.value)


def test_defaults_follow_the_model_parameters():
    mp = PAPER.replace(theta1_deg=20.0, i0=0.4)
    assert make_law("mu_i", mp).kernel_params()[0] == pytest.approx(math.tan(math.radians(20)))
    assert make_law("mu_i", mp).i0 == 0.4
    # the default Coulomb angle and Voellmy mu are theta1 of the model
    assert make_law("coulomb", mp).values()["delta_deg"] == pytest.approx(20.0, rel=1e-14)
    assert make_law("voellmy", mp).mu_coulomb == pytest.approx(math.tan(math.radians(20)))
    # a default law carries the model's value itself (no round trip through degrees)
    assert make_law("mu_i").mu1 == PAPER.friction.mu1


def test_old_make_friction_spellings_still_work():
    v = make_friction("voellmy", voellmy_mu_coulomb=0.3, voellmy_xi_m_s2=500.0)
    assert (v.mu_coulomb, v.xi_m_s2) == (0.3, 500.0)
    c = make_friction("coulomb", coulomb_delta_deg=25.0)
    assert c.delta_rad == pytest.approx(math.radians(25.0))
    pf = make_friction("pouliquen_forterre", shift_theta1_with_chi=True, beta_pf=0.14)
    assert (pf.alpha, pf.beta_pf) == (PAPER.stopping.alpha, 0.14)
    assert make_friction("voellmy", mu=0.2).mu_coulomb == 0.2
    with pytest.raises(ParameterError):
        make_friction("mu_i", theta1_deg=40.0)  # theta1 must stay below theta2


@pytest.mark.parametrize("name", law_names())
def test_solve_row_agrees_with_the_scalar_solve(name):
    # the row form used by the transient kernel against the safeguarded scalar solve
    law = make_law(name)
    k, p = law.KERNELS, law.kernel_params()
    rng = np.random.default_rng(1)
    n = 64
    h = rng.uniform(1e-3, 8e-3, n)
    h[:4] = (0.0, 1e-12, 5e-3, 5e-3)  # dry, below h_dry, and two at rest
    mx = rng.uniform(-2e-3, 4e-3, n)
    my = rng.uniform(-5e-4, 5e-4, n)
    mx[2:4] = my[2:4] = 0.0
    uo, vo = rng.uniform(0, 0.4, n), rng.uniform(-0.05, 0.05, n)
    chid = rng.uniform(0.0, 12.0, n)
    fac, ok = np.full(n, np.nan), np.full(n, np.nan)
    g, gc, dt, beta, cd, h_dry = 9.81, 9.81 * math.cos(0.5), 2e-3, 1.5, 3.0, 1e-9
    n_left = k.solve_row(p, h, mx, my, uo, vo, chid, fac, ok, n, h_dry, dt, gc, g, beta, cd)
    assert n_left == int(np.sum(ok == 0.0))
    for t in range(n):
        m = math.hypot(mx[t], my[t])
        if not (h[t] > h_dry and m != 0.0):
            assert fac[t] == 0.0 and ok[t] == 1.0  # dry or at rest: nothing to solve
            continue
        if ok[t] == 0.0:
            continue  # left to the scalar solve by the kernel
        a = k.prefactor(p, h[t], gc, g)
        s = k.solve(k.mu_dmu, k.mu_static, p, h[t], m, dt, gc, a, chid[t], beta, cd,
                    math.hypot(uo[t], vo[t]))
        assert fac[t] == pytest.approx(s * h[t] / m, rel=1e-11, abs=1e-300)
