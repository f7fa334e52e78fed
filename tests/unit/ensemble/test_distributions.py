"""Inputs of an ensemble: parsing, support checks, seeded samples, posterior correlations."""

import numpy as np
import pytest
from scipy import stats

from pillarflow.ensemble.distributions import (
    Choice,
    InputSpace,
    Posterior,
    Sampling,
    Uniform,
    build_space,
    check_members,
    parse_vary,
)
from pillarflow.errors import DataFormatError, ParameterError


def test_parse_vary_range_and_list():
    u = parse_vary("beta=1.2:1.8")
    assert isinstance(u, Uniform) and (u.low, u.high) == (1.2, 1.8)
    c = parse_vary("friction=mu_i,coulomb")
    assert isinstance(c, Choice) and c.values == ("mu_i", "coulomb")
    assert parse_vary("theta_deg=29").values == (29.0,)


@pytest.mark.parametrize("text", ["beta=2:1", "beta=1:1", "beta=1:x", "beta", "=1:2",
                                  "beta=1:2:3", "beta=nan:2", "beta=1,,2", "beta=inf"])
def test_parse_vary_refuses_no_support_or_garbage(text):
    with pytest.raises(ParameterError) as exc:
        parse_vary(text)
    assert "\n" not in str(exc.value)


def test_no_support_message_names_the_parameter():
    with pytest.raises(ParameterError, match=r"beta=2:1 has no support.*LO < HI"):
        parse_vary("beta=2:1")


@pytest.mark.parametrize("n", [0, -3, 1.5, "x", None])
def test_members_below_one_refused(n):
    with pytest.raises(ParameterError, match="members"):
        check_members(n)


@pytest.mark.parametrize("seed", [-1, 1.5, "a", None, True])
def test_bad_seed_refused(seed):
    with pytest.raises(ParameterError, match="seed"):
        build_space(["a=0:1"]).sample(4, seed)


def test_same_seed_same_sample_other_seed_other():
    sp = build_space(["a=0:1", "b=10:20", "c=x,y,z"])
    for m in Sampling:
        s1, s2 = sp.sample(64, 7, m), sp.sample(64, 7, m)
        assert np.array_equal(s1.u, s2.u)
        assert not np.array_equal(s1.u, sp.sample(64, 8, m).u)
        assert np.all((s1.u > 0) & (s1.u < 1))
    s = sp.sample(64, 7, "random")
    assert set(s.values["c"]) <= {"x", "y", "z"}
    assert np.all((s.values["b"] >= 10) & (s.values["b"] <= 20))


def test_latin_hypercube_is_stratified():
    u = build_space(["a=0:1", "b=0:1"]).sample(50, 3, "lhs").u
    for j in range(2):  # one point in each of the 50 equal bins of every column
        assert np.array_equal(np.sort(np.floor(u[:, j] * 50)), np.arange(50))


def test_duplicate_name_refused():
    with pytest.raises(ParameterError, match="twice"):
        InputSpace((Uniform("beta", 1, 2), Posterior(("beta",), [1.5], [[0.01]])))


def _cov():
    std = np.array([0.007, 0.018, 0.15])
    corr = np.array([[1.0, 0.76, 0.58], [0.76, 1.0, 0.04], [0.58, 0.04, 1.0]])
    return np.array([0.35, 1.5, 2.8]), corr * np.outer(std, std)


@pytest.mark.parametrize("method", ["random", "lhs", "sobol"])
def test_posterior_draws_keep_the_fits_correlations(method):
    mean, cov = _cov()
    post = Posterior(("i0", "beta", "cd"), mean, cov)
    n = 20000
    s = InputSpace((post,)).sample(n, 11, method)
    x = np.column_stack([s.values[k] for k in ("i0", "beta", "cd")])
    r_hat = np.corrcoef(x.T)
    r = cov / np.sqrt(np.outer(np.diag(cov), np.diag(cov)))
    # standard error of a sample correlation ~ (1 - r^2)/sqrt(n); 5 of them at most
    tol = 5 * (1 - r**2) / np.sqrt(n) + 1e-12
    assert np.all(np.abs(r_hat - r) <= tol)
    assert np.allclose(x.mean(axis=0), mean, atol=5 * np.sqrt(np.diag(cov) / n))
    assert np.allclose(x.std(axis=0, ddof=1), np.sqrt(np.diag(cov)), rtol=0.03)
    # each marginal is normal (KS test against the stated N(mean, std))
    for j in range(3):
        assert stats.kstest(x[:, j], "norm", args=(mean[j], np.sqrt(cov[j, j]))).pvalue > 1e-3


def test_posterior_marginal_is_the_sub_block():
    mean, cov = _cov()
    m = Posterior(("i0", "beta", "cd"), mean, cov).marginal(["cd", "i0"])
    assert m.names == ("cd", "i0")
    assert np.allclose(m.cov, cov[np.ix_([2, 0], [2, 0])])
    with pytest.raises(ParameterError, match="valid: i0, beta, cd"):
        Posterior(("i0", "beta", "cd"), mean, cov).marginal(["mu"])


def test_posterior_not_positive_definite_refused():
    with pytest.raises(DataFormatError, match="positive definite"):
        Posterior(("a", "b"), [0, 0], [[1.0, 2.0], [2.0, 1.0]])
    with pytest.raises(DataFormatError, match="non-finite"):
        Posterior(("a",), [0.0], [[np.nan]])
