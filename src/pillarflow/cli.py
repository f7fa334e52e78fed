"""The ``pillarflow`` command: thin calls into the library.

Each sub-command lives in its own module of :mod:`pillarflow.commands` exposing
``register(subparsers)``; the module adds its parser and sets ``func`` (a callable taking
the parsed namespace and returning an exit status). Contract (DESIGN §4): ``--json``
prints one JSON document on stdout and nothing else there; logs and progress go to
stderr; exit status 0 on success, 2 on bad input with one clear line on stderr.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from .errors import PillarflowError

COMMAND_MODULES: tuple[str, ...] = (
    "reproduce",
    "predict",
    "design",
    "process",
    "fit",
    "simulate",
    "dem",
)
"""Sub-command modules under :mod:`pillarflow.commands`, in help order."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered sub-command."""
    parser = argparse.ArgumentParser(
        prog="pillarflow",
        description="Dry granular flows down rough inclines through forests of obstacles.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"pillarflow {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        module = importlib.import_module(f".commands.{name}", __package__)
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = args.func(args)
    except PillarflowError as exc:
        print(f"pillarflow {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pillarflow {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout went away (``pillarflow ... | head``): quiet exit, as Unix
        # tools do; stdout is pointed at devnull so the interpreter's final flush is silent
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
