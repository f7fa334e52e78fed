"""``--friction NAME`` and one flag per friction-law parameter, generated from the registry.

Every parameter of every registered law (:mod:`pillarflow.laws`) becomes a float flag named
after it, with its unit (``--xi-m-s2``, ``--delta-deg``); a parameter that is also a model
parameter already on the parser (``--theta1-deg``, ``--lambda``) is not added again: the
model parameter's value is then the law's default. Flags shared by several laws (``--mu``)
appear once. A law flag given for a law that does not have it is an error.
"""

from __future__ import annotations

import argparse

from ..errors import ParameterError
from ..laws import get_law, law_names
from ._common import cli_float

_DEST = "law_param_"


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def add_friction_flags(parser: argparse.ArgumentParser, *, default: str = "mu_i") -> None:
    """Add ``--friction`` (choices: the registered laws) and the laws' parameter flags."""
    names = law_names()
    parser.add_argument("--friction", default=default, metavar="NAME",
                        help=f"basal friction law: {', '.join(names)} (default {default}); "
                        "its parameters are the flags of 'friction-law parameters'")
    existing = set(parser._option_string_actions)
    owners: dict[str, list[str]] = {}
    first = {}
    for law in names:
        for p in get_law(law).PARAMS:
            if _flag(p.name) in existing:
                continue
            owners.setdefault(p.name, []).append(law)
            first.setdefault(p.name, p)
    group = parser.add_argument_group(
        "friction-law parameters (for --friction; default: the law's, from the model)")
    for pname, laws in owners.items():
        group.add_argument(_flag(pname), dest=_DEST + pname, type=cli_float, default=None,
                           metavar="X", help=f"[{', '.join(laws)}] {first[pname].describe()}")


def friction_from(args: argparse.Namespace) -> tuple[str, dict[str, float]]:
    """The law name and the law-parameter values given on the command line.

    Raises ParameterError for an unknown law, or for a law flag the chosen law lacks.
    """
    cls = get_law(args.friction)
    own = set(cls.param_names())
    values: dict[str, float] = {}
    for key, value in vars(args).items():
        if not key.startswith(_DEST) or value is None:
            continue
        pname = key[len(_DEST):]
        if pname not in own:
            raise ParameterError(
                f"{_flag(pname)} = {value!r} is not a parameter of --friction {cls.name}; "
                f"its parameters: {', '.join(_flag(n) for n in cls.param_names())}")
        values[pname] = value
    return cls.name, values
