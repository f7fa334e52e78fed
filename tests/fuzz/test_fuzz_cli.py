"""Fuzzing the command line: generated and listed hostile inputs, run in-process.

Every case must end with exit 0 (and strict JSON under ``--json``) or exit 2 with one
``pillarflow <cmd>: error: ...`` line — never a traceback, an internal error, a hang, or a
RuntimeWarning before the error (see ``_harness.py``). The cases of issue 16 are listed
with the part of the message that names the cause; the rest are drawn by hypothesis.
"""

from __future__ import annotations

import string

import pytest
from _harness import check_outcome, run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

FUZZ = settings(max_examples=50, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

# text a careless or hostile user types where a number is expected
NASTY_NUMBERS = ["29_5", "nan", "NaN", "inf", "-inf", "1e400", "-1e400", "1e308", "-1e308",
                 "", " ", "0x1d", "1,5", "29.5.1", "½", "٣", "1e", ".", "-", "+", "0", "-0",
                 "1e-320", "5e-324", "29.5deg", "\x00", "١٢", "1_000"]
numbers = st.one_of(
    st.sampled_from(NASTY_NUMBERS),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-10**30, max_value=10**30).map(str),
    st.text(alphabet=string.printable, max_size=8),
)


@pytest.mark.parametrize(("argv", "needle"), [
    (["predict", "--theta-deg", "29_5", "--h-over-d", "10"], "--theta-deg"),
    (["predict", "--theta-deg", "nan", "--h-over-d", "10"], "--theta-deg"),
    (["predict", "--theta-deg", "29.5", "--h-over-d", "1:10:10000000"], "10000000"),
    (["predict", "--theta-deg", "20:40:2000", "--h-over-d", "1:30:2000",
      "--chi-per-cm2", "0:1:2000"], "needs about"),
    (["predict", "--theta-deg", "29.5", "--h-over-d", "10", "--pillar-diameter-m", "1e308"],
     "pillar_diameter_m"),
    (["design", "--theta-deg", "29.5", "--h-m", "1e308", "--chi-per-cm2", "0.5"], "h_m"),
    (["design", "--theta-deg", "29.5", "--h-m", "0.01", "--chi-per-cm2", "0.5",
      "--pillar-diameter-m", "1e308"], "pillar_diameter_m"),
    (["simulate", "lab", "--theta-deg", "29.5", "--gate-mm", "1e308"], "gate_mm"),
    (["simulate", "lab", "--theta-deg", "29.5", "--discharge-coefficient", "1e308"],
     "discharge_coefficient"),
    (["simulate", "lab", "--theta-deg", "29.5", "--inflow-thickness-mm", "5",
      "--inflow-velocity-m-s", "1e308"], "inflow_velocity_m_s"),
    (["simulate", "lab", "--theta-deg", "29.5", "--nx", "100000000"], "needs about"),
    (["simulate", "lab", "--theta-deg", "29.5", "--nx", "200000", "--t-end-s", "100"],
     "cell updates"),
    (["simulate", "lab", "--theta-deg", "29.5", "--sample-hz", "1e9"], "sample_hz"),
    (["simulate", "lab", "--theta-deg", "29.5", "--t-end-s", "1e308"], "t_end_s"),
    (["simulate", "lab", "--theta-deg", "29.5", "--seed", "-1"], "--seed"),
    (["simulate", "lab", "--theta-deg", "29.5", "--forest-x-m", "0.3", "0.1"], "reversed"),
    (["simulate", "lab", "--theta-deg", "29.5", "--forest-x-m", "nan", "0.1"], "--forest-x-m"),
    (["simulate", "lab", "--theta-deg", "29.5", "--forest-x-m", "0", "inf"], "--forest-x-m"),
    (["fit", "hstop", "stop.csv", "--n-boot", "200000000"], "n_boot"),
    (["fit", "hstop", "stop.csv", "--seed", "-1"], "--seed"),
    (["fit", "flow", "flow.csv", "--residuals", "squared"], "residuals"),
    (["process", "r0.csv", "--theta-deg", "nan"], "--theta-deg"),
    (["process", "r0.csv", "r0.csv"], "same file"),
    (["reproduce", "--quick", "--n-boot", "5", "--out", "rep"], "n_boot"),
    (["reproduce", "--quick", "--seed", "-1", "--out", "rep"], "--seed"),
    (["dem", "calibrate", "--plan", "--speed", "0"], "speed"),
    (["predict", "--theta-deg"], "--theta-deg"),
    (["predict", "--no-such-flag", "1", "--theta-deg", "30", "--h-over-d", "5"], "no-such"),
    (["no-such-command"], "invalid choice"),
])
def test_listed_refusals_are_one_line_naming_the_cause(argv, needle, data_dir, monkeypatch):
    monkeypatch.chdir(data_dir)
    o = run_cli(argv)
    check_outcome(o, expect="refused")
    assert needle in o.err.strip().splitlines()[-1], o.err
    assert not (data_dir / "rep").exists()  # refused before any work or directory


@FUZZ
@given(theta=numbers, hd=numbers, chi=st.one_of(numbers, st.just("0.5")))
def test_predict_any_numbers(theta, hd, chi):
    check_outcome(run_cli(["predict", "--theta-deg", theta, "--h-over-d", hd,
                           "--chi-per-cm2", chi, "--json"]))


@FUZZ
@given(theta=numbers, h=numbers, which=st.sampled_from(["--target-ratio", "--chi-per-cm2"]),
       value=numbers, flag=st.sampled_from(["--beta", "--cd", "--phi", "--i0",
                                            "--pillar-diameter-m", "--grain-diameter-m"]),
       flag_value=numbers)
def test_design_any_numbers(theta, h, which, value, flag, flag_value):
    check_outcome(run_cli(["design", "--theta-deg", theta, "--h-m", h, which, value,
                           flag, flag_value, "--json"]))


@FUZZ
@given(flag=st.sampled_from(["--gate-mm", "--reservoir-kg", "--t-end-s", "--nx", "--ny",
                             "--sample-hz", "--discharge-coefficient", "--noise-kg",
                             "--spike-probability", "--seed", "--chi-per-cm2",
                             "--checkpoint-every-s", "--inflow-thickness-mm"]),
       value=numbers)
def test_simulate_bad_values_refused_before_running(flag, value):
    # a value that parses and passes the checks runs a 0.05 s, 8-cell chute: quick
    o = run_cli(["simulate", "lab", "--theta-deg", "29.5", "--nx", "8", "--t-end-s", "0.05",
                 flag, value, "--json"] if flag not in ("--nx", "--t-end-s") else
                ["simulate", "lab", "--theta-deg", "29.5", "--t-end-s" if flag == "--nx"
                 else "--nx", "0.05" if flag == "--nx" else "8", flag, value, "--json"],
                timeout_s=60)
    check_outcome(o)


COMMANDS = [["predict"], ["design"], ["process"], ["fit", "hstop"], ["fit", "flow"],
            ["fit", "scaling"], ["simulate", "lab"], ["reproduce"], ["dem", "calibrate"],
            ["dem", "run"], ["simulate", "terrain"], ["ensemble"]]
LONG_RUNS = ("reproduce", "simulate", "dem", "ensemble")  # parsed, never started here


@FUZZ
@given(cmd=st.sampled_from(COMMANDS),
       tokens=st.lists(st.one_of(st.sampled_from(["--json", "--force", "--out", "--plot",
                                                  "--seed", "--n-boot", "-h=1", "--=",
                                                  "--theta-deg", "-", "--"]), numbers),
                       max_size=5))
def test_token_soup_never_crashes(cmd, tokens, tmp_path_factory, monkeypatch):
    monkeypatch.chdir(tmp_path_factory.mktemp("soup"))
    argv = [*cmd, *tokens]
    if cmd[0] in LONG_RUNS:
        argv.append("--no-such-option-stops-real-runs")
    o = run_cli(argv, timeout_s=60)
    check_outcome(o)


def _numeric_options():
    """(sub-command path, option) of every numeric option of every sub-command."""
    import argparse

    from pillarflow.cli import build_parser
    from pillarflow.commands._common import cli_float, cli_int, cli_nonnegative_int

    found = []

    def walk(parser, path):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, [*path, name])
            elif action.option_strings and action.type in (cli_float, cli_int,
                                                             cli_nonnegative_int):
                n = action.nargs if isinstance(action.nargs, int) else 1
                found.append((tuple(path), action.option_strings[-1], n))
            elif action.option_strings:
                assert action.type not in (float, int), (path, action.option_strings)

    parser = build_parser()
    walk(parser, [])
    return parser, found


def test_every_numeric_option_of_every_command_is_strict():
    import contextlib
    import io

    parser, options = _numeric_options()
    assert len(options) > 50
    for path, option, n in options:
        for text in ("29_5", "nan", "1e400", "١٢"):
            err = io.StringIO()
            with contextlib.redirect_stderr(err), pytest.raises(SystemExit) as info:
                parser.parse_args([*path, option, *[text] * n])
            lines = err.getvalue().strip().splitlines()
            assert info.value.code == 2 and len(lines) == 1, (path, option, err.getvalue())
            assert option in lines[0] and text in lines[0], lines[0]
