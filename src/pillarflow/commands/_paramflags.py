"""CLI flags generated from the model's parameter objects.

One ``--name`` float flag per flat key of :data:`pillarflow.params.OVERRIDE_KEYS` (the keys of
:meth:`~pillarflow.params.ModelParams.to_dict`), so a parameter added to the objects is a
flag of every command that takes model parameters, with no list to keep in step. Its help
text is the field's description in the class docstring (numpydoc ``Parameters`` section),
its unit from the key, and the paper's value with its quoted error from
:mod:`pillarflow.published` (or the field's default where the paper gives none).
"""

from __future__ import annotations

import argparse
import inspect
import math
import re
from functools import cache

from .. import published
from ..params import _OVERRIDES, OVERRIDE_KEYS, ModelParams

_RST = (
    (re.compile(r":[a-z]+:`~?(?:[\w.]+\.)?([^`<]+?)`"), r"\1"),  # :class:`~a.B` -> B
    (re.compile(r"``([^`]+)``"), r"\1"),
    (re.compile(r"`([^`]+)`"), r"\1"),
)


def plain_text(text: str) -> str:
    """``text`` without reStructuredText roles and literals (for ``--help``)."""
    for pattern, repl in _RST:
        text = pattern.sub(repl, text)
    return " ".join(text.split())


def _doc_entries(cls: type) -> dict[str, str]:
    """Field name -> description, from the numpydoc ``Parameters`` section of ``cls``."""
    doc = inspect.getdoc(cls) or ""
    lines = doc.splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() == "Parameters") + 2
    except StopIteration:
        return {}
    out: dict[str, str] = {}
    names: list[str] = []
    text: list[str] = []
    for line in [*lines[start:], ""]:
        if line and not line.startswith(" "):
            for n in names:
                out[n] = " ".join(text)
            if " : " not in line:
                break
            names = [n.strip() for n in line.split(" : ")[0].split(",")]
            text = []
        elif line.strip():
            text.append(line.strip())
    for n in names:
        out.setdefault(n, " ".join(text))
    return out


def _description(key: str) -> str:
    part, attr, _ = _OVERRIDES[key]
    cls = type(getattr(ModelParams(), part))
    raw = _doc_entries(cls).get(attr, key)
    # first sentence, without the 'Paper: ...' note (the value comes from published)
    raw = re.split(r"\.\s+(?=Paper|Default)|\.$", raw)[0]
    raw = re.split(r"\s*Paper:", raw)[0].rstrip(" .")
    if key.endswith("_deg"):
        raw = raw.replace("[rad]", "[deg]").replace("π/2", "90")
    return plain_text(raw)


@cache
def flag_help(key: str) -> str:
    """The ``--help`` text of the model-parameter flag ``key``."""
    text = _description(key)
    paper = published.help_text(key)
    if paper:
        return f"{text} {paper}"
    default = ModelParams().to_dict()[key]
    return f"{text} (default {default:g})" if math.isfinite(default) else text


def flag_name(key: str) -> str:
    """``'--theta1-deg'`` for ``'theta1_deg'``."""
    return "--" + key.replace("_", "-")


def add_param_flags(parser: argparse.ArgumentParser, *,
                    title: str = "model parameters (default: the paper's lab)",
                    skip: tuple[str, ...] = ()) -> None:
    """Add one float flag per model parameter (:data:`~pillarflow.params.OVERRIDE_KEYS`)."""
    group = parser.add_argument_group(title)
    for key in OVERRIDE_KEYS:
        if key in skip:
            continue
        group.add_argument(flag_name(key), dest=key, type=float, default=None,
                           metavar="X", help=flag_help(key))


def param_overrides(args: argparse.Namespace) -> dict[str, float]:
    """The model-parameter flags that were given, as overrides for ``ModelParams.replace``."""
    out: dict[str, float] = {}
    for key in OVERRIDE_KEYS:
        value = getattr(args, key, None)
        if value is not None:
            out[key] = value
    return out

