"""β, C_d regression and the μ(I) comparison on synthetic runs (no LAMMPS)."""

import math

import numpy as np
import pytest

from pillarflow.dem.calibrate import compare_bare, fit_drag
from pillarflow.params import PAPER
from pillarflow.physics.rheology import bagnold_inertial_number


def test_fit_drag_recovers_a_known_law():
    rng = np.random.default_rng(0)
    fr = np.linspace(0.1, 1.0, 8)
    y = 1.5 + 3.0 * fr**2 + rng.normal(0, 0.02, fr.size)  # the paper's law + noise
    runs = [{"n_pillars": 1, "Fr": f, "F_pillar_normalised": v, "steady": True}
            for f, v in zip(fr, y, strict=True)]
    unsteady = {"n_pillars": 1, "Fr": 0.5, "F_pillar_normalised": 100.0, "steady": False}
    fit = fit_drag(runs + [{"n_pillars": 0, "Fr": 0.3}, unsteady])  # both are left out
    assert fit.n_runs == 8
    assert fit.beta == pytest.approx(1.5, abs=4 * fit.beta_err)
    assert fit.cd == pytest.approx(3.0, abs=4 * fit.cd_err)
    assert 0 < fit.beta_err < 0.1


def test_compare_bare_uses_bagnold_inertial_number():
    d, h, u, th = 450e-6, 10 * 450e-6, 0.2, math.radians(25)
    run = {"n_pillars": 0, "theta_deg": 25.0, "h_over_d": 10.0, "U_m_s": u, "phi": 0.6,
           "basal_shear_stress_Pa": 1.0, "driving_stress_Pa": 1.0, "steady": True}
    (row,) = compare_bare([run])
    # I_b = 5 U d / (2 sqrt(φ g h³ cos θ)) (paper Sec. III)
    assert row["I_b"] == pytest.approx(5 * u * d / (2 * math.sqrt(0.6 * 9.81 * h**3
                                                                  * math.cos(th))))
    assert row["I_b"] == pytest.approx(float(bagnold_inertial_number(
        u, h, theta_rad=th, grain_diameter_m=d, phi=0.6, g_m_s2=9.81)))
    fr = PAPER.friction
    assert fr.mu1 < row["mu_paper"] < fr.mu2


def _bare_run(theta_deg, i_b, h_over_d=10.0, d=450e-6, phi=0.6):
    """A synthetic steady bare run whose U gives the Bagnold basal I = i_b (inverted by
    hand: U = 2 I_b sqrt(φ g h³ cos θ) / (5 d))."""
    th = math.radians(theta_deg)
    h = h_over_d * d
    u = 2 * i_b * math.sqrt(phi * 9.81 * h**3 * math.cos(th)) / (5 * d)
    return {"n_pillars": 0, "theta_deg": theta_deg, "h_over_d": h_over_d, "U_m_s": u,
            "phi": phi, "basal_shear_stress_Pa": 1.0, "driving_stress_Pa": 1.0, "steady": True}


def test_fit_mu_of_i_recovers_a_known_law():
    from pillarflow.dem.calibrate import fit_mu_of_i

    mu1, mu2, i0 = math.tan(math.radians(21.0)), math.tan(math.radians(33.0)), 0.4
    runs = []
    for th in (23.0, 25.0, 27.0, 29.0, 31.0):
        t = math.tan(math.radians(th))
        i_b = i0 * (t - mu1) / (mu2 - t)  # the inverse of μ(I), solved by hand
        runs.append(_bare_run(th, i_b))
    runs.append(dict(_bare_run(26.0, 0.1), steady=False))  # not steady: left out
    fit = fit_mu_of_i(runs)
    assert fit.n_runs == 5
    assert fit.theta1_deg == pytest.approx(21.0, abs=1e-6)
    assert fit.theta2_deg == pytest.approx(33.0, abs=1e-6)
    assert fit.i0 == pytest.approx(0.4, rel=1e-6)


def test_fit_mu_of_i_needs_three_slopes():
    from pillarflow.dem.calibrate import fit_mu_of_i
    from pillarflow.errors import ParameterError

    with pytest.raises(ParameterError, match=">= 3 steady"):
        fit_mu_of_i([_bare_run(25.0, 0.1), _bare_run(27.0, 0.2)])


def test_fit_drag_reports_its_degrees_of_freedom_and_says_when_they_are_few():
    runs = [{"n_pillars": 1, "Fr": f, "F_pillar_normalised": 1.5 + 3.0 * f * f + e,
             "steady": True} for f, e in [(0.1, 0.01), (0.4, -0.02), (0.8, 0.01)]]
    fit = fit_drag(runs)
    assert fit.dof == 1 and fit.n_runs == 3
    assert "1 degree(s) of freedom" in fit.note  # one residual: said, not hidden
    doc = fit.to_dict()
    for key in ("beta", "beta_std", "cd", "cd_std", "dof", "n_runs", "redchi2"):
        assert key in doc
    assert math.isnan(fit.beta_ci95[0])  # no bootstrap over 3 runs
    exact = fit_drag(runs[:2])
    assert exact.dof == 0 and math.isnan(exact.beta_std) and "exact fit" in exact.note


def test_fit_drag_matches_an_independent_line_fit_and_bootstraps_over_runs():
    rng = np.random.default_rng(3)
    fr = np.linspace(0.1, 0.8, 10)
    y = 1.5 + 3.0 * fr**2 + rng.normal(0, 0.05, fr.size)
    runs = [{"n_pillars": 1, "Fr": f, "F_pillar_normalised": v, "steady": True}
            for f, v in zip(fr, y, strict=True)]
    fit = fit_drag(runs, n_boot=400)
    # numpy.polyfit with cov=True (scaled by the residual variance) is an independent route
    p, cov = np.polyfit(fr**2, y, 1, cov=True)
    assert fit.cd == pytest.approx(p[0], rel=1e-10) and fit.beta == pytest.approx(p[1])
    assert fit.cd_std == pytest.approx(math.sqrt(cov[0, 0]), rel=1e-8)
    assert fit.beta_std == pytest.approx(math.sqrt(cov[1, 1]), rel=1e-8)
    assert fit.dof == 8 and fit.note == ""
    lo, hi = fit.beta_ci95
    assert lo < fit.beta < hi and 0.5 < (hi - lo) / (2 * 1.96 * fit.beta_std) < 2.0


def test_arrangement_table_pools_random_seeds_and_uses_the_pooled_cd():
    from pillarflow.dem.calibrate import arrangement_table

    base = {"n_pillars": 2, "steady": True, "chi_per_cm2": 1.0, "theta_deg": 33.0,
            "h_over_d": 8.0}
    runs = [dict(base, Fr=0.4, F_pillar_normalised=2.0, arrangement="lattice",
                 orientation_deg=0.0),
            dict(base, Fr=0.4, F_pillar_normalised=2.2, arrangement="lattice",
                 orientation_deg=45.0)]
    runs += [dict(base, Fr=0.4, F_pillar_normalised=v, arrangement="random", seed=s)
             for s, v in [(1, 2.1), (2, 2.3), (3, 2.5)]]
    rows = {r["arrangement"]: r for r in arrangement_table(runs, cd=3.0)}
    assert set(rows) == {"lattice 0°", "lattice 45°", "random"}
    assert rows["random"]["n_runs"] == 3
    assert rows["random"]["F_normalised_std"] == pytest.approx(0.2)
    assert rows["lattice 0°"]["beta_eff_mean"] == pytest.approx(2.0 - 3.0 * 0.16)


def test_measured_throughput_constants_are_those_of_the_stored_campaign():
    from pathlib import Path

    from pillarflow.dem.calibrate import (
        MEASURED_ATOM_STEPS_PER_S,
        load_results,
        measured_throughput,
    )

    stored = sorted((Path(__file__).parents[2] / "docs/data/dem_campaign").glob("*.json"))
    if not stored:
        pytest.skip("stored campaign not in this checkout")
    got = measured_throughput(load_results(stored))
    assert set(got) == set(MEASURED_ATOM_STEPS_PER_S)
    for mu_r, (lo, mid, hi) in MEASURED_ATOM_STEPS_PER_S.items():
        assert got[mu_r] == pytest.approx((lo, mid, hi), rel=0.01)


def test_run_cost_estimate_brackets_the_stored_forest_runs_wall_time():
    from pathlib import Path

    from pillarflow.dem.calibrate import load_results, run_cost_s

    stored = sorted((Path(__file__).parents[2] / "docs/data/dem_campaign")
                    .glob("forest_*.json"))
    if not stored:
        pytest.skip("stored campaign not in this checkout")
    for r in load_results(stored):
        lo, mid, hi = run_cost_s(r["n_grains"], rolling_friction=0.1, max_steps=r["steps"])
        assert lo <= r["wall_s"] <= hi  # the plan's range holds what was measured
        assert 0.5 < mid / r["wall_s"] < 2.0


def test_plan_prints_measured_costs_and_refuses_a_zero_speed(capsys):
    import json

    from pillarflow.cli import main

    assert main(["dem", "calibrate", "--plan", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    groups = {r["group"] for r in doc["runs"]}
    assert groups == {"contacts", "validate", "drag", "arrangement"}
    assert "measured" in doc["basis"]
    assert all(r["estimated_wall_s_range"][0] <= r["estimated_wall_s"]
               <= r["estimated_wall_s_range"][1] for r in doc["runs"])
    assert main(["dem", "calibrate", "--plan", "--speed", "0"]) == 2


def test_arrangement_table_intervals_over_seeds_and_within_a_run():
    from pillarflow.dem.calibrate import arrangement_table

    base = {"n_pillars": 2, "steady": True, "chi_per_cm2": 1.0, "theta_deg": 33.0,
            "h_over_d": 8.0, "Fr": 0.4, "F_pillar_normalised": 2.0, "U_reduced": 1.0,
            "driving_stress_Pa": 10.0}
    lattice = dict(base, arrangement="lattice", orientation_deg=0.0, F_pillar_N=2e-3,
                   F_pillar_N_stderr=1e-4, forest_stress_Pa=3.0)  # older run: no share key
    randoms = [dict(base, arrangement="random", seed=s, F_pillar_N=v * 1e-3,
                    forest_share=0.1 * v) for s, v in [(1, 1.0), (2, 2.0), (3, 3.0)]]
    other_slope = dict(lattice, theta_deg=36.0)
    rows = arrangement_table([lattice, *randoms, other_slope], cd=3.0)
    assert [(r["arrangement"], r["theta_deg"]) for r in rows] == [
        ("lattice 0°", 33.0), ("random", 33.0), ("lattice 0°", 36.0)]
    lat, rnd = rows[0], rows[1]
    # one run: 1.96 × its block standard error; the share from the stored stresses
    assert lat["F_pillar_N_ci95"] == pytest.approx([2e-3 - 1.96e-4, 2e-3 + 1.96e-4])
    assert lat["forest_share_mean"] == pytest.approx(0.3)
    assert lat["interval"] == "within-run blocks"
    # three seeds 1, 2, 3 mN: mean 2, s = 1, Student t(0.975, 2 dof) = 4.3027 (tables)
    half = 4.302653 / math.sqrt(3) * 1e-3
    assert rnd["F_pillar_N_ci95"] == pytest.approx([2e-3 - half, 2e-3 + half], rel=1e-6)
    assert rnd["forest_share_ci95"][1] == pytest.approx(0.2 + 100 * half, rel=1e-6)
    assert rnd["seeds"] == [1, 2, 3] and rnd["interval"] == "runs (t, 2 dof)"
    rel, lo, hi = rnd["F_vs_lattice0"]
    assert rel == pytest.approx(0.0)
    assert hi == pytest.approx(math.hypot(half / 2e-3, 1.96e-4 / 2e-3), rel=1e-6)
    assert lo == pytest.approx(-hi)
