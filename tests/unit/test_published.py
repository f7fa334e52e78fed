"""The paper's values in :mod:`pillarflow.published` against the paper's own text.

The LaTeX source of arXiv:2303.01617 lives outside the repository (``../shared/paper/``,
or the file named by ``PILLARFLOW_PAPER``); the text checks skip cleanly where it is absent.
The independent routes (a least-squares line through the four published θ1, ρ = φ ρ_g,
χ = 1/Δ², Fr_c = (β/C_d)^½, χ_c = 0.02/(hD)) need no file and always run. A last group
checks that every other place reads its numbers from :mod:`pillarflow.published`.
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

import numpy as np
import pytest

from pillarflow import published as pub

PAPER_FILE = Path(os.environ.get(
    "PILLARFLOW_PAPER",
    Path(__file__).resolve().parents[2].parent / "shared" / "paper" / "000_04f43ac4229ad42c.txt"))

NUM = r"([0-9]+(?:\.[0-9]+)?)"
# key -> (regex locating the number(s) in the LaTeX source, scale from the paper's unit to the
# value's unit); a regex with two groups captures "value \pm error"
PATTERNS: dict[str, tuple[str, float]] = {
    "grain_diameter_m": (rf"d={NUM}\$?~\$\\mu\$m", 1e-6),
    "rho_grain_kg_m3": (rf"\\rho_g = {NUM}\$?~kg", 1.0),
    "phi": (rf"\\phi = {NUM} \\pm {NUM}", 1.0),
    "rho_bulk_kg_m3": (rf"\\rho =\\phi\\, \\rho_g = {NUM}\$?~kg", 1.0),
    "pillar_diameter_m": (rf"D={NUM}\$?~mm", 1e-3),
    "width_m": (rf"W={NUM}\$?~cm", 1e-2),
    "length_m": (rf"L={NUM}\$?~cm", 1e-2),
    "h_accuracy_m": (rf"accuracy of \${NUM}\$~mm", 1e-3),
    "theta2_deg": (rf"\\theta_2 = {NUM}\^\\circ", 1.0),
    "lambda": (rf"\\lambda=\s*{NUM}", 1.0),
    "tan_theta1_0": (rf"\\tan\\theta_1 = {NUM}\+[0-9.]+\\,\\chi Dd", 1.0),
    "alpha": (rf"\\tan\\theta_1 = [0-9.]+\+{NUM}\\,\\chi Dd", 1.0),
    "b": (rf"slope of {NUM} proposed by Pouliquen", 1.0),
    "i0": (rf"found for \$I_0={NUM}\$", 1.0),
    "beta": (rf"\\beta={NUM} \\pm {NUM}", 1.0),
    "cd": (rf"C_d={NUM} \\pm {NUM}\$, and are presented", 1.0),
    "Fr_c": (rf"\\mathrm{{Fr}}_c = \(\\beta/C_d\)\^{{1/2}} \\simeq {NUM}", 1.0),
    "chi_c_per_cm2": (rf"\\chi_c = {NUM}\$?~cm", 1.0),
    "chi_c_m2": (rf"should be \${NUM}\$~m", 1.0),
    "forest_term": (rf"\\chi_c \\simeq {NUM}/hD", 1.0),
}
THETA1 = (rf"\\theta_1 = {NUM}\^\\circ,\\, {NUM}\^\\circ,\\, {NUM}\^\\circ\$, and "
          rf"\${NUM}\^\\circ")


@pytest.fixture(scope="module")
def paper() -> str:
    if not PAPER_FILE.is_file():
        pytest.skip(f"the paper's text is not here ({PAPER_FILE})")
    return PAPER_FILE.read_text(encoding="utf-8")


def _stated(paper: str, key: str) -> list[tuple[float, float | None]]:
    regex, scale = PATTERNS[key]
    out = []
    for m in re.finditer(regex, paper):
        groups = [float(g) * scale for g in m.groups()]
        out.append((groups[0], groups[1] if len(groups) > 1 else None))
    return out


def test_every_published_value_has_a_pattern():
    keys = {v.key for v in pub.ALL_VALUES if v.key != "theta1_deg"}
    assert keys <= set(PATTERNS), keys - set(PATTERNS)


@pytest.mark.parametrize("value", [v for v in pub.ALL_VALUES if v.key != "theta1_deg"],
                         ids=lambda v: v.key)
def test_value_and_error_as_the_paper_states_them(paper, value):
    stated = _stated(paper, value.key)
    assert stated, f"{value.key}: not found in the paper's text"
    matches = [(v, e) for v, e in stated if math.isclose(v, value.value, rel_tol=1e-12)]
    assert matches, (value.key, value.value, stated)
    if value.error is not None:
        assert any(e is not None and math.isclose(e, value.error, rel_tol=1e-12)
                   for _, e in matches), (value.key, value.error, stated)
    else:
        assert all(e is None for _, e in matches), (value.key, "the paper quotes an error")


def test_theta1_per_density_as_the_fig2_caption_states(paper):
    m = re.search(THETA1, paper)
    assert m is not None
    stated = [float(g) for g in m.groups()]
    assert stated == [pub.THETA1_DEG[c].value for c in (0.0, 0.25, 0.51, 1.0)]
    # the same four values in the text of Sec. II.B
    assert re.search(rf"\\theta_1 = {pub.THETA1_DEG[0.0].value}\^\\circ", paper)


def test_paper_states_alpha_as_about_ten(paper):
    m = re.search(rf"\\alpha \\simeq {NUM}", paper)
    assert m is not None and round(pub.ALPHA.value) == float(m.group(1))


# ------------------------------------------------------------ independent routes (no file)


def test_inset_line_from_the_four_theta1_by_least_squares():
    # Fig. 2 inset: tan θ1 = tan θ1(0) + α χ D d; an OLS line through the four published θ1
    # must give the caption's 0.404 and 10.2 to the digits the caption prints
    chi = np.array(sorted(pub.THETA1_DEG)) * 1e4
    tan1 = np.tan(np.radians([pub.THETA1_DEG[c].value for c in sorted(pub.THETA1_DEG)]))
    x = chi * pub.PILLAR_DIAMETER_M.value * pub.GRAIN_DIAMETER_M.value
    slope, icpt = np.polyfit(x, tan1, 1)
    assert round(icpt, 3) == pub.TAN_THETA1_0.value
    assert abs(slope - pub.ALPHA.value) <= 0.05
    # and the text's "α ≃ 10"
    assert round(slope) == 10


def test_bulk_density_is_phi_rho_g_rounded():
    assert round(pub.PHI.value * pub.RHO_GRAIN_KG_M3.value, -1) == pub.RHO_BULK_KG_M3.value


def test_densities_are_one_over_spacing_squared():
    chi = [1 / s**2 / 1e4 for s in pub.SPACINGS_M]
    assert [round(c, 2) for c in chi] == list(pub.DENSITIES_PER_CM2[1:])


def test_critical_froude_and_critical_densities():
    fr_c = math.sqrt(pub.BETA.value / pub.CD.value)
    assert round(fr_c, 1) == pub.FROUDE_CRITICAL.value
    # Sec. IV: χ_c ≃ 0.02/(hD): h = 5 mm, D = 2 mm (lab); h = 1 m, D = 0.2 m (forest)
    term = pub.CHI_C_FOREST_TERM.value
    assert round(term / (5e-3 * pub.PILLAR_DIAMETER_M.value) / 1e4, 2) == \
        pub.CHI_C_LAB_PER_CM2.value
    assert round(term / (1.0 * 0.2), 2) == pub.CHI_C_FOREST_M2.value
    # 0.02: β χ_c h D is one fifth of tan θ − tan θ1 ≈ tan θ2 − tan θ ≈ 0.17 at
    # θ = (θ1 + θ2)/2 (the mean of the two gaps), with β = 1.5
    t1, t2 = (math.radians(pub.THETA1_DEG[0.0].value), math.radians(pub.THETA2_DEG.value))
    mid = (t1 + t2) / 2
    gap = 0.5 * ((math.tan(mid) - math.tan(t1)) + (math.tan(t2) - math.tan(mid)))
    assert round(gap, 2) == 0.17
    assert round(gap / 5 / pub.BETA.value, 2) == term


# ------------------------------------------------------------------------- one source


def test_paper_preset_reads_the_published_module():
    from pillarflow.params import PAPER

    flat = PAPER.to_dict()
    for v in pub.MODEL_VALUES:
        assert flat[v.key] == pytest.approx(v.value, rel=1e-12), v.key


def test_reproduce_published_column_reads_the_published_module():
    from pillarflow.reproduce import run

    assert run.PUBLISHED == pub.reproduce_table()


def test_help_texts_quote_the_published_values():
    from pillarflow.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    helps = {a.dest: a.help for a in sub.choices["predict"]._actions}
    assert pub.BETA.text() in helps["beta"] and pub.CD.text() in helps["cd"]


def test_protocol_as_the_paper_states_it(paper):
    # Sec. II.A: the thickness series and the slope series
    m = re.search(rf"set of {NUM} experiments where the slope is constant \$\\theta = {NUM}"
                  rf"\^\\circ\$ and where the mean layer thickness is varied between {NUM} "
                  rf"and {NUM} times", paper)
    assert m is not None
    assert int(m.group(1)) == pub.THICKNESS_SERIES_N
    assert float(m.group(2)) == pub.THICKNESS_SERIES_THETA_DEG
    assert (float(m.group(3)), float(m.group(4))) == pub.THICKNESS_SERIES_H_OVER_D
    m = re.search(rf"realize {NUM} experiments where the inclination is varied between "
                  rf"\${NUM}\^\\circ\$ and \${NUM}\^\\circ\$ by steps of \${NUM}\^\\circ\$",
                  paper)
    assert m is not None and int(m.group(1)) == pub.SLOPE_SERIES_N
    assert tuple(float(g) for g in m.groups()[1:]) == pub.SLOPE_SERIES_THETA_DEG
    assert re.search(r"around ten grain diameters", paper) and pub.SLOPE_SERIES_H_OVER_D == 10
    assert re.search(r"at least three times", paper) and pub.MIN_REPEATS == 3
    # Fig. 3a caption
    m = re.search(rf"\(\$H={NUM}\$~mm\), a pillar density \(\$\\chi={NUM}\$~cm", paper)
    assert m is not None
    assert (float(m.group(1)), float(m.group(2))) == (pub.FIG3A_GATE_MM, pub.FIG3A_CHI_PER_CM2)
    m = re.search(rf"nine different slope angles from \${NUM}\^\\circ\$ to \${NUM}\^\\circ\$ by "
                  rf"steps of \${NUM}\^\\circ\$", paper)
    assert m is not None and tuple(float(g) for g in m.groups()) == pub.FIG3A_THETA_DEG
    lo, hi, step = pub.FIG3A_THETA_DEG
    assert round((hi - lo) / step) + 1 == 9


#: modules not yet reading their defaults from pillarflow.published (their owners are told);
#: this list may only shrink
NOT_YET_MIGRATED = {"commands/design_map.py",
                    "terrain/design_map.py"}


def test_no_paper_number_typed_again_in_code():
    """Distinctive published numbers appear as code literals only in published.py."""
    import ast

    pkg = Path(pub.__file__).resolve().parent
    # numbers that, typed in code, can only be the paper's (0.35, 1.5, 3.0, 25.0 ... are not)
    distinctive = {22.2, 22.4, 26.2, 36.6, 1.55, 10.2, 0.404, 2520.0, 450e-6, 0.14, 1510.0}
    assert distinctive <= {v.value for v in pub.ALL_VALUES}
    bad = []
    for path in sorted(pkg.rglob("*.py")):
        rel = path.relative_to(pkg).as_posix()
        if rel == "published.py" or rel in NOT_YET_MIGRATED:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        hits = {n.value for n in ast.walk(tree)
                if isinstance(n, ast.Constant) and isinstance(n.value, float)
                and n.value in distinctive}
        if hits:
            bad.append(f"{rel}: {sorted(hits)}")
    assert not bad, bad
