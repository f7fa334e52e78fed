"""Reductions against NumPy on the stacked members; Sobol' indices against Ishigami's."""

import math

import numpy as np
import pytest

from pillarflow.ensemble.cache import MemberCache, MemberRecord
from pillarflow.ensemble.reduce import FieldAccumulator, Reducer, field_quantiles, scalar_summary
from pillarflow.ensemble.sensitivity import saltelli_matrices, saltelli_rows, sobol_indices
from pillarflow.errors import PillarflowError


def _fields(n=37, shape=(5, 7), seed=0):
    rng = np.random.default_rng(seed)
    return rng.lognormal(1.0, 1.5, size=(n, *shape)).astype(np.float32)


def test_field_accumulator_equals_numpy_on_the_stack():
    f = _fields()
    acc = FieldAccumulator(f.shape[1:], (("gt_1", 1.0), ("gt_30", 30.0)))
    for a in f:
        acc.add(a)
    x = f.astype(np.float64)
    assert np.array_equal(acc.probability("gt_30"), np.mean(x > 30.0, axis=0))
    p = np.mean(x > 1.0, axis=0)
    assert np.allclose(acc.standard_error("gt_1"), np.sqrt(p * (1 - p) / len(f)))
    assert np.allclose(acc.mean(), x.mean(axis=0), rtol=1e-12)
    assert np.allclose(acc.std(), x.std(axis=0, ddof=1), rtol=1e-9)
    assert np.array_equal(acc.peak, x.max(axis=0))


def test_field_quantiles_from_the_cache_are_exact_with_a_small_budget(tmp_path):
    f = _fields(n=23)
    cache = MemberCache(tmp_path / "c", {"k": 1})
    recs = [MemberRecord(i, {}, "done" if i % 5 else "failed", {},
                         {"p": f[i]} if i % 5 else {}) for i in range(23)]
    for c in range(0, 23, 4):
        cache.save(c // 4, recs[c:c + 4], ("p",), f.shape[1:])
    done = np.array([i % 5 != 0 for i in range(23)])
    q = field_quantiles(cache, "p", 6, f.shape[1:], budget_bytes=1)  # one row per tile
    ref = np.quantile(f[done].astype(np.float64), (0.05, 0.5, 0.95), axis=0)
    assert np.array_equal(q, ref)
    cache.close()


def test_scalar_summary_and_order():
    v = [3.0, 1.0, math.nan, 2.0, 10.0]
    s = scalar_summary(v)
    fin = np.array([3.0, 1.0, 2.0, 10.0])
    assert s["n"] == 4 and s["n_nonfinite"] == 1
    assert s["p50"] == np.quantile(fin, 0.5) and s["p95"] == np.quantile(fin, 0.95)
    assert s["se_mean"] == pytest.approx(fin.std(ddof=1) / 2)
    red = Reducer(("x",), {}, None)
    red.add(MemberRecord(0, {}, "done", {"x": 1.0}))
    with pytest.raises(PillarflowError, match="in order"):
        red.add(MemberRecord(2, {}, "done", {"x": 1.0}))


def _ishigami(x, a=7.0, b=0.1):
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def test_sobol_indices_of_the_ishigami_function():
    # analytic (Ishigami & Homma 1990; e.g. Saltelli et al. 2008, Global Sensitivity
    # Analysis, Sec. 4.4): V = a²/8 + bπ⁴/5 + b²π⁸/18 + 1/2, V1 = ½(1 + bπ⁴/5)²,
    # V2 = a²/8, V3 = 0, V13 = b²π⁸(1/18 − 1/50)
    a, b = 7.0, 0.1
    v = a**2 / 8 + b * np.pi**4 / 5 + b**2 * np.pi**8 / 18 + 0.5
    v1, v2, v13 = 0.5 * (1 + b * np.pi**4 / 5) ** 2, a**2 / 8, b**2 * np.pi**8 * (1 / 18 - 1 / 50)
    s1 = np.array([v1, v2, 0.0]) / v
    st = np.array([v1 + v13, v2, v13]) / v
    n = 8192
    am, bm = saltelli_matrices(3, n, seed=1)
    f = _ishigami(-np.pi + 2 * np.pi * saltelli_rows(am, bm)).reshape(5, n)
    r = sobol_indices(f[0], f[1], f[2:], n_boot=200, seed=0)
    assert np.allclose(r["S1"], s1, atol=0.03)
    assert np.allclose(r["ST"], st, atol=0.03)
    # the bootstrap intervals cover the analytic values
    assert np.all((r["S1_ci95"][:, 0] - 0.01 <= s1) & (s1 <= r["S1_ci95"][:, 1] + 0.01))
    assert np.all((r["ST_ci95"][:, 0] - 0.01 <= st) & (st <= r["ST_ci95"][:, 1] + 0.01))


def test_sobol_of_an_additive_function_is_its_variance_shares():
    # f = x1 + 2 x2 on U(0,1)^2: V_i ∝ c_i², no interaction: S1 = ST = (1/5, 4/5)
    n = 4096
    am, bm = saltelli_matrices(2, n, seed=3)
    u = saltelli_rows(am, bm)
    f = (u[:, 0] + 2 * u[:, 1]).reshape(4, n)
    r = sobol_indices(f[0], f[1], f[2:], n_boot=0)
    assert np.allclose(r["S1"], [0.2, 0.8], atol=0.02)
    assert np.allclose(r["ST"], [0.2, 0.8], atol=0.02)
