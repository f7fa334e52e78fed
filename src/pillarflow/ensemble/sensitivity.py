"""Global sensitivity: Sobol' indices by Saltelli's design with Jansen's total-effect estimator.

For an output f of k independent inputs with total variance V, the first-order index S_i
is the share of V explained by input i alone and the total index S_Ti the share that
involves i at all (Sobol' 1993/2001):

.. math:: S_i = \\frac{V[E(f\\mid x_i)]}{V}, \\qquad
          S_{Ti} = \\frac{E[V(f\\mid x_{\\sim i})]}{V}.

Design (Saltelli 2002; Saltelli et al. 2010, Comput. Phys. Commun. 181, 259): two
independent N × k matrices A and B of uniform numbers — here the two halves of one
scrambled Sobol' sequence of dimension 2k (:class:`scipy.stats.qmc.Sobol`) — and the k
matrices A_B^(i), equal to A with column i taken from B: N (k + 2) runs. Estimators
(Saltelli et al. 2010, Table 2, formulas (b) and (f)):

.. math::
    V\\,S_i \\approx \\frac1N\\sum_j f(B)_j\\,[f(A_B^{(i)})_j - f(A)_j], \\qquad
    V\\,S_{Ti} \\approx \\frac1{2N}\\sum_j [f(A)_j - f(A_B^{(i)})_j]^2 \\quad
    \\text{(Jansen 1999)},

with V the variance of f over A and B together. 95 % intervals come from a bootstrap over
the N base rows. A posterior block is correlated: its factors are the independent normal
variables of the Cholesky transform (:mod:`.distributions`), so the first factor is the
first parameter itself and each later one is "this parameter given the earlier ones"
(named ``cd|i0,beta``) — the indices of the correlated parameters in that order.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._jsonio import to_jsonable
from ..errors import ParameterError
from .distributions import (
    InputSpace,
    Posterior,
    Sample,
    Sampling,
    check_members,
    check_seed,
    uniform_matrix,
)


def saltelli_matrices(k: int, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The base matrices A and B (each n × k, uniform) of Saltelli's design."""
    if k < 1:
        raise ParameterError("sensitivity needs at least one varied input (--vary or "
                             "--posterior)")
    m = uniform_matrix(check_members(n), 2 * k, check_seed(seed), Sampling.SOBOL)
    return m[:, :k], m[:, k:]


def saltelli_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """All N (k + 2) rows in the order A, B, A_B^(1), ..., A_B^(k)."""
    k = a.shape[1]
    blocks = [a, b]
    for i in range(k):
        ab = a.copy()
        ab[:, i] = b[:, i]
        blocks.append(ab)
    return np.vstack(blocks)


def sobol_indices(f_a: np.ndarray, f_b: np.ndarray, f_ab: np.ndarray, *, n_boot: int = 500,
                  seed: int = 0) -> dict[str, np.ndarray]:
    """First-order and total Sobol' indices from the outputs of Saltelli's design.

    Parameters
    ----------
    f_a, f_b : array, shape (N,)
        Outputs on A and B.
    f_ab : array, shape (k, N)
        Outputs on A_B^(i).
    n_boot : int
        Bootstrap resamples of the base rows for the 95 % intervals (0: none).

    Returns
    -------
    dict
        ``S1``, ``ST`` (shape (k,)), ``S1_ci95``, ``ST_ci95`` (shape (k, 2)), ``variance``.
    """
    fa, fb = np.asarray(f_a, float), np.asarray(f_b, float)
    fab = np.atleast_2d(np.asarray(f_ab, float))

    def est(idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        a, b, ab = fa[idx], fb[idx], fab[:, idx]
        v = float(np.var(np.concatenate([a, b])))
        if v == 0:
            return np.full(fab.shape[0], np.nan), np.full(fab.shape[0], np.nan), 0.0
        s1 = np.mean(b[None, :] * (ab - a[None, :]), axis=1) / v
        st = 0.5 * np.mean((a[None, :] - ab) ** 2, axis=1) / v
        return s1, st, v

    n = fa.size
    s1, st, var = est(np.arange(n))
    out = {"S1": s1, "ST": st, "variance": np.float64(var)}
    if n_boot:
        rng = np.random.default_rng(seed)
        boots = [est(rng.integers(0, n, n)) for _ in range(int(n_boot))]
        b1 = np.array([b[0] for b in boots])
        bt = np.array([b[1] for b in boots])
        out["S1_ci95"] = np.nanpercentile(b1, [2.5, 97.5], axis=0).T
        out["ST_ci95"] = np.nanpercentile(bt, [2.5, 97.5], axis=0).T
    return out


def factor_names(space: InputSpace) -> list[str]:
    """Names of the independent factors (see the module docstring for a posterior)."""
    names: list[str] = []
    for c in space.components:
        if isinstance(c, Posterior):
            for j, n in enumerate(c.names):
                names.append(n if j == 0 else f"{n}|{','.join(c.names[:j])}")
        else:
            names.extend(c.names)
    return names


def saltelli_sample(space: InputSpace, n: int, seed: int) -> tuple[Sample, dict[str, Any]]:
    """The ensemble's members for Saltelli's design with ``n`` base rows."""
    a, b = saltelli_matrices(space.dim, n, seed)
    u = saltelli_rows(a, b)
    layout = {"n_base": int(n), "k": space.dim, "factors": factor_names(space)}
    return Sample(u, space.transform(u), Sampling.SOBOL, int(seed)), layout


def ensemble_indices(run: Any, layout: dict[str, Any], space: InputSpace, seed: int
                     ) -> dict[str, Any]:
    """Sobol' indices of every scalar output of a finished Saltelli ensemble.

    Base rows with a failed or non-finite member anywhere in their k + 2 runs are left
    out (``n_used`` says how many remain).
    """
    red = run.reducer
    n, k = layout["n_base"], layout["k"]
    total = n * (k + 2)
    out: dict[str, Any] = {"design": "saltelli", "n_base": n, "factors": layout["factors"],
                           "estimators": "Saltelli 2010 (first order), Jansen 1999 (total)",
                           "outputs": {}}
    idx = np.asarray(red.indices, dtype=int)
    for name in red.scalar_names:
        full = np.full(total, np.nan)
        full[idx] = np.asarray(red.values[name], float)
        m = full.reshape(k + 2, n)
        keep = np.all(np.isfinite(m), axis=0)
        if keep.sum() < 4 or np.var(m[:2, keep]) == 0:
            continue
        res = sobol_indices(m[0, keep], m[1, keep], m[2:, keep], seed=seed)
        out["outputs"][name] = {
            "n_used": int(keep.sum()), "variance": float(res["variance"]),
            "S1": dict(zip(layout["factors"], map(_num, res["S1"]), strict=True)),
            "ST": dict(zip(layout["factors"], map(_num, res["ST"]), strict=True)),
            "S1_ci95": dict(zip(layout["factors"], [[_num(x) for x in r]
                                                   for r in res["S1_ci95"]], strict=True)),
            "ST_ci95": dict(zip(layout["factors"], [[_num(x) for x in r]
                                                   for r in res["ST_ci95"]], strict=True)),
        }
    return out


_num = to_jsonable  # the package's one JSON encoder (pillarflow._jsonio)


__all__ = ["ensemble_indices", "factor_names", "saltelli_matrices", "saltelli_rows",
           "saltelli_sample", "sobol_indices"]
