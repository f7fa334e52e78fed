"""Parameters validate on construction; bad input gives one clear error."""

from __future__ import annotations

import dataclasses
import math

import pytest

import pillarflow as pf
from pillarflow.params import PAPER, Forest, Grains, MuI


def test_paper_preset_values():
    assert PAPER.grains.rho_bulk_kg_m3 == pytest.approx(1512.0)
    assert PAPER.friction.theta1_deg == pytest.approx(22.2)
    assert PAPER.friction.theta2_deg == pytest.approx(36.6)
    assert PAPER.drag.critical_froude == pytest.approx(math.sqrt(0.5))
    f = Forest.from_per_cm2(0.25)
    assert f.spacing_m == pytest.approx(0.02)
    assert f.solid_fraction == pytest.approx(math.pi / 4 * 0.01)


def test_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        PAPER.drag.beta = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        (dict(theta_deg=0.0, h_over_d=5), "theta_deg"),
        (dict(theta_deg=90.0, h_over_d=5), "theta_deg"),
        (dict(theta_deg=30.0, h_over_d=0.0), "h_over_d"),
        (dict(theta_deg=30.0, h_over_d=-2.0), "h_over_d"),
        (dict(theta_deg=30.0, h_over_d=5, chi_per_cm2=-0.1), "chi_per_cm2"),
        (dict(theta_deg=30.0, h_over_d=5, chi_per_cm2=25.0), "chi_per_cm2"),
        (dict(theta_deg=float("nan"), h_over_d=5), "theta_deg"),
        (dict(theta_deg=30.0, h_over_d=float("inf")), "h_over_d"),
        (dict(theta_deg=30.0, h_over_d=5, theta1_deg=40.0), "theta1_deg"),
        (dict(theta_deg=30.0, h_over_d=5, beta=-1.0), "beta"),
        (dict(theta_deg=30.0, h_over_d=5, phi=1.2), "phi"),
        (dict(theta_deg=30.0, h_over_d=5, i0=0.0), "i0"),
        (dict(theta_deg=30.0, h_over_d=5, bogus=1.0), "bogus"),
        (dict(theta_deg="abc", h_over_d=5), "theta_deg"),
    ],
)
def test_bad_input_names_the_parameter(kwargs, name):
    with pytest.raises(pf.ParameterError) as info:
        pf.predict(**kwargs)
    msg = str(info.value)
    assert name in msg
    assert "\n" not in msg


def test_overlap_message_gives_the_range():
    with pytest.raises(pf.ParameterError, match=r"chi_per_cm2 < 25"):
        pf.predict(30.0, 5.0, 30.0)


def test_constructor_validation():
    with pytest.raises(pf.ParameterError, match="phi"):
        Grains(phi=0.0)
    with pytest.raises(pf.ParameterError, match="theta1_deg"):
        MuI.from_degrees(theta1_deg=30, theta2_deg=20, i0=0.3)
    with pytest.raises(pf.ParameterError, match="chi_m2"):
        Forest(chi_m2=1e6, pillar_diameter_m=2e-3)


def test_replace_and_to_dict_round_trip():
    p = PAPER.replace(beta=2.0, theta1_deg=21.0, cd=0.0)
    assert p.drag.beta == 2.0 and p.drag.cd == 0.0
    assert p.friction.theta1_deg == pytest.approx(21.0)
    q = PAPER.replace(**p.to_dict())
    assert q == p


def test_prediction_access_and_shapes():
    import numpy as np

    p = pf.predict([25.0, 30.0], 10.0, 0.51)  # 25°: arrested (βχhD > tan θ − tan θ1)
    assert p["Q_tilde"].shape == (2,)
    assert list(p.state) == ["arrested", "steady"]
    d = p.to_dict()
    assert set(d) >= {"Q_tilde", "U_m_s", "Fr", "I_b", "state"}
    s = pf.predict(30.0, 10.0, 0.51)
    assert isinstance(s.state, str) and isinstance(float(s.Q_tilde), float)
    assert np.ndim(s.Q_tilde) == 0


# ---------------------------------------------------------------- shared input/output helpers

def test_strict_float_refuses_what_float_accepts():
    from pillarflow._validate import strict_float

    assert strict_float(" 29.5 ") == 29.5 and strict_float("-1e-3") == -1e-3
    assert strict_float(".5") == 0.5 and strict_float("3") == 3.0
    for text in ("29_5", "nan", "inf", "-Infinity", "1e400", "0x1d", "", "1,5", "٣"):
        float_ok = True
        try:
            float(text)
        except ValueError:
            float_ok = False
        with pytest.raises(ValueError):
            strict_float(text)
        if text == "29_5":
            assert float_ok and float(text) == 295.0  # the trap the strict parser avoids


def test_one_enum_parser_one_message_style():
    import enum

    from pillarflow._enums import parse_enum
    from pillarflow.errors import ParameterTypeError
    from pillarflow.fitting.flow import Residuals
    from pillarflow.transient.boundaries import BC
    from pillarflow.transient.solver import Backend, Limiter

    class Color(enum.Enum):
        RED = "red"
        DARK_BLUE = "dark_blue"

    assert parse_enum(Color, " Dark_Blue ", "color") is Color.DARK_BLUE
    assert parse_enum(Color, Color.RED, "color") is Color.RED
    with pytest.raises(pf.ParameterError, match=r"^color = 'green' is not valid; valid "
                                                r"choices: red, dark_blue$"):
        parse_enum(Color, "green", "color")
    with pytest.raises(ParameterTypeError):
        parse_enum(Color, 1, "color")
    for cls, good, name in ((BC, "wall", "boundary"), (Limiter, "MC", "limiter"),
                            (Backend, "numpy", "backend"), (Residuals, "LOG", "residuals")):
        assert cls.parse(good) is cls.parse(cls.parse(good))
        with pytest.raises(pf.ParameterError, match=rf"^{name} = 'bogus' is not valid; valid "
                                                    "choices: "):
            cls.parse("bogus")


def test_one_json_encoder():
    import json
    from pathlib import Path

    import numpy as np

    from pillarflow._jsonio import dumps, to_plain

    doc = {"a": np.float64(1.5), "b": np.array([1.0, np.nan, np.inf]), "c": np.int64(3),
           "d": Path("x/y"), "e": np.bool_(True), "f": (np.str_("s"), None), 1: [np.nan]}
    out = json.loads(dumps(doc))
    assert out == {"a": 1.5, "b": [1.0, None, None], "c": 3, "d": "x/y", "e": True,
                   "f": ["s", None], "1": [None]}
    kept = to_plain({"x": np.float64("nan")}, finite=False)
    assert isinstance(kept["x"], float) and kept["x"] != kept["x"]
    assert pf.predict(30.0, 10.0).to_dict()["Q_tilde"] == pytest.approx(
        float(pf.predict(30.0, 10.0).Q_tilde))


def test_one_output_check(tmp_path):
    from pillarflow._fs import check_outputs, figure_path
    from pillarflow.errors import OutputError

    (tmp_path / "a.csv").write_text("user")
    assert figure_path(tmp_path / "fig") == tmp_path / "fig.png"
    assert figure_path(tmp_path / "fig.SVG") == tmp_path / "fig.SVG"
    with pytest.raises(pf.ParameterError, match="figure format"):
        figure_path(tmp_path / "fig.v2")
    with pytest.raises(OutputError, match="--force"):
        check_outputs([("--out", tmp_path / "a.csv")], force=False)
    assert check_outputs([("--out", tmp_path / "a.csv"), ("--x", None)], force=True) == [
        tmp_path / "a.csv"]
    with pytest.raises(OutputError, match="same file as --out"):
        check_outputs([("--out", tmp_path / "b.csv"), ("--runs-out", tmp_path / "b.csv")],
                      force=False)
    with pytest.raises(OutputError, match="input"):
        check_outputs([("--out", tmp_path / "a.csv")], force=True, inputs=[tmp_path / "a.csv"])
    with pytest.raises(OutputError, match="does not exist"):
        check_outputs([("--out", tmp_path / "no" / "b.csv")], force=False)
    assert isinstance(OutputError("x"), OSError) and isinstance(OutputError("x"), ValueError)


def test_only_one_check_writable():
    from pillarflow import _fs
    from pillarflow.commands import _common
    from pillarflow.transient import output

    assert _common.check_writable is _fs.check_writable
    assert not hasattr(output, "check_writable") or output.check_writable is _fs.check_writable


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"pillar_diameter_m": 1e308}, "pillar_diameter_m"),
    ({"grain_diameter_m": 2.0}, "grain_diameter_m"),
    ({"rho_grain_kg_m3": 1e9}, "rho_grain_kg_m3"),
    ({"phi": 0.9}, "phi"),  # denser than the densest sphere packing
    ({"g_m_s2": 1e4}, "g_m_s2"),
    ({"width_m": 1e300}, "width_m"),
    ({"beta": 1e300}, "beta"),
])
def test_physical_ranges_shared_by_api_and_cli(kwargs, name, capsys):
    from pillarflow.cli import main

    with pytest.raises(pf.ParameterError, match=name):
        pf.predict(29.5, 10.0, **kwargs)
    flag, value = next(iter(kwargs.items()))
    status = main(["predict", "--theta-deg", "29.5", "--h-over-d", "10",
                   f"--{flag.replace('_', '-')}", repr(value)])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1 and name in err[0]


def test_seed_and_counts():
    from pillarflow._validate import check_int, check_seed
    from pillarflow.errors import ParameterTypeError

    assert check_seed("seed", 0) == 0 and check_seed("seed", None) is None
    with pytest.raises(pf.ParameterError, match="seed = -1"):
        check_seed("seed", -1)
    with pytest.raises(ParameterTypeError):
        check_int("n", True)
    with pytest.raises(ParameterTypeError):
        check_int("n", 2.0)
