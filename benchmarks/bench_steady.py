"""Benchmark: point evaluations per second of the exact inertial steady model.

Prints, measured in one run on the same random points, the throughput of
``pillarflow.solve_steady`` (full inertial model, C_d > 0) on 10⁶ points and that of a
competent per-point loop (scipy's brentq on the scalar balance), and their ratio.
Targets (DESIGN §5): ≥ 10⁷ points/s on one core, ≥ 150× the loop.

Run: ``python benchmarks/bench_steady.py [--n 1000000] [--n-loop 2000]``
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from _targets import verdict  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

from pillarflow import PAPER, solve_steady  # noqa: E402
from pillarflow.steady import balance_residual  # noqa: E402


def random_points(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    theta = np.radians(rng.uniform(25.0, 40.0, n))
    h = rng.uniform(3, 20, n) * PAPER.grains.diameter_m
    chi = rng.uniform(0.05, 1.0, n) * 1e4
    return theta, h, chi


def brentq_point(theta: float, h: float, chi: float) -> float:
    def f(u: float) -> float:
        return float(balance_residual(u, h, theta_rad=theta, chi_m2=chi, params=PAPER))

    if f(0.0) <= 0:
        return 0.0
    hi = 1.0
    while f(hi) > 0:
        hi *= 2.0
    return brentq(f, 0.0, hi, xtol=1e-15, rtol=1e-14)


def brentq_point_fast(theta: float, h: float, chi: float) -> float:
    """Scalar brentq with the balance written in plain floats (a fair, competent loop)."""
    p = PAPER
    d, phi, g = p.grains.diameter_m, p.grains.phi, p.setup.g_m_s2
    mu1, dmu, i0 = p.friction.mu1, p.friction.mu2 - p.friction.mu1, p.friction.i0
    big_d, beta, cd = p.drag.pillar_diameter_m, p.drag.beta, p.drag.cd
    c = math.cos(theta)
    a = 5 * d / (2 * math.sqrt(phi * g * h**3 * c))
    big_a = math.tan(theta) - mu1 - beta * chi * h * big_d
    k = cd * chi * big_d / (g * c)
    if big_a <= 0:
        return 0.0

    def f(u: float) -> float:
        x = a * u
        return big_a - dmu * x / (x + i0) - k * u * u

    hi = 1.0
    while f(hi) > 0:
        hi *= 2.0
    return brentq(f, 0.0, hi, xtol=1e-15, rtol=1e-14)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--n-loop", type=int, default=3000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    theta, h, chi = random_points(args.n)
    solve_steady(theta[:10], h[:10], chi[:10])  # compile / load the numba cache
    best = math.inf
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        sol = solve_steady(theta, h, chi)
        best = min(best, time.perf_counter() - t0)
    rate = args.n / best

    m = args.n_loop
    t0 = time.perf_counter()
    ref = np.array([brentq_point_fast(a, b, c) for a, b, c in zip(theta[:m], h[:m], chi[:m],
                                                                   strict=True)])
    loop_rate = m / (time.perf_counter() - t0)
    m2 = max(m // 10, 50)
    t0 = time.perf_counter()
    for a, b, c in zip(theta[:m2], h[:m2], chi[:m2], strict=True):
        brentq_point(a, b, c)
    api_loop_rate = m2 / (time.perf_counter() - t0)
    mask = ref > 0
    err = np.max(np.abs(sol.U_m_s[:m][mask] / ref[mask] - 1))
    steady = np.mean(sol.state_code == 0)

    print(f"points: {args.n:,} (steady fraction {steady:.3f})")
    print(f"solve_steady (full API, incl. Q, Fr, I_b): {rate:,.0f} points/s")
    print(f"scipy brentq per-point loop:               {loop_rate:,.0f} points/s "
          f"({m} points)")
    print(f"scipy brentq loop on pillarflow.balance_residual: {api_loop_rate:,.0f} points/s")
    print(f"ratio solve_steady / plain-float brentq loop: {rate / loop_rate:,.0f}x")
    print(f"ratio solve_steady / balance_residual brentq loop: {rate / api_loop_rate:,.0f}x")
    print(f"max relative difference vs brentq: {err:.2e}")
    print(f"target, one core: {verdict(rate / 1e6, 10, 'M points/s')}; "
          f"{verdict(rate / loop_rate, 150, 'x', fmt='.0f')} the plain-float loop")


if __name__ == "__main__":
    main()
