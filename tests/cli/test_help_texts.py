"""Every option of every sub-command has a help text, in plain text (no reStructuredText)."""

from __future__ import annotations

import argparse
import re

import pytest

from pillarflow.cli import build_parser

RST = re.compile(r":[a-z]+:`|``|\.\. [a-z]+::")


def _parsers(parser: argparse.ArgumentParser, path: str = "pillarflow"):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, f"{path} {name}")


PARSERS = list(_parsers(build_parser()))


@pytest.mark.parametrize(("path", "parser"), PARSERS, ids=[p for p, _ in PARSERS])
def test_every_option_has_plain_help(path, parser):
    assert parser.description and parser.description.strip(), f"{path}: no description"
    assert not RST.search(parser.description), f"{path}: RST in the description"
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
            continue
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:  # the one-line help of each sub-command
                assert choice.help and not RST.search(choice.help), f"{path} {choice.dest}"
            continue
        name = "/".join(action.option_strings) or action.dest
        text = action.help
        assert text and text != argparse.SUPPRESS and text.strip(), f"{path} {name}: no help"
        assert not RST.search(text), f"{path} {name}: RST markup in {text!r}"
    # and the rendered --help as a user sees it
    assert not RST.search(parser.format_help()), path


def test_every_command_is_walked():
    names = {p for p, _ in PARSERS}
    for cmd in ("predict", "design", "process", "fit hstop", "fit flow", "fit scaling",
                "simulate", "reproduce", "dem run", "dem calibrate"):
        assert f"pillarflow {cmd}" in names, cmd


@pytest.mark.parametrize("command", ["predict", "design", "process"])
def test_every_model_parameter_is_a_flag(command):
    from pillarflow.commands._paramflags import param_overrides
    from pillarflow.params import OVERRIDE_KEYS, PAPER

    parser = dict(PARSERS)[f"pillarflow {command}"]
    flags = {s for a in parser._actions for s in a.option_strings}
    for key in OVERRIDE_KEYS:
        assert "--" + key.replace("_", "-") in flags, (command, key)
    # each flag reaches the parameter objects: every key given, PAPER.replace takes them all
    argv = {"predict": ["--theta-deg", "30", "--h-over-d", "10"],
            "design": ["--theta-deg", "30", "--h-m", "1", "--target-ratio", "0.5"],
            "process": ["x.csv"]}[command]
    values = {k: v * 1.01 for k, v in PAPER.to_dict().items()}
    for key, value in values.items():
        argv += ["--" + key.replace("_", "-"), repr(value)]
    ns = parser.parse_args(argv)
    got = PAPER.replace(**param_overrides(ns)).to_dict()
    for key, value in values.items():
        assert got[key] == pytest.approx(value, rel=1e-12), key
