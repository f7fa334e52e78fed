"""The ``pillarflow`` command: thin calls into the library.

Each sub-command lives in its own module of :mod:`pillarflow.commands` exposing
``register(subparsers)``; the module adds its parser and sets ``func`` (a callable taking
the parsed namespace and returning an exit status). Contract (DESIGN §4): ``--json``
prints one JSON document on stdout and nothing else there; logs and progress go to
stderr; exit status 0 on success, 2 on bad input with one clear line on stderr.

One line means one line: a usage error prints ``pillarflow <cmd>: error: ...`` without the
usage text (``--help`` shows it); every numeric option is read by a strict parser
(:func:`~pillarflow.commands._common.strict_float`: no ``29_5``, no NaN or infinity; seeds
and counts are integers ≥ 0); warnings raised by a run that then fails are dropped, those
of a run that succeeds are printed once each, on one line, after it.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import warnings
from collections.abc import Sequence
from typing import NoReturn

from .errors import PillarflowError

COMMAND_MODULES: tuple[str, ...] = (
    "reproduce",
    "predict",
    "design",
    "process",
    "fit",
    "simulate",
    "dem",
    "ensemble",
    "explore",
)
"""Sub-command modules under :mod:`pillarflow.commands`, in help order."""

EXIT_USAGE = 2
EXIT_INTERNAL = 70  # EX_SOFTWARE of sysexits.h


class OneLineParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line: ``<prog>: error: <message>``, exit 2."""

    def error(self, message: str) -> NoReturn:
        text = " ".join(message.split())
        self.exit(EXIT_USAGE, f"{self.prog}: error: {text} (see {self.prog} --help)\n")


def _strict_types(parser: argparse.ArgumentParser) -> None:
    """Replace ``type=float``/``type=int`` by the strict parsers, in every sub-parser."""
    from .commands._common import cli_float, cli_int, cli_nonnegative_int

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                _strict_types(sub)
            continue
        if action.type is float:
            action.type = cli_float
        elif action.type is int:
            action.type = cli_nonnegative_int if action.dest in NONNEGATIVE_INTS else cli_int


#: integer options that are counts or seeds (never negative)
NONNEGATIVE_INTS = frozenset({"seed", "n_boot", "jobs", "nx", "ny", "repeats", "nprocs",
                              "cells", "n_random_pillars", "n_draws", "steps", "procs"})


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser with every registered sub-command (``only``: that one alone).

    A sub-command's module imports what its parser needs; ``only`` spares a run of one
    command the imports of the others (xarray, SciPy's optimizers, ...: seconds on a
    loaded machine). :func:`main` passes it when the first argument names a command.
    """
    parser = OneLineParser(
        prog="pillarflow",
        description="Dry granular flows down rough inclines through forests of obstacles.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"pillarflow {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES if only not in COMMAND_MODULES else (only,):
        module = importlib.import_module(f".commands.{name}", __package__)
        module.register(sub)
    _strict_types(parser)
    return parser


def _innermost(parser: argparse.ArgumentParser,
               args: argparse.Namespace) -> argparse.ArgumentParser:
    """The sub-command's parser that ``args`` went through (for its name in errors)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            chosen = getattr(args, action.dest, None)
            if chosen in action.choices:
                return _innermost(action.choices[chosen], args)
    return parser


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


def _print_warnings(command: str, caught: list[warnings.WarningMessage]) -> None:
    seen: set[str] = set()
    for w in caught:
        who = f"pillarflow {command}" if command else "pillarflow"
        line = f"{who}: warning: {w.category.__name__}: {_one_line(w.message)}"
        if line not in seen:
            seen.add(line)
            print(line, file=sys.stderr)


def _run(args: argparse.Namespace) -> tuple[int, list[warnings.WarningMessage]]:
    import numpy as np

    # legacy printing: a NumPy scalar in a message reads -1.93, not np.float64(-1.93)
    with warnings.catch_warnings(record=True) as caught, np.printoptions(legacy="1.25"):
        warnings.simplefilter("default")
        status = args.func(args)
    return int(status or 0), list(caught)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    with warnings.catch_warnings(record=True) as early:  # import-time (numba cache)
        warnings.simplefilter("default")
        parser = build_parser(argv[0] if argv else None)
    _print_warnings("", early)
    if argv is not None and any("\0" in str(a) for a in argv):
        parser.error("an argument contains a NUL byte")
    args, extra = parser.parse_known_args(argv)  # usage errors: one line, SystemExit(2)
    if extra:
        _innermost(parser, args).error(f"unrecognized arguments: {' '.join(extra)}")
    name = str(args.command)
    if getattr(args, "fit_kind", None):
        name += f" {args.fit_kind}"
    elif getattr(args, "dem_command", None):
        name += f" {args.dem_command}"
    try:
        status, caught = _run(args)
    except PillarflowError as exc:
        print(f"pillarflow {name}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"pillarflow {name}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout went away (``pillarflow ... | head``): quiet exit, as Unix
        # tools do; stdout is pointed at devnull so the interpreter's final flush is silent
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except MemoryError:
        print(f"pillarflow {name}: error: out of memory: the request is larger than this "
              "machine; ask for fewer points, cells or samples", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"pillarflow {name}: error: {where}{exc.strerror or _one_line(exc)}",
              file=sys.stderr)
        return EXIT_USAGE
    except Exception as exc:  # a bug: still one line, and a distinct status
        if os.environ.get("PILLARFLOW_TRACEBACK"):
            raise
        print(f"pillarflow {name}: internal error: {type(exc).__name__}: {_one_line(exc)} "
              "(please report it; PILLARFLOW_TRACEBACK=1 shows the traceback)",
              file=sys.stderr)
        return EXIT_INTERNAL
    _print_warnings(name, caught)
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
