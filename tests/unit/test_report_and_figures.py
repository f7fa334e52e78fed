"""The reproduce report and its figures, as a reader sees them (issue 11).

Digits follow σ, names are for people, the paper's quoted errors appear (checked against
the paper's text where it is available), the figures draw windows and fits only for steady
runs, the Fig. 2 inset hides no point, and the h ≈ 10 d panels hold the slope series only.
"""

from __future__ import annotations

import dataclasses
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from pillarflow.fitting import fit_hstop, synthetic_stopping
from pillarflow.lab import analyse_run, synthetic_record
from pillarflow.reproduce.figures import slope_series_mask
from pillarflow.reproduce.report import ParameterRow, decimals_for, fmt_pm, parameter_table_html
from pillarflow.viz.fit_plots import plot_hstop_fit
from pillarflow.viz.lab_plots import plot_runs

PAPER_TEXT = Path(__file__).resolve().parents[3] / "shared" / "paper" / "000_04f43ac4229ad42c.txt"


@pytest.mark.parametrize(("value", "std", "text"), [
    (23.3, 0.033, "23.30 ± 0.03"),      # the example
    (0.3479, 0.0544, "0.35 ± 0.05"),
    (1.5074, 0.0142, "1.507 ± 0.014"),   # leading 1: two significant digits
    (36.64, 0.94, "36.6 ± 0.9"),
    (1.234, 0.096, "1.2 ± 0.1"),         # σ rounds up to the next decade
    (41.5, 5.2, "42 ± 5"),
])
def test_value_printed_to_the_place_of_its_sigma(value, std, text):
    assert fmt_pm(value, std) == text


def test_decimals_without_sigma():
    assert decimals_for(None) is None and decimals_for(float("nan")) is None
    assert fmt_pm(0.155, None) == "0.155"


def test_parameter_table_names_for_people_and_the_papers_error():
    rows = [ParameterRow("cd (inertial fit)", "–", 3.0, 2.7646, 0.1734, 3.0, (2.4651, 3.0547),
                         label="C_d (inertial fit, Eq. 6)", published_error=1.0),
            ParameterRow("theta1_deg (chi = 0.25 cm^-2)", "°", 22.4, 23.3448, 0.0628,
                         23.318, (23.24, 23.46), label="θ1 (χ = 0.25 cm⁻²)",
                         note="truth: the paper's linear law")]
    html = parameter_table_html(rows)
    assert "C_d (inertial fit, Eq. 6)" in html and "θ1 (χ = 0.25 cm⁻²)" in html
    assert "theta1_deg" not in html and "cd (inertial" not in html and "^{" not in html
    assert "2.76 ± 0.17" in html and "[2.47, 3.05]" in html
    assert "23.34 ± 0.06" in html and "± 1<" in html
    assert "the paper&#x27;s linear law" in html  # the note, HTML-escaped


@pytest.mark.skipif(not PAPER_TEXT.exists(), reason="paper text not available")
def test_quoted_errors_are_the_papers():
    """β = 1.5 ± 0.1 and C_d = 3 ± 1 as the paper's text states them (independent source)."""
    from pillarflow import published
    text = PAPER_TEXT.read_text(errors="replace")
    flat = re.sub(r"\s+", " ", text)
    assert re.search(r"1\.5\s*\\pm\s*0\.1", flat)
    assert re.search(r"3\s*\\pm\s*1\b", flat)
    assert (published.BETA.value, published.BETA.error) == (1.5, 0.1)
    assert (published.CD.value, published.CD.error) == (3.0, 1.0)


def _run(seed: int):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rec, _ = synthetic_record(seed=seed, q_kg_s=0.2, plateau_s=15, tail_s=4,
                                  metadata={"theta_deg": 29.0 + seed, "chi_per_cm2": 0.51,
                                            "gate_mm": 5.5, "run_id": f"g{seed}"})
        return analyse_run(rec)


def test_fig3a_draws_window_and_fit_only_for_steady_runs():
    good = _run(0)
    assert good.steady and np.isfinite(good.t_start_s)
    bad = dataclasses.replace(_run(1), steady=False)  # a window, but not steady
    fig = plot_runs([good, bad])
    ax = fig.axes[0]
    fits = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert len(fits) == 1  # the steady run's ⟨Q⟩ line only
    bands = [ln for ln in ax.get_lines() if ln.get_linewidth() >= 5]
    assert len(bands) == 1
    assert not ax.patches  # no full-height shading that merges between runs
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("not steady" in t for t in labels)
    inset = ax.child_axes[0]
    # the label inside the inset, clear of its ticks (it overlapped them as a y label)
    assert inset.get_ylabel() == ""
    assert any("dM/dt" in t.get_text() for t in inset.texts)
    assert len(inset.collections) == 1  # one ⟨Q⟩ line in Q(t)


def test_fig2_inset_hides_no_data_point():
    # seed 4: the old fixed inset (0.42, 0.45, 0.3, 0.4) covered 5 of these points
    data = synthetic_stopping(seed=4)
    res = fit_hstop(data, n_boot=0)
    fig = plot_hstop_fit(data, res)
    fig.canvas.draw()
    ax = fig.axes[0]
    inset = ax.child_axes[0]
    box = inset.get_window_extent()
    pts = ax.transData.transform(np.column_stack([data.theta_deg, data.hstop_over_d]))
    inside = ((pts[:, 0] >= box.x0) & (pts[:, 0] <= box.x1) & (pts[:, 1] >= box.y0)
              & (pts[:, 1] <= box.y1))
    assert not np.any(inside), data.theta_deg[inside]


def test_h10_panels_take_the_slope_series_only():
    series = {"a_r0": "slope", "a_r1": "slope", "b_r0": "thickness", "c_r0": "thickness",
              "c_r1": "slope"}
    rows = [{"run_ids": "a_r0;a_r1"}, {"run_ids": "b_r0"}, {"run_ids": "c_r0;c_r1"},
            {"run_ids": ""}]
    assert slope_series_mask(rows, series).tolist() == [True, False, True, False]


@pytest.mark.skipif(not PAPER_TEXT.exists(), reason="paper text not available")
def test_equation_numbers_cited_by_the_report_exist_in_the_paper():
    """The report's labels and captions cite the paper's equations by number: every number
    must be one of the paper's numbered equations (its text has 7; 'Eq. 8' was cited for
    the inertial fit, whose balance is Eq. 6). Independent source: the LaTeX text."""
    n_eq = PAPER_TEXT.read_text(errors="replace").count(r"\begin{equation")
    src = Path(__file__).resolve().parents[2] / "src" / "pillarflow"
    cited = {}
    for path in [*(src / "reproduce").glob("*.py"), *(src / "fitting").glob("*.py")]:
        for m in re.finditer(r"\bEqs?\.\s*(\d+)", path.read_text()):
            cited.setdefault(int(m.group(1)), []).append(path.name)
    assert n_eq == 7
    bad = {k: v for k, v in cited.items() if not 1 <= k <= n_eq}
    assert not bad, bad


def test_theta1_note_states_the_law_that_gives_the_truth():
    """The truth of θ1(χ = 0.25) is tan 22.2° + 10.2 χDd (23.32°), not the paper's fitted
    line 0.404 + 10.2 χDd (23.12°): the note must name the law it evaluates. Independent
    route: both lines evaluated here by hand (χDd = 2500 m⁻² · 2 mm · 0.45 mm)."""
    import math

    from pillarflow.reproduce.table import theta1_note
    x = 2500 * 2e-3 * 450e-6
    truth = math.degrees(math.atan(math.tan(math.radians(22.2)) + 10.2 * x))
    paper_line = math.degrees(math.atan(0.404 + 10.2 * x))
    assert abs(truth - paper_line) > 0.15  # so "the paper's linear law gives 23.32°" was false
    note = theta1_note(22.4, truth, 22.2, 10.2)
    m = re.search(r"tan θ1 = tan ([\d.]+)° \+ ([\d.]+) χDd .* gives ([\d.]+)°", note)
    assert m, note
    t0, a, stated = (float(g) for g in m.groups())
    assert math.degrees(math.atan(math.tan(math.radians(t0)) + a * x)) == pytest.approx(
        stated, abs=0.006)
    assert stated == pytest.approx(truth, abs=0.006)
    assert f"{22.4 - truth:+.2f}°" in note
    assert theta1_note(22.2, 22.2, 22.2, 10.2) == ""


def test_published_value_written_with_the_papers_digits():
    """The paper gives θ1(χ = 0.51) = 25.0°; the table must not print it as '25'."""
    row = ParameterRow("theta1_deg (chi = 0.51 cm^-2)", "°", 25.0, 24.5, 0.05, 24.46,
                       label="θ1 (χ = 0.51 cm⁻²)", published_text="25.0")
    html = parameter_table_html([row])
    assert "<td>25.0</td>" in html and "<td>25</td>" not in html


def _axis_labels(fig):
    out = []
    for ax in fig.axes:
        out += [ax.get_xlabel(), ax.get_ylabel()]
    return [t for t in out if t]


def test_fig6_keys_dashed_and_solid_lines_and_units_in_parentheses():
    """Fig. 6 draws two fits per density (dashed C_d = 0, solid inertial): a key must say
    which is which, and θ is written θ (°) as in every other figure (issue 21)."""
    from pillarflow.fitting import fit_flow, synthetic_flow
    from pillarflow.params import PAPER
    from pillarflow.viz.fit_plots import plot_flow_fit

    data = synthetic_flow(seed=1, chi_per_cm2=(0.0, 0.51), rel_noise=0.02)
    inertial = fit_flow(data, free=("beta", "cd"), n_boot=0)
    nonin = fit_flow(data, free=("beta",), params=PAPER.replace(cd=0.0), n_boot=0)
    fig = plot_flow_fit(data, inertial=inertial, noninertial=nonin)
    ax_a, ax_b = fig.axes[:2]
    for ax in (ax_a, ax_b):
        leg = ax.get_legend()
        assert leg is not None
        items = {t.get_text(): h for t, h in zip(leg.get_texts(), leg.legend_handles,
                                                 strict=True)}
        assert items["$C_d$ = 0 fit (Eq. 7)"].get_linestyle() == "--"
        assert items["inertial fit (Eq. 6)"].get_linestyle() == "-"
    assert ax_b.get_xlabel() == "θ (°)"
    data_s = synthetic_stopping(seed=4)
    figs = [fig, plot_hstop_fit(data_s, fit_hstop(data_s, n_boot=0)), plot_runs([_run(0)])]
    for f in figs:
        for lab in _axis_labels(f) + [a.get_xlabel() for ax in f.axes for a in ax.child_axes]:
            assert "[" not in lab, lab            # one convention: unit in parentheses
