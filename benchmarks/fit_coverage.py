"""Coverage of the fits' σ and 95 % intervals when the noise is not what the fit assumes.

Issue 20's table, re-measured with the project's own generators
(:func:`pillarflow.fitting.synthetic_stopping`, :func:`~pillarflow.fitting.synthetic_flow`):
for every row, over ``--seeds`` synthetic tables with a hidden truth, the fraction of
seeds whose ±1.96 σ interval and whose bootstrap ``ci95`` hold the truth, the spread of
the estimates over the mean σ, and the warnings the fits print.

Rows (truth: PAPER, θ1(0) = 22.2°, θ2 = 36.6°, λ = 1.55, α = 10.2, I0 = 0.35, β = 1.5,
C_d = 3, b = 0.14):

* ``stop_rel`` — stopping table, 4 densities × 10 points, 3 % relative noise, no std
  column, θ1(χ) slightly curved (tan θ1 = tan θ1(0) + α x + γ x², γ x_max² = 0.002; the
  truth of the linear law and of the global α fit is the least-squares line through the
  true tan θ1 at the four densities);
* ``flow_stop`` — ``fit flow --stopping`` on such a stopping table (law not curved) and a
  flow table with 4 % log-normal noise and its std column;
* ``flow_het`` — flow table with additive noise σᵢ = √((0.04 Q̃)² + 0.25²) and a std column
  3 × too large, θ1, θ2 at the truth (``fit flow`` with its defaults);
* ``flow_het_rel`` — the same with ``--residuals relative`` ((Q̃_m − Q̃)/σ: the additive
  noise's own scale);
* ``tiny`` — stopping fit on 2 densities × 6 points, 3 % relative noise, no std column;
* ``tiny_w`` — the same with a constant std column (the mean σ: right scale, wrong shape);
* ``scaling`` — Pouliquen's b on 25 points Q̃ = 0.14 X + additive σᵢ as in ``flow_het``
  (std column 3 × too large), the h_stop law from a ``stop_rel``-like fit propagated.

Run (about 10 minutes on one core at the defaults)::

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/fit_coverage.py --seeds 200 --n-boot 200

``--rows stop_rel,flow_het`` picks rows; ``--workers N`` spreads seeds over processes.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor

import numpy as np

Z95 = 1.959963984540054
X_OF_CHI = 1e4 * 2e-3 * 450e-6        # χ D d per (1/cm²), PAPER's D and d
TAN1_0 = math.tan(math.radians(22.2))
ALPHA = 10.2
GAMMA = 0.002 / (1.0 * X_OF_CHI) ** 2  # curvature of θ1(χ) in the stop_rel row
FLOW_KW = {"chi_per_cm2": (0.0, 0.51), "h_scan_over_d": (5.0, 7.0, 9.0, 11.0),
           "theta_scan_deg": (27.0, 28.5, 30.0, 31.5, 33.0)}


def _truth_law(chis, curved):
    x = np.asarray(chis) * X_OF_CHI
    tan1 = TAN1_0 + ALPHA * x + (GAMMA * x**2 if curved else 0.0)
    a, s = np.polynomial.polynomial.polyfit(x, tan1, 1)
    return tan1, float(a), float(s)


def _stop_truth(chis, curved):
    from pillarflow.fitting.results import theta1_name
    tan1, a, s = _truth_law(chis, curved)
    per = {theta1_name(c): math.degrees(math.atan(t)) for c, t in zip(chis, tan1, strict=True)}
    per.update({"theta2_deg": 36.6, "lambda": 1.55})
    law = {"tan_theta1_0": a, "alpha": s}
    glob = {"theta1_0_deg": math.degrees(math.atan(a)), "alpha": s, "theta2_deg": 36.6,
            "lambda": 1.55}
    return per, law, glob, tan1


def _law_pseudo_truth(res, chis, tan1):
    """What the linear law estimates when θ1(χ) is curved: the same (G)LS line, with the
    seed's own weights, through the true tan θ1 (the truth of a misspecified fit)."""
    law = res.linear_law
    x = np.asarray(chis) * X_OF_CHI
    design = np.column_stack([np.ones_like(x), x])
    if law.covariance_method in ("weighted", "rescaled"):
        th1 = np.array([res.per_density.value(n) for n in res.per_density.free_names[2:]])
        jac = np.radians(1.0) / np.cos(np.radians(th1)) ** 2
        w = np.linalg.inv(res.per_density.covariance[2:, 2:] * np.outer(jac, jac))
    else:
        w = np.eye(x.size)
    a, b = np.linalg.solve(design.T @ w @ design, design.T @ w @ tan1)
    return {"tan_theta1_0": float(a), "alpha": float(b)}


_GLOBAL = {}


def _global_pseudo_truth(row, chis, n_per, tan1):
    """The global α fit on noise-free data (its truth when θ1(χ) is curved)."""
    if row not in _GLOBAL:
        from pillarflow.fitting import fit_hstop_alpha, synthetic_stopping
        clean = synthetic_stopping(chi_per_cm2=chis, n_per_density=n_per, noise_over_d=0.0,
                                   with_std=False, tan_theta1=tan1)
        g = fit_hstop_alpha(clean, n_boot=0)
        _GLOBAL[row] = {k: g.value(k) for k in ("theta1_0_deg", "alpha", "theta2_deg",
                                                "lambda")}
    return _GLOBAL[row]


def _record(res, truth, prefix):
    out = {}
    for k, t in truth.items():
        e = res[k]
        out[f"{prefix}{k}"] = (e.value, e.std, None if e.ci95 is None else e.ci95, t)
    return out


def _warns(res):
    return [w for w in res.warnings]


def one_seed(row: str, seed: int, n_boot: int) -> tuple[dict, list[str]]:
    from pillarflow.fitting import (
        FlowData,
        fit_flow_sequence,
        fit_hstop,
        fit_scaling,
        pouliquen_abscissa,
        synthetic_flow,
        synthetic_stopping,
    )
    from pillarflow.params import PAPER
    if row in ("stop_rel", "tiny", "tiny_w"):
        chis = (0.0, 0.25, 0.51, 1.0) if row == "stop_rel" else (0.0, 1.0)
        n_per = 10 if row == "stop_rel" else 6
        curved = row == "stop_rel"
        per_t, law_t, glob_t, tan1 = _stop_truth(chis, curved)
        data = synthetic_stopping(chi_per_cm2=chis, n_per_density=n_per, noise_over_d=0.0,
                                  rel_noise=0.03, with_std=False, tan_theta1=tan1,
                                  seed=10_000 + seed)
        if row == "tiny_w":
            from pillarflow.fitting import StoppingData
            sd = np.full(len(data), 0.03 * np.mean(np.linspace(1.5, 14.0, n_per)))
            data = StoppingData(data.chi_per_cm2, data.theta_deg, data.hstop_over_d, sd)
        res = fit_hstop(data, n_boot=n_boot, seed=seed)
        rec = _record(res.per_density, per_t, "")
        if res.linear_law is not None:
            rec.update(_record(res.linear_law, _law_pseudo_truth(res, chis, tan1), "law:"))
        if res.global_alpha is not None:
            rec.update(_record(res.global_alpha, _global_pseudo_truth(row, chis, n_per, tan1),
                               "global:"))
        return rec, list(res.warnings)
    if row == "flow_stop":
        stop = synthetic_stopping(noise_over_d=0.0, rel_noise=0.03, with_std=False,
                                  seed=20_000 + seed)
        sf = fit_hstop(stop, n_boot=n_boot, seed=seed)
        flow = synthetic_flow(seed=30_000 + seed)
        res = fit_flow_sequence(flow, params=sf.params, angles=sf, n_boot=n_boot, seed=seed)
        return (_record(res, {"I0": 0.35, "beta": 1.5, "cd": 3.0}, ""),
                _warns(res))
    if row in ("flow_het", "flow_het_rel"):
        flow = synthetic_flow(seed=40_000 + seed, abs_noise=0.25, std_factor=3.0)
        res = fit_flow_sequence(flow, params=PAPER, n_boot=n_boot, seed=seed,
                                residuals="log" if row == "flow_het" else "relative")
        return (_record(res, {"I0": 0.35, "beta": 1.5, "cd": 3.0}, ""), _warns(res))
    if row == "scaling":
        n = 25
        cols = {"chi_per_cm2": np.zeros(n), "theta_deg": np.linspace(25.0, 32.0, n),
                "h_over_d": np.linspace(6.0, 14.0, n)}
        x = pouliquen_abscissa(FlowData.from_columns({**cols, "Q_tilde": np.ones(n)}))
        rng = np.random.default_rng(50_000 + seed)
        m = 0.14 * x
        sig = np.hypot(0.04 * m, 0.25)
        q = m + sig * rng.standard_normal(n)
        q = np.where(q > 0, q, 0.01 * m)
        data = FlowData.from_columns({**cols, "Q_tilde": q, "Q_tilde_std": 3.0 * sig})
        stop = synthetic_stopping(noise_over_d=0.0, rel_noise=0.03, with_std=False,
                                  seed=60_000 + seed)
        sf = fit_hstop(stop, n_boot=n_boot, seed=seed)
        res = fit_scaling(data, stopping=sf, params=sf.params, n_boot=n_boot, seed=seed)
        return _record(res, {"b": 0.14}, ""), _warns(res)
    raise SystemExit(f"unknown row {row!r}")


def _job(args):
    row, seed, n_boot = args
    try:
        return one_seed(row, seed, n_boot)
    except Exception as exc:  # a failed fit is reported, not hidden
        return {"__error__": (repr(exc),)}, []


def _short(w: str) -> str:
    """A warning without its numbers, to count kinds."""
    import re
    w = re.sub(r"row \d+", "row N", w)
    w = re.sub(r"[-+]?\d[\d.e+-]*", "#", w)
    return w[:150]


def summarise(row: str, results: list, n_boot: int) -> list[str]:
    lines = []
    errors = sum(1 for r, _ in results if "__error__" in r)
    recs = [r for r, _ in results if "__error__" not in r]
    keys = list(recs[0]) if recs else []
    for k in keys:
        vals = np.array([r[k][0] for r in recs if k in r])
        sds = np.array([r[k][1] for r in recs if k in r], dtype=float)
        t = recs[0][k][3]
        ok_sd = np.isfinite(sds)
        cov_sig = (np.mean(np.abs(vals[ok_sd] - t) <= Z95 * sds[ok_sd])
                   if ok_sd.any() else float("nan"))
        cis = [r[k][2] for r in recs if k in r]
        ci_hits = [c[0] <= t <= c[1] for c in cis if c is not None and np.all(np.isfinite(c))]
        cov_ci = float(np.mean(ci_hits)) if ci_hits else float("nan")
        ratio = (float(np.std(vals, ddof=1) / np.mean(sds[ok_sd])) if ok_sd.sum() > 2
                 else float("nan"))
        bias = float((np.mean(vals) - t) / np.std(vals, ddof=1)) if vals.size > 2 else np.nan
        min_sd = float(np.min(sds[ok_sd])) if ok_sd.any() else float("nan")
        mean_sd = float(np.mean(sds[ok_sd])) if ok_sd.any() else float("nan")
        lines.append(f"| {row} | {k} | {ratio:.2f} | {cov_sig:.3f} | {cov_ci:.3f} | "
                     f"{bias:+.2f} | {int((~ok_sd).sum())} | {min_sd:.3g} | {mean_sd:.3g} |")
    counts = Counter(_short(w) for _, ws in results for w in set(ws))
    lines.append(f"  {row}: {len(recs)} seeds fitted, {errors} failed; warnings "
                 "(fraction of seeds):")
    for w, c in counts.most_common(8):
        lines.append(f"    {c / max(len(results), 1):.2f}  {w}")
    return lines


def main(argv=None) -> int:
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--n-boot", type=int, default=200)
    ap.add_argument("--rows", default="stop_rel,flow_stop,flow_het,flow_het_rel,tiny,tiny_w,"
                    "scaling")
    ap.add_argument("--workers", type=int, default=1)
    a = ap.parse_args(argv)
    print(f"# fit_coverage: seeds 0..{a.seeds - 1}, n_boot {a.n_boot}, command: "
          f"{' '.join([os.path.basename(sys.executable), *sys.argv])}")
    print("| row | parameter | spread/mean σ | coverage ±1.96σ | coverage ci95 | bias/spread | "
          "σ n/a | min σ | mean σ |")
    print("|---|---|---|---|---|---|---|---|---|")
    for row in a.rows.split(","):
        t0 = time.time()
        jobs = [(row, s, a.n_boot) for s in range(a.seeds)]
        if a.workers > 1:
            with ProcessPoolExecutor(a.workers) as ex:
                results = list(ex.map(_job, jobs, chunksize=4))
        else:
            results = [_job(j) for j in jobs]
        for line in summarise(row, results, a.n_boot):
            print(line, flush=True)
        print(f"  ({row}: {time.time() - t0:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
