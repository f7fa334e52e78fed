"""Campaign grouping, the tidy table, derived quantities, and the lab figures."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from matplotlib.figure import Figure

from pillarflow.errors import DataFormatError
from pillarflow.lab import (
    TIDY_COLUMNS,
    Campaign,
    analyse_run,
    q_tilde_scale_kg_s,
    read_campaign_table,
    synthetic_record,
    write_scale_record,
)
from pillarflow.params import PAPER
from pillarflow.viz.lab_plots import plot_flow_rate, plot_runs


def _runs(q_values, meta):
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i, q in enumerate(q_values):
            rec, _ = synthetic_record(seed=i, q_kg_s=q, plateau_s=15, tail_s=4,
                                      metadata=dict(meta, run_id=f"r{i}"))
            out.append(analyse_run(rec))
    return out


META = {"theta_deg": 29.5, "chi_per_cm2": 0.51, "h_over_d": 10.0, "gate_mm": 5.5}


def test_q_tilde_scale_by_hand():
    # rho W g^1/2 d^3/2 with rho = 0.60 * 2520 (paper Sec. II.B), W = 0.37 m, d = 450 um
    assert q_tilde_scale_kg_s(PAPER) == pytest.approx(
        1512.0 * 0.37 * math.sqrt(9.81) * 450e-6**1.5, rel=1e-12)


def test_derived_quantities_of_a_run():
    run = _runs([0.2], META)[0]
    h = 10.0 * 450e-6
    u = run.Q_kg_s / (1512.0 * 0.37 * h)  # U = Q / (rho W h)
    assert run.U_m_s == pytest.approx(u, rel=1e-12)
    assert run.Fr == pytest.approx(u / math.sqrt(9.81 * h * math.cos(math.radians(29.5))))
    assert run.I_b == pytest.approx(
        2.5 * u * 450e-6 / math.sqrt(0.6 * 9.81 * h**3 * math.cos(math.radians(29.5))))
    assert run.h_mm == pytest.approx(4.5)


def test_repeats_grouped_mean_and_standard_error(tmp_path):
    qs = [0.20, 0.21, 0.19]
    runs = _runs(qs, META) + _runs([0.1], dict(META, theta_deg=27.0))
    camp = Campaign(runs)
    table = camp.table()
    assert list(table.columns) == list(TIDY_COLUMNS)
    assert len(table) == 2
    row = [r for r in table.rows() if r["theta_deg"] == 29.5][0]
    q_runs = np.array([r.Q_kg_s for r in runs[:3]])
    assert row["n_repeats"] == 3
    assert row["Q_kg_s"] == pytest.approx(q_runs.mean(), rel=1e-12)
    assert row["Q_std_kg_s"] == pytest.approx(q_runs.std(ddof=1) / math.sqrt(3), rel=1e-9)
    assert row["Q_tilde"] == pytest.approx(q_runs.mean() / q_tilde_scale_kg_s(), rel=1e-12)
    single = [r for r in table.rows() if r["theta_deg"] == 27.0][0]
    assert single["n_repeats"] == 1
    assert single["Q_std_kg_s"] == pytest.approx(runs[3].Q_std_kg_s)
    path = camp.to_csv(tmp_path / "tidy.csv")
    back = read_campaign_table(path)
    for col in ("chi_per_cm2", "theta_deg", "h_over_d", "Q_tilde", "Q_tilde_std", "n_repeats"):
        np.testing.assert_allclose(back[col], table[col], rtol=1e-15)
    assert list(back["run_ids"]) == list(table["run_ids"])
    with pytest.raises(Exception, match="exists"):
        camp.to_csv(path)


def test_unsteady_run_left_out_of_group():
    runs = _runs([0.2, 0.2], META)
    rec, _ = synthetic_record(seed=9, plateau_s=1.0, metadata=dict(META, run_id="bad"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs.append(analyse_run(rec))
        (group,) = Campaign(runs).groups()
    assert group.n_runs == 3 and group.n_repeats == 2 and "bad" not in group.run_ids


def test_read_campaign_table_errors(tmp_path):
    bad = tmp_path / "t.csv"
    bad.write_text("chi_per_cm2,theta_deg,h_over_d,Qtilde,Q_tilde_std,n_repeats\n0,29,10,1,0.1,3\n")
    with pytest.raises(DataFormatError, match="'Q_tilde'.*found 'Qtilde'"):
        read_campaign_table(bad)
    bad.write_text(",".join(TIDY_COLUMNS[:6]) + "\n0,29,ten,1,0.1,3\n")
    with pytest.raises(DataFormatError, match=r"t.csv:2: column 'h_over_d' holds 'ten'"):
        read_campaign_table(bad)
    bad.write_text("")
    with pytest.raises(DataFormatError, match="empty"):
        read_campaign_table(bad)


def test_campaign_from_files(tmp_path):
    paths = []
    for i in range(2):
        rec, _ = synthetic_record(seed=i, plateau_s=12, tail_s=3)
        paths.append(write_scale_record(tmp_path / f"r{i}.csv", rec.time_s, rec.mass_kg, {}))
    camp = Campaign.from_files(paths, theta_deg=30.0, chi_per_cm2=0.0, h_mm=4.0)
    (g,) = camp.groups()
    assert g.n_repeats == 2 and g.h_over_d == pytest.approx(4.0 / 0.45)


def test_plots_return_figures(tmp_path):
    runs = _runs([0.2, 0.3], META)
    for fig in (plot_runs(runs), plot_runs(runs[0], inset=False), plot_flow_rate(runs)):
        assert isinstance(fig, Figure)
        fig.savefig(tmp_path / "f.png")
    ax = plot_runs(runs).axes[0]
    # one steady window per run, drawn as a wide band along the run's own curve
    assert all(r.steady for r in runs)
    assert len([ln for ln in ax.get_lines() if ln.get_linewidth() >= 5]) == 2
    assert (tmp_path / "f.png").stat().st_size > 1000


def test_conditions_without_a_steady_run_leave_the_tidy_table(tmp_path):
    # a condition whose only run has no plateau (a record of a scale that never moves)
    from pillarflow.fitting import read_flow_csv
    from pillarflow.lab import NoPlateauWarning, ScaleRecord

    good = _runs([0.2, 0.21], META)
    t = np.arange(0, 30, 0.02)
    flat = ScaleRecord(time_s=t, mass_kg=np.full(t.size, 0.35),
                       metadata=dict(META, theta_deg=25.0, run_id="flat"), source="flat",
                       warnings=())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bad = analyse_run(flat)
    assert not bad.steady
    camp = Campaign([*good, bad])
    assert len(camp.groups()) == 2
    with pytest.warns(NoPlateauWarning, match="left out of the tidy table"):
        table = camp.table()
    assert len(table) == 1
    path = table.to_csv(tmp_path / "tidy.csv")
    assert len(read_flow_csv(path)) == 1  # the fits read it as it is


def _run_at(q, seed, **meta):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec, _ = synthetic_record(seed=seed, q_kg_s=q, plateau_s=15, tail_s=4,
                                  metadata=dict(META, run_id=f"s{seed}", **meta))
        return analyse_run(rec)


def test_groups_by_nominal_values_within_the_stated_tolerance(tmp_path):
    """Issue 11: χ = 0.51 groups came out as 0.5099999999999999 (a float mean) next to 0.51,
    and gates 0.02 mm apart (the same aperture) were split. One density = one χ, exactly."""
    runs = [_run_at(0.20, 0, chi_per_cm2=0.51, gate_mm=5.511),
            _run_at(0.20, 1, chi_per_cm2=0.51, gate_mm=5.487),   # same gate within 0.05 mm
            _run_at(0.20, 2, chi_per_cm2=0.51, gate_mm=5.500),
            _run_at(0.10, 3, chi_per_cm2=0.51, gate_mm=4.40),    # another condition
            _run_at(0.15, 4, chi_per_cm2=0.51, theta_deg=30.0, gate_mm=5.50)]
    groups = Campaign(runs).groups()
    assert len(groups) == 3
    big = [g for g in groups if g.n_runs == 3]
    assert len(big) == 1 and big[0].n_repeats == 3
    # exact nominal values (a float mean of three 0.51 is 0.5099999999999999)
    assert {g.chi_per_cm2 for g in groups} == {0.51}
    assert {g.theta_deg for g in groups} == {29.5, 30.0}
    table = Campaign(runs).table()
    assert table["n_repeats"].dtype.kind == "i"
    assert all(type(r["n_repeats"]) is int for r in table.rows())
    path = table.to_csv(tmp_path / "flow.csv")
    back = read_campaign_table(path)
    assert sorted(set(back["chi_per_cm2"].tolist())) == [0.51]
    assert back["n_repeats"].dtype.kind == "i"


def test_thickness_grouping_tolerance_without_gates():
    """Without gates the repeats are runs whose h/d agree within 0.25 (the 0.1 mm reading)."""
    meta = {k: v for k, v in META.items() if k != "gate_mm"}
    runs = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i, hd in enumerate((10.0, 10.2, 12.0)):
            rec, _ = synthetic_record(seed=i, q_kg_s=0.2, plateau_s=15, tail_s=4,
                                      metadata=dict(meta, h_over_d=hd, run_id=f"h{i}"))
            runs.append(analyse_run(rec))
    groups = Campaign(runs).groups()
    assert sorted(g.n_runs for g in groups) == [1, 2]


def test_one_density_one_chi_across_slopes():
    """Review of issue 11: runs of one density typed 0.51 and 0.5099999999999 (within the
    0.5 % tolerance) are one density, so every group of it, at every slope, reports the same
    nominal χ — not 0.51 in one group and 0.5099999999999 in another (duplicate legends)."""
    runs = [_run_at(0.20, 0, chi_per_cm2=0.51),
            _run_at(0.20, 1, chi_per_cm2=0.51),
            _run_at(0.20, 2, chi_per_cm2=0.5099999999999),
            _run_at(0.15, 3, chi_per_cm2=0.5099999999999, theta_deg=30.0),
            _run_at(0.15, 4, chi_per_cm2=0.5099999999999, theta_deg=30.0)]
    groups = Campaign(runs).groups()
    assert sorted(g.n_repeats for g in groups) == [2, 3]
    assert {g.chi_per_cm2 for g in groups} == {0.5099999999999}  # median of the 5 runs
    assert all(type(g.n_repeats) is int for g in groups)
