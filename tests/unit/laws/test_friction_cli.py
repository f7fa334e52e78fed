"""--friction NAME and the law flags of predict and simulate lab; law spec strings."""

import json
import math

import pytest

from pillarflow import ParameterError
from pillarflow.cli import main
from pillarflow.laws import format_law_spec, get_law, law_names, parse_law_spec
from pillarflow.transient import FrictionName, make_friction


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_issue_example_gives_the_voellmy_speed(capsys):
    doc = _json(capsys, ["predict", "--friction", "voellmy", "--mu", "0.2", "--xi-m-s2", "1000",
                         "--theta-deg", "30", "--h-m", "1.0", "--chi-per-cm2", "0", "--json"])
    th = math.radians(30.0)
    # U = sqrt(xi h cos(theta) (tan(theta) - mu)) (Voellmy; no forest)
    assert doc["U_m_s"] == pytest.approx(math.sqrt(1000 * math.cos(th) * (math.tan(th) - 0.2)),
                                         rel=1e-14)
    assert doc["state"] == "steady" and doc["h_m"] == 1.0
    assert doc["friction"] == {"name": "voellmy", "mu": 0.2, "xi_m_s2": 1000.0}


def test_default_predict_is_unchanged_by_h_m(capsys):
    a = _json(capsys, ["predict", "--theta-deg", "29.5", "--h-over-d", "10", "--chi-per-cm2",
                       "0.51", "--json"])
    b = _json(capsys, ["predict", "--theta-deg", "29.5", "--h-m", "0.0045", "--chi-per-cm2",
                       "0.51", "--json"])
    assert a["U_m_s"] == pytest.approx(b["U_m_s"], rel=1e-14)
    assert a["friction"]["name"] == "mu_i"


@pytest.mark.parametrize("argv", [
    ["--h-m", "1", "--h-over-d", "3"],                      # both thicknesses
    [],                                                      # neither
    ["--h-m", "1", "--friction", "coulomb", "--xi-m-s2", "9"],  # not a coulomb parameter
    ["--h-m", "1", "--friction", "glue"],                    # not a law
    ["--h-m", "1", "--friction", "voellmy", "--xi-m-s2", "-5"],  # out of range
])
def test_bad_thickness_or_law_input_exits_2_with_one_line(capsys, argv):
    try:
        code = main(["predict", "--theta-deg", "30", *argv])
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]


def test_help_lists_every_law_and_its_flags(capsys):
    with pytest.raises(SystemExit):
        main(["predict", "--help"])
    out = capsys.readouterr().out
    for name in law_names():
        assert name in out
        for p in get_law(name).PARAMS:
            assert "--" + p.name.replace("_", "-") in out


def test_law_spec_round_trip_and_errors():
    spec = format_law_spec("voellmy", {"xi_m_s2": 500.0, "mu": 0.3})
    assert parse_law_spec(spec) == ("voellmy", {"mu": 0.3, "xi_m_s2": 500.0})
    assert make_friction(spec).values() == {"mu": 0.3, "xi_m_s2": 500.0}
    assert FrictionName.parse(spec).value == "voellmy"
    assert format_law_spec("mu_i", {}) == "mu_i"
    for bad in ("voellmy:mu", "voellmy:mu=x", "glue:mu=1"):
        with pytest.raises(ParameterError):
            parse_law_spec(bad)
    with pytest.raises(ParameterError, match="mu"):
        FrictionName.parse("voellmy:mu=-1")


def test_simulate_lab_builds_the_law_from_its_flags():
    from pillarflow.cli import build_parser
    from pillarflow.commands.simulate import config_from

    args = build_parser().parse_args(["simulate", "lab", "--theta-deg", "29.5", "--friction",
                                      "voellmy", "--mu", "0.45", "--xi-m-s2", "500"])
    cfg = config_from(args)
    assert make_friction(cfg.friction).values() == {"mu": 0.45, "xi_m_s2": 500.0}
