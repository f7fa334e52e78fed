"""Coverage of the bootstrap intervals of β and C_d (the inertial flow sequence), two-sided.

Issue 11 named C_d's interval ([2.44, 2.96], excluding the truth 3.0 while σ = 0.19); the
bootstrap test of ``test_coverage_bootstrap.py`` covers I0 only. Independent route: the
truth is known (PAPER drew the synthetic tables), θ1, θ2 are drawn about the truth as a
stopping fit would give them, and every resample refits I0 then (β, C_d) with its own
(θ1, θ2). As there, 39 resamples per seed and the interval [min, max] of the 39 refits
(nominal 95 %: the truth falls outside with probability 2/40 for a calibrated bootstrap).

100 seeds (binomial sd 2.2 %): coverage in [0.90, 0.99], each tail at most 6 % (nominal
2.5 %: a one-sided shift fails even when the total passes), and the bootstrap spread equal
to the covariance σ within 20 % (median over seeds); σ at most 1.6 × the spread of the
estimates (the too-wide side: the upper band is 1.0 since issue 20, see below).
Measured (review R1, these seeds, residual bootstrap): coverage I0 0.95, β 0.98, C_d 0.97;
tails ≤ 4 %; sd/σ 1.01, 1.06, 0.98 (200 seeds: 0.96, 0.965, 0.95). Since issue 20 (no
std column: HC3 σ, wild bootstrap on rᵢ/(1 − hᵢ)) both are conservative on these 9-point
stages.
Cost ≈ 0.25 s CPU per seed (≈ 28 s).
"""

import numpy as np

from pillarflow.fitting import fit_flow_sequence, synthetic_flow
from pillarflow.fitting.angles import FrictionAngles

N_SEEDS = 100
BAND = (0.90, 0.99)
TRUTH = {"I0": 0.35, "beta": 1.5, "cd": 3.0}


def test_bootstrap_coverage_flow_beta_cd_with_propagated_angles():
    cov = np.array([[0.15**2, 0.5 * 0.15 * 0.8], [0.5 * 0.15 * 0.8, 0.8**2]])
    rng = np.random.default_rng(77)
    below = {k: [] for k in TRUTH}
    above = {k: [] for k in TRUTH}
    ratio = {k: [] for k in TRUTH}
    vals = {k: [] for k in TRUTH}
    sds = {k: [] for k in TRUTH}
    for seed in range(N_SEEDS):
        data = synthetic_flow(seed=6000 + seed, chi_per_cm2=(0.0, 0.51),
                              h_scan_over_d=(5.0, 7.0, 9.0, 11.0),
                              theta_scan_deg=(27.0, 28.5, 30.0, 31.5, 33.0), with_std=False)
        t1, t2 = rng.multivariate_normal([22.2, 36.6], cov)
        res = fit_flow_sequence(data, n_boot=39, seed=seed,
                                angles=FrictionAngles(t1, t2, cov))
        names = [e.name for e in res.estimates if e.free]
        s = res.boot_samples
        s = s[np.all(np.isfinite(s), axis=1)]
        assert s.shape[0] >= 37
        for k, t in TRUTH.items():
            col = s[:, names.index(k)]
            below[k].append(t < col.min())
            above[k].append(t > col.max())
            ratio[k].append(np.std(col, ddof=1) / res[k].std)
            vals[k].append(res.value(k))
            sds[k].append(res[k].std)
    for k in TRUTH:
        lo, hi = float(np.mean(below[k])), float(np.mean(above[k]))
        assert BAND[0] <= 1 - lo - hi <= 1.0, (k, 1 - lo - hi)
        assert lo <= 0.06 and hi <= 0.06, (k, lo, hi)
        assert abs(float(np.median(ratio[k])) - 1) <= 0.2, (k, np.median(ratio[k]))
    # too wide: σ against the spread of the estimates over the seeds. Issue 20: without a
    # std column σ is HC3 and the wild bootstrap draws rᵢ/(1 − hᵢ), conservative on these
    # 9-point stages (β's [min, max] covers 1.00 of 100); both must stay within 1.6 × the
    # spread (a σ twice too wide fails)
    for k in TRUTH:
        v = np.asarray(vals[k])
        assert np.median(sds[k]) <= 1.6 * np.std(v, ddof=1), (k, np.median(sds[k]),
                                                                np.std(v, ddof=1))
